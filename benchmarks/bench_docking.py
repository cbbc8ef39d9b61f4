"""Docking cases through the whole pipeline: how often a certified motion comes out.

    python benchmarks/bench_docking.py [--seeds 20] [--cases examples/docking_*.json]
                                       [--schedule robot] [--budget 60] [--json OUT]

For each case (a solid fragment docking onto a solid bone; built with
:func:`planning.scene.docking_problem`, so the start and goal are dock points) and
each seed ``0 .. N-1``, runs :func:`planning.pipeline.run_pipeline` with the default
planner and the default recovery ladder, and prints:

* certified without recovery: attempt 0 of the run *is* the run without recovery
  (same seed, same settings), so one run gives both figures;
* certified with recovery, attempts used, wall time (median, max);
* the reasons of failures (first failed condition or planner status), per case.

Prints figures, asserts nothing (target after all parts are merged: >= 95 %
certified with recovery). Timings depend on the machine's load: the planner's time
limit is wall-clock, so a loaded machine times out more often.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from app.schemas.case import CaseSpec  # noqa: E402
from app.services.cases import problem_from_case  # noqa: E402
from planning.pipeline import (  # noqa: E402
    MotionSettings,
    PipelineResult,
    PipelineSettings,
    run_pipeline,
)
from planning.scene import PlanningProblem, docking_problem  # noqa: E402


def load_problem(path: Path) -> PlanningProblem:
    """The case as a docking problem when it has a bone (start and goal are dock points)."""
    case = CaseSpec.model_validate(json.loads(path.read_text(encoding="utf-8")))
    p = problem_from_case(case)
    if p.scene.bone is None:
        return p
    return docking_problem(p.scene, p.start, p.goal)


def failure_reason(failed: tuple[str, ...], status: str) -> str:
    if not failed:
        return ""
    if failed == ("planner",):
        return f"planner {status}"
    return ", ".join(failed)


def run_case(
    path: Path, seeds: list[int], settings: PipelineSettings, verbose: bool
) -> dict[str, Any]:
    problem = load_problem(path)
    rows: list[dict[str, Any]] = []
    for seed in seeds:
        r: PipelineResult = run_pipeline(problem, settings, seed)
        first, last = r.attempts[0], r.attempts[-1]
        row = {
            "seed": seed,
            "certified_without_recovery": first.certified,
            "certified": r.ok,
            "attempts": len(r.attempts),
            "time_s": r.time_s,
            "first_time_s": first.time_s,
            "first_failure": failure_reason(first.failed, first.status.value),
            "failure": "" if r.ok else failure_reason(last.failed, last.status.value),
            "certified_by": last.step if r.ok else None,
            "verdict_reason": r.reason,
        }
        rows.append(row)
        if verbose:
            print(
                f"  {path.stem} seed {seed}: {r.verdict.value} after {len(r.attempts)} "
                f"attempt(s), {r.time_s:.1f} s: "
                + "; ".join(
                    f"{a.step} {a.status.value} {','.join(a.failed) or 'ok'} {a.time_s:.1f}s"
                    for a in r.attempts
                ),
                flush=True,
            )
    n = len(rows)
    times = np.array([row["time_s"] for row in rows])
    return {
        "case": path.stem,
        "seeds": n,
        "certified_without_recovery": sum(row["certified_without_recovery"] for row in rows) / n,
        "certified_with_recovery": sum(row["certified"] for row in rows) / n,
        "median_time_s": float(np.median(times)),
        "max_time_s": float(np.max(times)),
        "mean_attempts": float(np.mean([row["attempts"] for row in rows])),
        "failures_without_recovery": dict(
            Counter(row["first_failure"] for row in rows if row["first_failure"])
        ),
        "failures_with_recovery": dict(Counter(row["failure"] for row in rows if row["failure"])),
        "certified_by_step": dict(
            Counter(row["certified_by"] for row in rows if row["certified_by"])
        ),
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0 .. N-1 (default 20)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument(
        "--cases",
        nargs="+",
        type=Path,
        default=sorted((ROOT / "examples").glob("docking_*.json")),
    )
    ap.add_argument("--schedule", choices=("robot", "fixator", "none"), default="robot")
    ap.add_argument("--budget", type=float, default=60.0, help="time budget per plan, s")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    motion = MotionSettings(
        schedule=None if args.schedule == "none" else args.schedule, compare_fits=False
    )
    settings = PipelineSettings(motion=motion, time_budget_s=args.budget)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    results = [run_case(p, seeds, settings, not args.quiet) for p in args.cases]
    print()
    print(
        f"{'case':28s} {'seeds':>5s} {'no recovery':>11s} {'recovery':>9s} "
        f"{'attempts':>8s} {'median s':>8s} {'max s':>7s}"
    )
    for r in results:
        print(
            f"{r['case']:28s} {r['seeds']:5d} {100 * r['certified_without_recovery']:10.0f}% "
            f"{100 * r['certified_with_recovery']:8.0f}% {r['mean_attempts']:8.2f} "
            f"{r['median_time_s']:8.1f} {r['max_time_s']:7.1f}"
        )
    for r in results:
        print(f"\n{r['case']}:")
        print(f"  failures without recovery: {r['failures_without_recovery'] or 'none'}")
        print(f"  failures with recovery:    {r['failures_with_recovery'] or 'none'}")
        print(f"  certified by step:         {r['certified_by_step'] or 'none'}")
    total = sum(r["seeds"] for r in results)
    ok = sum(r["certified_with_recovery"] * r["seeds"] for r in results)
    ok0 = sum(r["certified_without_recovery"] * r["seeds"] for r in results)
    print(
        f"\nall cases: {100 * ok0 / total:.0f} % certified without recovery, "
        f"{100 * ok / total:.0f} % with recovery ({total} runs, "
        f"{time.perf_counter() - t0:.0f} s wall)"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
