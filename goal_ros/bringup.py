"""bringup (being written)."""


def main(args=None):
    raise SystemExit('bringup is not implemented yet')
