"""CLI subcommands: each module has ``add_parser(subparsers)`` that registers one command."""
