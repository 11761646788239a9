"""``fiasco-sim`` command line: one subcommand per module in :mod:`fiasco_sim.commands`.

Each command module exposes ``add_parser(subparsers)`` that registers its parser and sets
``func`` (``args -> int``). Heavy imports happen inside the handlers, so ``--help`` is fast.
Bad input raises :class:`~fiasco_sim.errors.FiascoError`; it is printed as one line and the
process exits with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from fiasco_sim import __version__
from fiasco_sim.errors import FiascoError

COMMAND_MODULES = ("run", "sweep", "report", "fscil", "scene", "detector", "info")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fiasco-sim",
        description="Active class selection for few-shot class-incremental learning on a simulated "
        "robot.",
    )
    parser.add_argument("--version", action="version", version=f"fiasco-sim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"fiasco_sim.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"fiasco_sim.commands.{name}":
                continue
            raise
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # argparse sets ``func`` only when a subcommand was given (set_defaults of its parser)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except FiascoError as exc:
        print(f"fiasco-sim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fiasco-sim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
