"""``hexaplan bench --suite DIR [--repetitions N] [--planners ...] [--json OUT]``.

Runs every scenario file ``DIR/*.json`` (``{"case": <case>, "suite": {"orientation",
"lower_mm", "upper_mm", "exact", ...}}``, see ``benchmarks/suite/``) and prints, per
scenario and planner, mean and max of length / optimum (post-processed and raw),
success rate, median time, flags any path below a lower bound, and checks issue 7's
targets. A scenario whose bracket is open may carry ``best_known_mm``, the length of
the best valid path known (an upper bound found by optimisation, not certified
optimal): its ratios against that length are printed beside, and a path shorter than
it is flagged separately -- not an error, it only shows that the best known path is
not optimal. ``OUT.json`` has ``scenarios`` (with ``best_known_mm``), ``rows``,
``best_known_rows``, ``targets``, ``skipped`` and every run (with ``scenario``,
``below_lower_bound`` and ``below_best_known``); ``OUT.csv`` the rows.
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
    BELOW_TOLERANCE_MM,
    RunRecord,
    Scenario,
    SuiteReport,
    below_lower_bound,
    format_suite,
    run_suite,
    suite_rows_csv,
    target_lines,
)
from planning.planners import PostprocessConfig, Status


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
        scenario = Scenario(
            name=case.name,
            problem=problem_from_case(case),
            lower_mm=float(suite["lower_mm"]),
            upper_mm=float(suite["upper_mm"]),
            exact=bool(suite.get("exact", False)),
            orientation=str(suite.get("orientation", "interpolate")),
            rotation_weight_mm_per_rad=None if weight is None else float(weight),
            metric=str(suite.get("metric", "translational")),
        )
        best = suite.get("best_known_mm")
        if best is not None:
            best_known_mm(scenario, float(best))  # checks it lies in the bracket
        return scenario
    except KeyError as err:
        raise ScenarioError(f"{path}: suite.{err.args[0]} is missing") from None
    except (TypeError, ValueError) as err:
        raise ScenarioError(f"{path}: suite: {err}") from None


def best_known_mm(scenario: Scenario, value_mm: float) -> float:
    """``value_mm`` checked as ``scenario``'s best known length: finite, in its bracket."""
    lo, hi = scenario.lower_mm, scenario.upper_mm
    if not (math.isfinite(value_mm) and lo <= value_mm <= hi):
        raise ValueError(
            f"best_known_mm {value_mm} must lie in the bracket [{lo}, {hi}] mm (a valid "
            "path's length is at least the lower bound; upper_mm is at most it)"
        )
    return value_mm


def load_best_known(directory: str) -> dict[str, float]:
    """``{scenario name: best_known_mm}`` of the scenario files in ``directory`` that
    have one (each checked by :func:`load_scenario`)."""
    out: dict[str, float] = {}
    for f in sorted(Path(directory).glob("*.json")):
        data = json.loads(f.read_text(encoding="utf-8"))
        best = data["suite"].get("best_known_mm")
        if best is not None:
            out[load_scenario(f).name] = float(best)
    return out


def _run_lengths(record: RunRecord, metric: str) -> tuple[float, float]:
    """``(raw, post-processed)`` length of a run in the scenario's metric."""
    if metric == "configuration":
        return record.metric_length_mm, record.postprocessed_metric_length_mm
    return record.path_length_mm, record.postprocessed_length_mm


def below_best_known(scenario: Scenario, best_mm: float, record: RunRecord) -> bool:
    """Whether a successful run's raw or post-processed path is shorter than the best
    known length (then the best known path is not optimal; not an error)."""
    if record.status != Status.EXACT.value:
        return False
    return any(
        math.isfinite(x) and x < best_mm - BELOW_TOLERANCE_MM
        for x in _run_lengths(record, scenario.metric)
    )


