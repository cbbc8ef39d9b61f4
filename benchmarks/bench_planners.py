"""Figures behind the planner defaults (prints, not a timed test).

    python benchmarks/bench_planners.py [CASE.json] [--repetitions N]

Compares improved RRT* as printed in the paper (``stall_reset_iterations = 0``)
with the default (stall reset after 25 idle iterations), and RRT* against it.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.planners import PLANNERS, PostprocessConfig, plan


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("case", nargs="?", default="examples/paper_case.json")
    ap.add_argument("--repetitions", type=int, default=100)
    args = ap.parse_args()
    problem = problem_from_case(load_case(args.case))
    improved = PLANNERS["improved-rrt-star"].config
    variants = {
        "rrt-star": ("rrt-star", PLANNERS["rrt-star"].config),
        "improved (default, stall reset 25)": ("improved-rrt-star", improved),
        "improved (literal paper, no reset)": (
            "improved-rrt-star",
            dataclasses.replace(improved, stall_reset_iterations=0),
        ),
    }
    for label, (name, cfg) in variants.items():
        res = [
            plan(problem, name, s, config=cfg, postprocessing=PostprocessConfig())
            for s in range(args.repetitions)
        ]
        ok = [r for r in res if r.solved]
        raw = np.mean([r.raw.path_length_mm for r in ok]) if ok else float("nan")
        post = np.mean([r.path_length_mm for r in ok]) if ok else float("nan")
        nodes = np.mean([r.path_nodes for r in ok]) if ok else float("nan")
        total = np.mean([r.total_nodes for r in ok]) if ok else float("nan")
        t = np.median([r.time_s for r in res])
        print(
            f"{label:38s} success {len(ok)}/{len(res)}  raw {raw:.4f} mm  post {post:.4f} mm  "
            f"nodes {nodes:.2f}/{total:.2f} ({100 * nodes / total:.2f} %)  median {t:.4f} s"
        )


if __name__ == "__main__":
    main()
