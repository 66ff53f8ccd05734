"""segmentation_node (being written)."""


def main(args=None):
    raise SystemExit('segmentation_node is not implemented yet')
