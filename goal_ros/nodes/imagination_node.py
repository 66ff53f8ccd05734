"""imagination_node (being written)."""


def main(args=None):
    raise SystemExit('imagination_node is not implemented yet')
