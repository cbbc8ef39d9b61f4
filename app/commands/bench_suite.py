"""``hexaplan bench --suite DIR [--repetitions N] [--planners ...] [--json OUT]``.

Runs every scenario file ``DIR/*.json`` (``{"case": <case>, "suite": {"orientation",
"lower_mm", "upper_mm", "exact", ...}}``, see ``benchmarks/suite/``) and prints, per
scenario and planner, mean and max of length / optimum (post-processed and raw),
success rate, median time, flags any path below a lower bound, and checks issue 7's
targets. ``OUT.json`` has ``scenarios``, ``rows``, ``targets``, ``skipped`` and every
run (with ``scenario`` and ``below_lower_bound``); ``OUT.csv`` the rows.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from app.commands.common import EXIT_INVALID
from app.schemas.case import CaseValidationError, validate_case
from app.services.cases import problem_from_case
from planning.benchmark import (
    Scenario,
    below_lower_bound,
    format_suite,
    run_suite,
    suite_rows_csv,
    target_lines,
)
from planning.planners import PostprocessConfig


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


class ScenarioError(ValueError):
    """A suite scenario file is unusable; the message names the file and the field."""


def load_scenario(path: Path) -> Scenario:
    """Read one scenario file: the case (validated as any case) and its ``suite`` block."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise ScenarioError(f"{path}: not valid JSON: {err.msg} at line {err.lineno}") from None
    if not isinstance(data, dict) or "case" not in data or "suite" not in data:
        raise ScenarioError(f'{path}: expected {{"case": ..., "suite": ...}}')
    try:
        case = validate_case(data["case"], reachability=False)
    except CaseValidationError as err:
        raise ScenarioError(f"{path}: case.{err}") from None
    suite = data["suite"]
    try:
        weight = suite.get("rotation_weight_mm_per_rad")
        return Scenario(
            name=case.name,
            problem=problem_from_case(case),
            lower_mm=float(suite["lower_mm"]),
            upper_mm=float(suite["upper_mm"]),
            exact=bool(suite.get("exact", False)),
            orientation=str(suite.get("orientation", "interpolate")),
            rotation_weight_mm_per_rad=None if weight is None else float(weight),
            metric=str(suite.get("metric", "translational")),
        )
    except KeyError as err:
        raise ScenarioError(f"{path}: suite.{err.args[0]} is missing") from None
    except (TypeError, ValueError) as err:
        raise ScenarioError(f"{path}: suite: {err}") from None


def load_suite(directory: str) -> list[Scenario]:
    """Every ``*.json`` scenario in ``directory``, sorted by file name."""
    root = Path(directory)
    if not root.is_dir():
        raise ScenarioError(f"--suite {directory}: not a directory")
    files = sorted(root.glob("*.json"))
    if not files:
        raise ScenarioError(f"--suite {directory}: no *.json scenario files")
    return [load_scenario(f) for f in files]


def _suite_progress(scenario: str, done: int, total: int, planner: str) -> None:
    _progress(done, total, f"{scenario}: {planner}")


def run_suite_command(args: argparse.Namespace, planners: list[str], peers: list[str]) -> int:
    try:
        scenarios = load_suite(args.suite)
    except ScenarioError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_INVALID
    report = run_suite(
        scenarios,
        planners,
        repetitions=args.repetitions,
        seed0=args.seed0,
        postprocessing=PostprocessConfig(enabled=not args.raw),
        workers=args.workers,
        progress=None if args.quiet else _suite_progress,
        ompl_peers=peers,
        ompl_budget_s=args.ompl_budget,
    )
    print(format_suite(report))
    by_name = {s.name: s for s in scenarios}
    if args.json:
        out = {
            "suite": str(args.suite),
            "repetitions": report.repetitions,
            "seed0": report.seed0,
            "wall_time_s": round(report.wall_time_s, 3),
            "postprocessed": not args.raw,
            "ompl_budget_s": args.ompl_budget if peers else None,
            "scenarios": [
                {
                    "name": s.name,
                    "lower_mm": s.lower_mm,
                    "upper_mm": s.upper_mm,
                    "exact": s.exact,
                    "orientation": s.orientation,
                    "metric": s.metric,
                }
                for s in scenarios
            ],
            "rows": [asdict(r) for r in report.rows],
            "targets": target_lines(report),
            "skipped": report.skipped,
            "runs": [
                {
                    "scenario": name,
                    **asdict(r),
                    "below_lower_bound": below_lower_bound(by_name[name], r),
                }
                for name, recs in report.records.items()
                for r in recs
            ],
        }
        Path(args.json).write_text(json.dumps(_clean(out), indent=2), encoding="utf-8")
        csv_path = args.csv or str(Path(args.json).with_suffix(".csv"))
    else:
        csv_path = args.csv
    if csv_path:
        Path(csv_path).write_text(suite_rows_csv(report.rows), encoding="utf-8")
    return 0


def register_arguments(b: argparse.ArgumentParser) -> None:
    """Add ``--suite`` to the ``bench`` parser (whose ``case`` is then optional)."""
    b.add_argument(
        "--suite",
        metavar="DIR",
        help="run every scenario file DIR/*.json (case + independent optimum) instead",
    )
