"""The ``hexaplan`` command line: one subcommand per module in :mod:`app.commands`.

Exit codes: 0 success, 1 a plan was not found or not certified, 2 invalid input
(the problems are printed, one per line, naming the field, the value and the limit).
No traceback reaches the user: an unexpected error is one ``error:`` line
(``HEXAPLAN_DEBUG=1`` re-raises it).

Start-up is lazy: only the chosen subcommand's module is imported (and so
numpy, scipy and pydantic only when a command needs them); ``hexaplan --help``
lists the commands from :data:`COMMANDS` without importing any of them.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from app.commands.common import EXIT_INVALID, EXIT_NOT_FOUND, Parser, set_json_errors

COMMANDS: dict[str, str] = {
    "kinematics": "rods, hinges and feasibility at start and goal",
    "plan": "plan a path with one planner (and with --smooth/--schedule a certified motion)",
    "bench": "repeat every planner and print the paper's Tables 1-2",
    "serve": "run the REST API (embedded SQLite by default)",
    "worker": "run plan jobs from the PostgreSQL queue",
    "follow-up": "residual correction: readings + measured fragment -> continued prescription",
}
"""Subcommand -> one-line help; each is the module ``app.commands.<name>`` (without hyphens) with
``register(subparsers)`` and a ``run(args)`` set as ``func``."""

JSON_STDOUT_COMMANDS = ("kinematics", "plan", "follow-up")
"""Commands whose ``--json`` switch prints JSON on stdout (argument errors too)."""


def _chosen(argv: Sequence[str]) -> str | None:
    for token in argv:
        if not token.startswith("-"):
            return token if token in COMMANDS else None
    return None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with ``argv`` only the subcommand it names is built in full."""
    parser = Parser(
        prog="hexaplan", description="Preoperative path planning for hexapod orthopedic robots"
    )
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=Parser
    )
    chosen = None if argv is None else _chosen(argv)
    for name, help_ in COMMANDS.items():
        if argv is None or name == chosen:
            importlib.import_module(f"app.commands.{name.replace('-', '')}").register(sub)
        else:
            sub.add_parser(name, help=help_)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    set_json_errors(_chosen(args_list) in JSON_STDOUT_COMMANDS and "--json" in args_list)
    try:
        args = build_parser(args_list).parse_args(args_list)
    except SystemExit as exit_:  # --help, or an argument error already reported
        return exit_.code if isinstance(exit_.code, int) else EXIT_INVALID
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("hexaplan: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `hexaplan plan ... | head`
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_NOT_FOUND
    except Exception as err:
        if os.environ.get("HEXAPLAN_DEBUG"):
            raise
        from planning.errors import InvalidInputError

        invalid = isinstance(err, InvalidInputError)
        kind = "invalid input" if invalid else "internal error"
        print(
            f"hexaplan: error: {kind}: {type(err).__name__}: {err} "
            "(HEXAPLAN_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return EXIT_INVALID if invalid else EXIT_NOT_FOUND


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
