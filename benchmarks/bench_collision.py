"""Cost of the whole-robot collision model (prints figures, not a timed test).

    python benchmarks/bench_collision.py [--repetitions N]

Per-state cost of :meth:`StateValidator.check` and :meth:`StateValidator.margins`
(batches of 2 and 1000 states) on three scenes -- the paper case (spheres only),
the paper case with rings modelled (8 mm tube), and a docking scene with a solid
fragment and an offset bone -- and the median time per plan of the default
planner on the paper case (post-processed, seeds 0..N-1).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import timeit

import numpy as np

from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.planners import PostprocessConfig, plan
from planning.scene import BoneCylinder, FragmentCylinder, Scene, docking_problem
from planning.validity import StateValidator


def scenes() -> dict[str, Scene]:
    paper = problem_from_case(load_case("examples/paper_case.json"))
    ringed = dataclasses.replace(
        paper.scene,
        geometry=dataclasses.replace(paper.scene.geometry, ring_tube_radius_mm=8.0),
    )
    bone = BoneCylinder(np.array([0.0, 0.0]), 12.0, 600.0, 700.0, safety_distance_mm=0.5)
    docked = docking_problem(
        dataclasses.replace(
            paper.scene, spheres=(), bone=bone, fragment=FragmentCylinder(11.0, 50.0)
        ),
        paper.start,
        paper.goal,
    ).scene
    return {"paper": paper.scene, "paper + rings": ringed, "docking solid": docked}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repetitions", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    for name, scene in scenes().items():
        sv = StateValidator(scene)
        for n in (2, 1000):
            p = rng.uniform([-30, -30, 545], [40, 40, 615], (n, 3))
            r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
            for what, f in (("check", sv.check), ("margins", sv.margins)):
                best = min(timeit.repeat(lambda f=f, p=p, r=r: f(p, r), number=20, repeat=5)) / 20
                print(f"{name:14s} {what:8s} N={n:5d}  {1e6 * best:9.1f} us/batch")
    problem = problem_from_case(load_case("examples/paper_case.json"))
    wall, cpu, length = [], [], []
    for seed in range(args.repetitions):
        t0, c0 = time.perf_counter(), time.process_time()
        res = plan(problem, "improved-rrt-star", seed, postprocessing=PostprocessConfig())
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        length.append(res.path_length_mm)
    print(
        f"paper case, improved-rrt-star post-processed, {args.repetitions} seeds: "
        f"median {np.median(wall):.4f} s wall, {np.median(cpu):.4f} s CPU, "
        f"mean length {np.mean(length):.6f} mm, seed 0 {length[0]:.6f} mm"
    )


if __name__ == "__main__":
    main()
