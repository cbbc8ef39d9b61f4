"""``hexaplan bench CASE.json --repetitions 100 --json OUT.json [--csv OUT.csv]``.

Runs every planner (and, with the ``ompl`` package installed, OMPL's RRTstar,
InformedRRTstar, BITstar, PRM and RRTConnect as peers on the same validity
checker) ``--repetitions`` times with seeds ``--seed0 ...``; prints the paper's
Table 1 and Table 2 with success rate and median time; progress goes to stderr.
``hexaplan bench --suite DIR`` runs the path-quality suite instead
(:mod:`app.commands.bench_suite`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from app.commands import bench_suite
from app.commands.common import EXIT_INVALID, load_case_or_report
from app.services.cases import problem_from_case
from planning.benchmark import format_tables, rows_csv, run_benchmark
from planning.ompl_peers import OMPL_PLANNERS, ompl_available
from planning.planners import PLANNER_NAMES, PostprocessConfig


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def _progress(done: int, total: int, planner: str) -> None:
    width = 30
    filled = int(width * done / total)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs ({planner})")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def run(args: argparse.Namespace) -> int:
    if args.suite is not None or args.case is None:
        return bench_suite.run(args)
    case = load_case_or_report(args.case, False)
    if case is None:
        return EXIT_INVALID
    planners = args.planners.split(",") if args.planners else list(PLANNER_NAMES)
    unknown = [p for p in planners if p not in PLANNER_NAMES]
    if unknown:
        print(f"error: unknown planner(s) {', '.join(unknown)}", file=sys.stderr)
        return EXIT_INVALID
    peers: list[str] = []
    if not args.no_ompl:
        if ompl_available():
            peers = list(OMPL_PLANNERS)
        else:
            print("note: ompl not installed (extra 'bench'); OMPL peers skipped", file=sys.stderr)
    report = run_benchmark(
        problem_from_case(case),
        planners,
        repetitions=args.repetitions,
        seed0=args.seed0,
        postprocessing=PostprocessConfig(enabled=not args.raw),
        workers=args.workers,
        progress=None if args.quiet else _progress,
        ompl_peers=peers,
        ompl_budget_s=args.ompl_budget,
    )
    print(format_tables(report))
    if args.json:
        out = {
            "case": case.name,
            "repetitions": report.repetitions,
            "seed0": report.seed0,
            "wall_time_s": round(report.wall_time_s, 3),
            "postprocessed": not args.raw,
            "ompl_budget_s": args.ompl_budget if peers else None,
            "rows": [asdict(r) for r in report.rows],
            "runs": [asdict(r) for r in report.records],
        }
        Path(args.json).write_text(json.dumps(_clean(out), indent=2), encoding="utf-8")
        csv_path = args.csv or str(Path(args.json).with_suffix(".csv"))
    else:
        csv_path = args.csv
    if csv_path:
        Path(csv_path).write_text(rows_csv(report.rows), encoding="utf-8")
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    b = sub.add_parser("bench", help="repeat every planner and print the paper's Tables 1-2")
    b.add_argument("case", nargs="?", help="case JSON file (or --suite DIR)")
    bench_suite.register_arguments(b)
    b.add_argument("--repetitions", type=int, default=100, help="runs per planner (seeds differ)")
    b.add_argument("--seed0", type=int, default=0, help="first seed")
    b.add_argument("--json", metavar="OUT.json", help="write rows and runs as JSON (and OUT.csv)")
    b.add_argument("--csv", metavar="OUT.csv", help="write the rows as CSV here")
    b.add_argument("--planners", help=f"comma-separated subset of {','.join(PLANNER_NAMES)}")
    b.add_argument(
        "--workers", type=int, default=min(2, os.cpu_count() or 1), help="worker processes"
    )
    b.add_argument("--raw", action="store_true", help="no post-processing")
    b.add_argument("--no-ompl", action="store_true", help="skip the OMPL peers")
    b.add_argument(
        "--ompl-budget", type=float, default=0.1, help="wall-time budget per OMPL run, s"
    )
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=run)
