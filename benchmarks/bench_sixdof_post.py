"""The 6-DOF post-processing on the suite's docking scenarios: its cost and what it keeps.

    python benchmarks/bench_sixdof_post.py [--seeds 20] [--scenarios sixdof_tilt sixdof_dock]

For each scenario of ``benchmarks/suite`` and each seed ``0 .. N-1``, runs
``plan(problem, "improved-rrt-star", seed, orientation=<the scenario's>,
postprocessing=PostprocessConfig())`` and prints, over the seeds:

* median wall time per plan (``time_s``: planning and post-processing) and of the
  post-processing alone (``postprocess_time_s``);
* mean and max configuration length / the scenario's optimum (``sixdof_tilt``: exact;
  ``sixdof_dock``: its upper bound, so below 1 is possible), and the mean length, mm;
* mean states and motions the post-processing checked (the plan's counters minus
  those of the same seed planned without post-processing: planning is deterministic
  per seed).

Prints figures, asserts nothing. Wall times depend on the machine's load (the
issue-7 target: median time no more than OMPL InformedRRT* at 0.1 s).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.commands.bench_suite import load_scenario  # noqa: E402
from planning.planners import PostprocessConfig  # noqa: E402
from planning.planners.registry import plan  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--scenarios", nargs="+", default=["sixdof_tilt", "sixdof_dock"])
    args = ap.parse_args(argv)
    print(
        f"{'scenario':<14}{'seeds':>6}{'time s':>9}{'post s':>9}{'mean':>9}{'max':>9}"
        f"{'length mm':>12}{'states':>9}{'motions':>9}"
    )
    for name in args.scenarios:
        sc = load_scenario(ROOT / "benchmarks" / "suite" / f"{name}.json")
        ref = sc.lower_mm if sc.exact else sc.upper_mm
        times, posts, lengths, states, motions = [], [], [], [], []
        for seed in range(args.seeds):
            raw = plan(sc.problem, "improved-rrt-star", seed, orientation=sc.orientation)
            r = plan(
                sc.problem,
                "improved-rrt-star",
                seed,
                orientation=sc.orientation,
                postprocessing=PostprocessConfig(),
            )
            x = r.path.configurations
            if x is None:
                print(f"{name} seed {seed}: {r.status.value}, no path")
                continue
            times.append(r.time_s)
            posts.append(r.postprocess_time_s)
            lengths.append(float(np.sqrt((np.diff(x, axis=0) ** 2).sum(axis=1)).sum()))
            states.append(r.states_checked - raw.states_checked)
            motions.append(r.motions_checked - raw.motions_checked)
        if not lengths:
            continue
        ratio = np.asarray(lengths) / ref
        print(
            f"{name:<14}{len(lengths):>6}{statistics.median(times):>9.3f}"
            f"{statistics.median(posts):>9.3f}{ratio.mean():>9.5f}{ratio.max():>9.5f}"
            f"{np.mean(lengths):>12.4f}{np.mean(states):>9.0f}{np.mean(motions):>9.0f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
