"""Fixator prescriptions on the paper case, executed strut by strut: prints figures.

    python benchmarks/bench_fixator.py [--seeds 0 1 2 3 4] [--sessions 1 2 4]
        [--graduation-mm 0.5] [--extra-sphere X Y Z R]

``--graduation-mm 0`` (no rounding: every strut changes every session, 192 single-strut
moves a session) with ``--extra-sphere 8.6683 6.7591 586.8956 5.064`` (a second sphere
near the path) is the order search's heavy case: its moves are checked in one batch.

For each seed the default pipeline's path (improved RRT* in the scene grown by one
graduation, post-processed, smoothed there, as ``app.services.motion.run_motion``
makes it) is turned into a prescription (:func:`planning.schedule.fixator_schedule`,
default settings: 1 mm/day, 1 deg/day, 0.5 mm graduation) for 1, 2 and 4 sessions a
day. Per row: days, sessions (held), single-strut moves checked, wall and CPU time of
the schedule, worst clearance (certified, over every strut move), largest day travel (the
summed path length of the reference point over the day's strut-by-strut states),
final pose error, passed; and, for contrast, the worst clearance measured when the
same readings are turned in the fixed order 1..6 instead of the prescribed one (dense
FK, sampled, no between-sample bound).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from motion_paths import paper_problem  # noqa: E402

from planning.certify import (  # noqa: E402
    DEFAULT_FK_TOLERANCE_MM,
    scene_state_margins,
    state_margins,
)
from planning.planners import PostprocessConfig, plan  # noqa: E402
from planning.robot import forward_kinematics_path  # noqa: E402
from planning.scene import PlanningProblem, Sphere, inflated, inflated_problem  # noqa: E402
from planning.schedule import (  # noqa: E402
    DEFAULT_GRADUATION_MM,
    FixatorSchedule,
    FixatorSettings,
    fixator_schedule,
)
from planning.smoothing import SmoothingSettings, SmoothPath, smooth_path  # noqa: E402


def smoothed_path(problem: PlanningProblem, seed: int, buffer_mm: float) -> SmoothPath | None:
    res = plan(
        inflated_problem(problem, buffer_mm), "improved-rrt-star", seed, None, PostprocessConfig()
    )
    if not res.solved or res.path is None:
        return None
    sm = smooth_path(
        problem.start,
        problem.goal,
        res.path.positions_mm,
        res.path.rotations,
        scene_state_margins(inflated(problem.scene, buffer_mm)),
        SmoothingSettings(),
    )
    return sm.path if sm.passed else None


def fixed_order_clearance(problem: PlanningProblem, sch: FixatorSchedule) -> tuple[float, int]:
    """Worst sampled clearance (mm) and unsafe days when each session turns struts 1..6."""
    g = problem.scene.geometry
    q = sch.start_strut_lengths_mm.copy()
    p, r = problem.start.position_mm.copy(), problem.start.rotation.copy()
    worst, bad_days = np.inf, set()
    for s in sch.sessions:
        for i in range(6):
            if abs(s.readings_mm[i] - q[i]) < 1e-12:
                continue
            n = int(np.ceil(abs(s.readings_mm[i] - q[i]) / 0.01)) + 1
            path = np.repeat(q[None, :], n, axis=0)
            path[:, i] = np.linspace(q[i], s.readings_mm[i], n)
            fk = forward_kinematics_path(g, path, p, r)
            m = state_margins(problem.scene, fk.position_mm, fk.rotation)
            c = min(float(np.min(v)) for k, v in m.items() if "clearance" in k)
            worst = min(worst, c)
            if c < 0:
                bad_days.add(s.day)
            q[i], p, r = s.readings_mm[i], fk.position_mm[-1], fk.rotation[-1]
    return worst, len(bad_days)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--sessions", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--graduation-mm", type=float, default=DEFAULT_GRADUATION_MM)
    ap.add_argument("--extra-sphere", type=float, nargs=4, metavar=("X", "Y", "Z", "R"))
    args = ap.parse_args()
    problem = paper_problem()
    if args.extra_sphere is not None:
        x, y, z, radius = args.extra_sphere
        extra = Sphere(np.array([x, y, z]), radius, "extra")
        scene = dataclasses.replace(problem.scene, spheres=(*problem.scene.spheres, extra))
        problem = dataclasses.replace(problem, scene=scene)
    # the pipeline's execution buffer: one graduation, at least the FK tolerance
    buffer_mm = max(args.graduation_mm, DEFAULT_FK_TOLERANCE_MM)
    settings = {"graduation_mm": args.graduation_mm}
    print(
        f"{'seed':>4} {'k/day':>5} {'days':>5} {'sessions':>8} {'held':>5} {'moves':>6} "
        f"{'time_s':>7} {'cpu_s':>6} {'clear_mm':>8} {'travel_mm':>9} {'rot_deg':>7} "
        f"{'final_mm':>8} {'passed':>6} {'1..6 clear_mm':>13} {'1..6 bad days':>13}"
    )
    for seed in args.seeds:
        path = smoothed_path(problem, seed, buffer_mm)
        if path is None:
            print(f"{seed:>4} no certified path")
            continue
        for k in args.sessions:
            t0, c0 = time.perf_counter(), time.process_time()
            cfg = FixatorSettings(adjustments_per_day=k, **settings)
            sch = fixator_schedule(problem.scene, path, cfg)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            naive, bad = fixed_order_clearance(problem, sch)
            print(
                f"{seed:>4} {k:>5} {sch.total_days:>5} {len(sch.sessions):>8} "
                f"{sch.held_sessions:>5} {sch.moves_checked:>6} {dt:>7.2f} {cpu:>6.2f} "
                f"{sch.worst_clearance_mm:>8.3f} {sch.max_day_travel_mm:>9.3f} "
                f"{sch.max_day_rotation_deg:>7.3f} {sch.final_position_error_mm:>8.3f} "
                f"{sch.passed!s:>6} {naive:>13.3f} {bad:>13}"
            )
            if sch.failure is not None:
                print(f"     failure: {sch.failure.message}")


if __name__ == "__main__":
    main()
