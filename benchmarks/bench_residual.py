"""Residual correction figures: follow-ups of the paper case with simulated mounting errors.

For each seed: plan the fixator prescription; for each follow-up day and a random small
mounting error (a rigid transform between the moving ring and the fragment, up to
``--error-mm`` / ``--error-deg``), turn the struts to that day's readings, "measure" the
true fragment, correct and re-plan. Prints per follow-up: the residual the radiographs
show, where finishing the old plan would leave the fragment, the corrected motion's end
and the continued prescription's final error (both against the true goal), its days and
the re-plan's time.

    python benchmarks/bench_residual.py [--seeds 3] [--days 50 100 150] [--graduation-mm 0.5]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from planning.pipeline import MotionSettings, PipelineSettings, run_pipeline
from planning.pose import Pose
from planning.residual import compose, pose_error, readings_on_day, residual_correction
from planning.robot import default_geometry, forward_kinematics
from planning.scene import Box, PlanningProblem, Scene, Sphere

START = Pose.from_euler_deg([10.0, 10.0, 560.0], [12.0, 15.0, 10.0])
GOAL = Pose.from_euler_deg([0.0, 0.0, 600.0], [0.0, 0.0, 0.0])


def problem(geometry: object, start: Pose) -> PlanningProblem:
    scene = Scene(
        workspace=Box(np.array([-35.0, -35.0, 540.0]), np.array([45.0, 45.0, 620.0])),
        geometry=geometry,  # type: ignore[arg-type]
        spheres=(Sphere(np.array([5.0, 5.0, 580.0]), 7.5),),
    )
    return PlanningProblem(scene=scene, start=start, goal=GOAL)


def random_mounting(rng: np.random.Generator, mm: float, deg: float) -> Pose:
    d = rng.normal(size=3)
    w = rng.normal(size=3)
    return Pose.from_euler_deg(mm * d / np.linalg.norm(d), deg * w / np.linalg.norm(w))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--days", type=int, nargs="+", default=[50, 100, 150])
    ap.add_argument("--graduation-mm", type=float, default=0.5)
    ap.add_argument("--error-mm", type=float, default=2.0)
    ap.add_argument("--error-deg", type=float, default=1.5)
    args = ap.parse_args()
    g0 = default_geometry()
    rng = np.random.default_rng(0)
    settings = PipelineSettings(
        motion=MotionSettings(schedule="fixator", graduation_mm=args.graduation_mm)
    )
    print(
        "seed  day  residual mm/deg  uncorrected mm/deg  motion end mm/deg  "
        "prescription mm/deg  days  verdict  time s"
    )
    for seed in range(args.seeds):
        first = run_pipeline(problem(g0, START), settings, seed)
        if first.motion is None or first.motion.fixator is None or not first.ok:
            print(f"{seed:>4}  first plan not usable: {first.reason}")
            continue
        rx0 = first.motion.fixator.as_dict()
        for day in args.days:
            m_true = random_mounting(rng, args.error_mm, args.error_deg)
            q = readings_on_day(rx0, min(day, rx0["total_days"]))
            ring = forward_kinematics(g0, q, START.position_mm, START.rotation).pose(0)
            a = compose(ring, m_true)
            c = residual_correction(g0, q, a, GOAL, guesses=[START])
            t0 = time.perf_counter()
            again = run_pipeline(
                dataclasses.replace(problem(c.geometry, a), start=a), settings, seed
            )
            dt = time.perf_counter() - t0
            line = (
                f"{seed:>4} {day:>4}  {c.residual_mm:6.3f} / {c.residual_deg:5.3f}   "
                f"{c.uncorrected_goal_error_mm:6.3f} / {c.uncorrected_goal_error_deg:5.3f}   "
            )
            mo = again.motion
            if mo is None or mo.fixator is None:
                print(line + f"no motion: {again.reason}")
                continue
            traj = mo.trajectory
            end = traj.evaluate([traj.duration_s], 0)[0]
            ring_end = forward_kinematics(
                g0, end, c.platform_goal.position_mm, c.platform_goal.rotation
            ).pose(0)
            e = pose_error(compose(ring_end, m_true), GOAL)
            last = mo.fixator.sessions[-1].readings_mm if mo.fixator.sessions else q
            ring_rx = forward_kinematics(
                g0, last, c.platform_goal.position_mm, c.platform_goal.rotation
            ).pose(0)
            r = pose_error(compose(ring_rx, m_true), GOAL)
            print(
                line + f"{e[0]:8.2e} / {e[1]:8.2e}  {r[0]:6.3f} / {r[1]:5.3f}       "
                f"{mo.fixator.total_days:>4}  {again.verdict.value:>9}  {dt:6.2f}"
            )


if __name__ == "__main__":
    main()