def best_known_rows(
    report: SuiteReport, scenarios: list[Scenario], best: dict[str, float]
) -> list[dict[str, Any]]:
    """Per scenario with a best known length and planner: mean and max of length /
    best known (post-processed, or raw without post-processing; and raw), over
    successful runs, and how many runs are below it."""
    by_name = {s.name: s for s in scenarios}
    out = []
    for name, recs in report.records.items():
        if name not in best:
            continue
        sc, ref = by_name[name], best[name]
        for planner in dict.fromkeys(r.planner for r in recs):
            mine = [r for r in recs if r.planner == planner]
            ok = [r for r in mine if r.status == Status.EXACT.value]
            raw = [_run_lengths(r, sc.metric)[0] / ref for r in ok]
            post = [
                (p if math.isfinite(p) else w) / ref
                for w, p in (_run_lengths(r, sc.metric) for r in ok)
            ]
            nan = float("nan")
            out.append(
                {
                    "scenario": name,
                    "planner": planner,
                    "best_known_mm": ref,
                    "runs": len(mine),
                    "successful": len(ok),
                    "mean_ratio": sum(post) / len(post) if post else nan,
                    "max_ratio": max(post) if post else nan,
                    "mean_raw_ratio": sum(raw) / len(raw) if raw else nan,
                    "max_raw_ratio": max(raw) if raw else nan,
                    "below_best_known": sum(below_best_known(sc, ref, r) for r in mine),
                }
            )
    return out


def format_best_known(rows: list[dict[str, Any]], report: SuiteReport) -> str:
    """The ratios against the best known lengths, as lines (empty without any)."""
    if not rows:
        return ""
    labels = {r.planner: r.label for r in report.rows}
    lines = [
        "Against the best known path (an upper bound found by optimisation, not certified "
        "optimal; ratio = length / best known):",
    ]
    head = f"{'planner':<24}{'mean':>9}{'max':>9}{'mean raw':>10}{'max raw':>9}  flag"
    for name in dict.fromkeys(r["scenario"] for r in rows):
        mine = [r for r in rows if r["scenario"] == name]
        lines += ["", f"{name}: best known {mine[0]['best_known_mm']:.5f} mm", head]
        for r in mine:
            n = r["below_best_known"]
            flag = f"below best known x{n} (it is not optimal)" if n else ""
            lines.append(
                f"{labels.get(r['planner'], r['planner']):<24}{r['mean_ratio']:>9.4f}"
                f"{r['max_ratio']:>9.4f}{r['mean_raw_ratio']:>10.4f}{r['max_raw_ratio']:>9.4f}"
                f"  {flag}"
            )
    below = sum(r["below_best_known"] for r in rows)
    lines.append(
        f"paths below a best known length: {below}"
        + ("  (not an error: that best known path is not optimal)" if below else "")
    )
    return "\n".join(lines)


TARGETS_HEADING = "\n\nTargets (issue 7"
"""Where :func:`with_best_known` puts the best-known block in ``format_suite``'s text."""


def with_best_known(table: str, block: str) -> str:
    """The suite table with the best-known block after the per-scenario rows (before the
    targets; at the end when the table has no targets heading)."""
    if not block:
        return table
    head, sep, tail = table.partition(TARGETS_HEADING)
    return f"{head}\n\n{block}{sep}{tail}" if sep else f"{table}\n\n{block}"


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
    best = load_best_known(args.suite)
    best_rows = best_known_rows(report, scenarios, best)
    print(with_best_known(format_suite(report), format_best_known(best_rows, report)))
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
                    "best_known_mm": best.get(s.name),
                }
                for s in scenarios
            ],
            "rows": [asdict(r) for r in report.rows],
            "best_known_rows": best_rows,
            "targets": target_lines(report),
            "skipped": report.skipped,
            "runs": [
                {
                    "scenario": name,
                    **asdict(r),
                    "below_lower_bound": below_lower_bound(by_name[name], r),
                    "below_best_known": (
                        name in best and below_best_known(by_name[name], best[name], r)
                    ),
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
