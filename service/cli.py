"""The ``knotwork`` command line.

Each group of subcommands lives in its own module under
:mod:`service.commands` and registers itself on the parser, so the command
line stays one table of verbs: ``convert``, ``info``, ``verify`` (exchange),
``serve``, ``openapi`` (REST service), ``worker`` (scale-out).
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Sequence

#: Modules that define subcommands; each has ``register(subparsers)``.
COMMAND_MODULES = ("service.commands.exchange", "service.commands.server", "service.commands.worker")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="knotwork", description="Knotwork: NURBS geometry and CAD exchange.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.handler(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
