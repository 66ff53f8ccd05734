"""mapping_node (being written)."""


def main(args=None):
    raise SystemExit('mapping_node is not implemented yet')
