"""The ``knotwork`` command line.

Each group of subcommands lives in its own module under
:mod:`service.commands` and registers itself on the parser, so the command
line stays one table of verbs: ``convert``, ``info``, ``verify`` (exchange),
``serve``, ``openapi`` (REST service), ``worker`` (scale-out).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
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


def run() -> None:
    """The ``knotwork`` program: :func:`main`, then the process ends without tearing the interpreter down.

    Once OpenCascade and numba are loaded, Python's orderly shutdown (destroying every module, running
    their finalizers) took 0.35-0.5 s here after a conversion had finished, about a quarter of converting a
    small STEP file. Everything the commands write is written and closed (the CLI writes outputs
    atomically and fsyncs them) before they return, so after flushing the standard streams and logging the
    process exits at once. :func:`main` itself returns normally, for callers in the same process.
    """
    try:
        code = main()
    except SystemExit as exc:  # argparse's --help and usage errors
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        if exc.code is not None and not isinstance(exc.code, int):
            sys.stderr.write(f"{exc.code}\n")
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can be said
            code = code or 1
    os._exit(code)


if __name__ == "__main__":
    run()
