"""Where a plan's time goes on the suite's solid and bone scenarios (prints figures).

    python benchmarks/bench_motion_check.py [--seeds N] [--scenarios a,b,...]

Per scenario of ``benchmarks/suite`` (default: bone_across, solid_fragment,
sixdof_dock): the cost of one :meth:`StateValidator.margins` call (1 and 64 states)
and of one motion check (1 and 16 random motions), then improved RRT* with default
post-processing over seeds 0..N-1: median CPU time of planning and of
post-processing, motion checks, margins calls and states per plan. CPU time
(``time.process_time``), so a loaded machine skews the figures less than wall time.
"""

from __future__ import annotations

import argparse
import time
import timeit
from collections import Counter
from pathlib import Path

import numpy as np

from app.commands.bench_suite import load_scenario
from planning.planners import PostprocessConfig, plan
from planning.planners.base import CommonConfig, Context
from planning.validity import MotionValidator, StateValidator

SUITE = Path(__file__).resolve().parent / "suite"


def per_call_us(fn: object, number: int) -> float:
    timer = timeit.Timer(fn, timer=time.process_time)  # type: ignore[arg-type]
    return 1e6 * timer.timeit(number=number) / number


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--scenarios", default="bone_across,solid_fragment,sixdof_dock")
    args = ap.parse_args()
    counts: Counter[str] = Counter()
    margins, check = StateValidator.margins, MotionValidator.check_sampled

    def counted_margins(self: StateValidator, p: np.ndarray, r: np.ndarray) -> np.ndarray:
        counts["margins calls"] += 1
        counts["states"] += p.shape[0]
        return margins(self, p, r)

    def counted_check(self: MotionValidator, p0: np.ndarray, *rest: object) -> np.ndarray:
        counts["motion checks"] += 1
        return check(self, p0, *rest)  # type: ignore[arg-type]

    for name in args.scenarios.split(","):
        sc = load_scenario(SUITE / f"{name}.json")
        ctx = Context(sc.problem, CommonConfig(), sc.orientation)
        rng = np.random.default_rng(0)
        sv = ctx.validator.states
        line = [f"{name:<16}"]
        for n in (1, 64):
            p, r = ctx.poses(ctx.sample_uniform(rng, n))
            line.append(
                f"margins({n}) {per_call_us(lambda sv=sv, p=p, r=r: sv.margins(p, r), 300):8.0f} us"
            )
        for m in (1, 16):
            a = ctx.sample_uniform(rng, m)
            b = a + rng.normal(size=a.shape)
            us = per_call_us(lambda c=ctx, a=a, b=b: c.motions_valid(a, b), 100)
            line.append(f"check({m}) {us:8.0f} us")
        print("  ".join(line))
        plan_s, post_s, per_plan = [], [], []
        StateValidator.margins = counted_margins  # type: ignore[method-assign]
        MotionValidator.check_sampled = counted_check  # type: ignore[method-assign,assignment]
        try:
            for seed in range(args.seeds):
                t0 = time.process_time()
                raw = plan(sc.problem, "improved-rrt-star", seed, orientation=sc.orientation)
                t1 = time.process_time()
                counts.clear()
                plan(
                    sc.problem,
                    "improved-rrt-star",
                    seed,
                    postprocessing=PostprocessConfig(),
                    orientation=sc.orientation,
                )
                t2 = time.process_time()
                plan_s.append(t1 - t0)
                post_s.append(max(t2 - t1 - (t1 - t0), 0.0))
                per_plan.append(dict(counts))
                assert raw.solved, f"{name} seed {seed}: {raw.reason}"
        finally:
            StateValidator.margins = margins  # type: ignore[method-assign]
            MotionValidator.check_sampled = check  # type: ignore[method-assign]
        med = {k: float(np.median([c[k] for c in per_plan])) for k in per_plan[0]}
        print(
            f"{'':<16}plan {np.median(plan_s):.3f} s  post-processing {np.median(post_s):.3f} s "
            f"(CPU, median)  per post-processed plan: "
            + ", ".join(f"{k} {v:.0f}" for k, v in sorted(med.items()))
        )


if __name__ == "__main__":
    main()
