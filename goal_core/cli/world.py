"""`goal world` sub-command (being written)."""


def register(subparsers) -> None:
    p = subparsers.add_parser('world', help='(not implemented yet)')
    p.set_defaults(func=lambda args: (_ for _ in ()).throw(SystemExit('not implemented yet')))
