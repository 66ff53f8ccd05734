"""sim_node (being written)."""


def main(args=None):
    raise SystemExit('sim_node is not implemented yet')
