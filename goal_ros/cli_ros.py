"""ROS sub-commands of ``goal``: record, replay, demo (being written)."""


def register(subparsers) -> None:
    for name in ('record', 'replay', 'demo'):
        p = subparsers.add_parser(name, help='(not implemented yet)')
        p.set_defaults(func=lambda args: (_ for _ in ()).throw(SystemExit('not implemented yet')))
