"""The ``hexaplan`` command line: one subcommand per module in :mod:`app.commands`.

Exit codes: 0 success, 1 a plan was not found or not certified, 2 invalid input
(the problems are printed, one per line, naming the field, the value and the limit).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from app.commands import bench, kinematics, plan, serve, worker


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hexaplan", description="Preoperative path planning for hexapod orthopedic robots"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    kinematics.register(sub)
    plan.register(sub)
    bench.register(sub)
    serve.register(sub)
    worker.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
