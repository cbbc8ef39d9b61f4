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
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from app.commands import bench_suite
from app.commands.common import EXIT_INVALID, dumps, load_case_or_report, number_in, report_problems
from app.commands.output import OutputPathError, check_output_path, write_atomic
from app.services.cases import problem_from_case
from planning.benchmark import format_tables, rows_csv, run_benchmark
from planning.ompl_peers import OMPL_PLANNERS, ompl_available
from planning.planners import PLANNER_NAMES, PostprocessConfig

MAX_REPETITIONS = 100_000
MAX_WORKERS = 64
MAX_OMPL_BUDGET_S = 60.0
SEED_MAX = 2**63 - 1


def _output_paths(args: argparse.Namespace) -> tuple[Path | None, Path | None]:
    """``--json`` and ``--csv`` targets, checked before any run (raises OutputPathError)."""
    json_path = check_output_path(args.json, "--json", args.force) if args.json else None
    if args.csv:
        csv_path: Path | None = check_output_path(args.csv, "--csv", args.force)
    elif json_path is not None:
        csv_path = check_output_path(str(json_path.with_suffix(".csv")), "--json", args.force)
    else:
        csv_path = None
    if json_path is not None and csv_path is not None and json_path == csv_path:
        raise OutputPathError("--csv", str(csv_path), "is the same file as --json")
    return json_path, csv_path


def _progress(done: int, total: int, planner: str) -> None:
    width = 30
    filled = int(width * done / total)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs ({planner})")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def run(args: argparse.Namespace) -> int:
    if args.seed0 + args.repetitions - 1 > SEED_MAX:
        return report_problems(
            [
                {
                    "field": "--seed0",
                    "message": f"seeds up to --seed0 + --repetitions - 1 must be <= {SEED_MAX}",
                    "value": args.seed0,
                    "limit": SEED_MAX - args.repetitions + 1,
                }
            ],
            False,
        )
    try:
        json_path, csv_path = _output_paths(args)
    except OutputPathError as err:
        return report_problems([err.as_problem()], False, "invalid output path")
    if (args.case is None) == (args.suite is None):
        print("error: give either CASE.json or --suite DIR", file=sys.stderr)
        return EXIT_INVALID
    planners = args.planners.split(",") if args.planners else list(PLANNER_NAMES)
    unknown = [p for p in planners if p not in PLANNER_NAMES]
    twice = len(set(planners)) != len(planners)  # as the REST body: each planner once
    if unknown or twice:
        message = (
            f"unknown planner(s) {', '.join(unknown)}; expected a subset of "
            + ",".join(PLANNER_NAMES)
            if unknown
            else f"planners must be distinct, got {args.planners}"
        )
        return report_problems(
            [{"field": "--planners", "message": message, "value": args.planners, "limit": None}],
            False,
        )
    peers: list[str] = []
    if not args.no_ompl:
        if ompl_available():
            peers = list(OMPL_PLANNERS)
        else:
            print("note: ompl not installed (extra 'bench'); OMPL peers skipped", file=sys.stderr)
    if args.suite is not None:
        return bench_suite.run_suite_command(args, planners, peers)
    case = load_case_or_report(args.case, False)
    if case is None:
        return EXIT_INVALID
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
    try:
        _write_outputs(args, case.name, report, peers, json_path, csv_path)
    except OSError as err:
        return report_problems(
            [{"field": "output", "message": f"could not be written: {err}", "value": None}],
            False,
            "output not written",
        )
    return 0


def _write_outputs(
    args: argparse.Namespace,
    case_name: str,
    report: Any,
    peers: list[str],
    json_path: Path | None,
    csv_path: Path | None,
) -> int:
    """Write OUT.json / OUT.csv atomically; the number of files written."""
    n = 0
    if json_path is not None:
        out = {
            "case": case_name,
            "repetitions": report.repetitions,
            "seed0": report.seed0,
            "wall_time_s": round(report.wall_time_s, 3),
            "postprocessed": not args.raw,
            "ompl_budget_s": args.ompl_budget if peers else None,
            "rows": [asdict(r) for r in report.rows],
            "runs": [asdict(r) for r in report.records],
        }
        write_atomic(json_path, dumps(out), force=args.force)
        n += 1
    if csv_path is not None:
        write_atomic(csv_path, rows_csv(report.rows), force=args.force)
        n += 1
    return n


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    b = sub.add_parser("bench", help="repeat every planner and print the paper's Tables 1-2")
    b.add_argument("case", nargs="?", help="case JSON file (or --suite DIR)")
    bench_suite.register_arguments(b)
    b.add_argument(
        "--repetitions",
        type=number_in(int, 1, MAX_REPETITIONS),
        default=100,
        help=f"runs per planner (seeds differ); in [1, {MAX_REPETITIONS}] (default 100)",
    )
    b.add_argument(
        "--seed0", type=number_in(int, 0, SEED_MAX), default=0, help="first seed (default 0)"
    )
    b.add_argument("--json", metavar="OUT.json", help="write rows and runs as JSON (and OUT.csv)")
    b.add_argument("--csv", metavar="OUT.csv", help="write the rows as CSV here")
    b.add_argument("--planners", help=f"comma-separated subset of {','.join(PLANNER_NAMES)}")
    b.add_argument(
        "--workers",
        type=number_in(int, 1, MAX_WORKERS),
        default=min(2, os.cpu_count() or 1),
        help=f"worker processes; in [1, {MAX_WORKERS}] (default 2)",
    )
    b.add_argument("--raw", action="store_true", help="no post-processing")
    b.add_argument("--no-ompl", action="store_true", help="skip the OMPL peers")
    b.add_argument(
        "--ompl-budget",
        type=number_in(float, 0.0, MAX_OMPL_BUDGET_S, lo_open=True),
        default=0.1,
        help=f"wall-time budget per OMPL run, s; in (0, {MAX_OMPL_BUDGET_S:g}] (default 0.1)",
    )
    b.add_argument("--force", action="store_true", help="replace existing --json / --csv files")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=run)
