"""The ``lambda-exu`` command line.

Each subcommand is a module in :mod:`lambda_exu.commands` exposing ``NAME``,
``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``. User errors
(:class:`~fem_data.errors.LambdaExuError`) and argument errors print one line on stderr
and exit with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from fem_data.errors import LambdaExuError

__all__ = ["main", "build_parser", "COMMAND_MODULES"]

#: subcommand modules in the order ``--help`` lists them; a missing module is skipped
COMMAND_MODULES = (
    "modes",
    "kinematics",
    "plant_eig",
    "static",
    "simulate",
    "run",
    "study",
    "calibrate",
    "bench",
    "draw",
    "animate",
)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (``lambda-exu CMD: error: ...``, code 2), like
    every other user error; ``--help`` gives the usage."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="lambda-exu",
        description=(
            "Flexible parallel lambda-robot on Exudyn: beam FE of the links, Craig-Bampton reduction, "
            "the 11-DOF FFRF plant, rigid- and flexible-model hybrid force/position controllers, "
            "and the studies that reproduce Ansarieshlaghi & Eberhard's Section 5. "
            "All quantities are SI (m, kg, s, N, rad)."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"lambda_exu.commands.{name}")
        except ModuleNotFoundError as err:
            if err.name == f"lambda_exu.commands.{name}":
                continue
            raise
        p = sub.add_parser(module.NAME, help=module.HELP, description=getattr(module, "DESCRIPTION", module.HELP))
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``lambda-exu``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except LambdaExuError as err:
        print(f"lambda-exu {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"lambda-exu {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
