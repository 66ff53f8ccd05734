"""planner_node (being written)."""


def main(args=None):
    raise SystemExit('planner_node is not implemented yet')
