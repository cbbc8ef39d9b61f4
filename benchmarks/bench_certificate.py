"""The certificate's solid-solid kernel and the certificate itself: prints figures, asserts nothing.

    python benchmarks/bench_certificate.py [--cases 200] [--poses 20000] [--repeat 5]

* Kernel speed: ``convex_clearance_mm`` (GJK, fragment vs bone) in poses per second on
  random tilted fragments near the bone's end face (the docking region).
* Kernel error on random cases against an independent reference (SLSQP over a point of
  each solid, 6 starts; the problem is convex): the largest under- and over-statement
  of the separated cases (the kernel must never overstate: its figure is a GJK dual
  value, a proven lower bound; an "over" figure is the reference's own inaccuracy),
  with the old separating-axis bound beside it.
* ``certify_trajectory`` on the paper case (2001+ samples) and on a docking case with a
  solid fragment and bone: median wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from motion_paths import detour, paper_problem  # noqa: E402

from planning._certify_geometry import (  # noqa: E402
    convex_clearance_mm,
    separating_axis_clearance_mm,
)
from planning.certify import (  # noqa: E402
    CertificateLimits,
    certify_trajectory,
    scene_state_margins,
)
from planning.pose import Pose, interpolate  # noqa: E402
from planning.robot import rod_lengths_mm  # noqa: E402
from planning.scene import BoneCylinder, FragmentCylinder, docking_problem  # noqa: E402
from planning.smoothing import smooth_path  # noqa: E402
from planning.trajectory import FitKind, fit_trajectory  # noqa: E402

BONE0 = np.array([0.0, 0.0, 610.0])
BONE1 = np.array([0.0, 0.0, 700.0])
BONE_R = 11.0
FRAG_LEN = 40.0


def reference_mm(a0: np.ndarray, a1: np.ndarray, ra: float) -> float:
    """Exact distance by constrained optimisation over the two solids (independent)."""
    ua = (a1 - a0) / np.linalg.norm(a1 - a0)
    ub = (BONE1 - BONE0) / np.linalg.norm(BONE1 - BONE0)
    la, lb = float(np.linalg.norm(a1 - a0)), float(np.linalg.norm(BONE1 - BONE0))

    def cons(z: np.ndarray) -> np.ndarray:
        a, b = z[:3], z[3:]
        ta, tb = (a - a0) @ ua, (b - BONE0) @ ub
        pa, pb = a - a0 - ta * ua, b - BONE0 - tb * ub
        return np.array([ta, la - ta, ra**2 - pa @ pa, tb, lb - tb, BONE_R**2 - pb @ pb])

    best = np.inf
    for s in np.linspace(0.0, 1.0, 6):
        z0 = np.concatenate([a0 + s * (a1 - a0), BONE0 + (1.0 - s) * (BONE1 - BONE0)])
        res = minimize(
            lambda z: float(np.sum((z[:3] - z[3:]) ** 2)),
            z0,
            jac=lambda z: np.concatenate([2 * (z[:3] - z[3:]), -2 * (z[:3] - z[3:])]),
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": cons}],
            options={"ftol": 1e-15, "maxiter": 500},
        )
        if np.all(cons(res.x) > -1e-9):
            best = min(best, float(np.sqrt(res.fun)))
    return best


def random_poses(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tilted fragments (up to 30 deg) with their end face near the bone's end face."""
    rot = Rotation.from_euler("ZYX", rng.uniform(-30.0, 30.0, (n, 3)), degrees=True).as_matrix()
    p = np.column_stack(
        [rng.uniform(-25.0, 25.0, n), rng.uniform(-25.0, 25.0, n), rng.uniform(598.0, 615.0, n)]
    )
    radius = rng.uniform(6.0, 14.0, n)
    return p, p - FRAG_LEN * rot[:, :, 2], radius


def bench_kernel(rng: np.random.Generator, poses: int, cases: int) -> None:
    a0, a1, ra = random_poses(rng, poses)
    convex_clearance_mm(a0[:100], a1[:100], ra[:100], BONE0, BONE1, BONE_R)  # warm up
    t0 = time.perf_counter()
    got = convex_clearance_mm(a0, a1, ra, BONE0, BONE1, BONE_R)
    dt = time.perf_counter() - t0
    print(f"GJK kernel: {poses} poses in {dt:.3f} s = {poses / dt:,.0f} poses/s")
    t0 = time.perf_counter()
    separating_axis_clearance_mm(
        a0, a1, ra, np.tile(BONE0, (poses, 1)), np.tile(BONE1, (poses, 1)), np.full(poses, BONE_R)
    )
    dt = time.perf_counter() - t0
    print(f"old separating-axis bound: {poses / dt:,.0f} poses/s")

    sep = got[:cases]
    sat = separating_axis_clearance_mm(
        a0[:cases],
        a1[:cases],
        ra[:cases],
        np.tile(BONE0, (cases, 1)),
        np.tile(BONE1, (cases, 1)),
        np.full(cases, BONE_R),
    )
    ref = np.array([reference_mm(a0[i], a1[i], float(ra[i])) for i in range(cases)])
    apart = ref > 1e-6
    err = sep[apart] - ref[apart]
    print(
        f"error vs reference on {int(apart.sum())} separated of {cases} random cases: "
        f"under by at most {max(0.0, -float(err.min())):.2e} mm, "
        f"over by at most {max(0.0, float(err.max())):.2e} mm (reference accuracy), "
        f"mean |err| {float(np.mean(np.abs(err))):.2e} mm"
    )
    sat_err = sat[apart] - ref[apart]
    print(
        f"old separating-axis bound on the same cases: under by up to "
        f"{-float(sat_err.min()):.3f} mm (mean {-float(sat_err.mean()):.3f} mm)"
    )
    touching = ~apart
    if np.any(touching):
        print(
            f"touching/overlapping cases: {int(touching.sum())}, kernel max "
            f"{float(sep[touching].max()):.2e} mm (must be <= 0)"
        )


def _time(fn: object, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_certificates(repeat: int) -> None:
    problem = paper_problem()
    limits = CertificateLimits(v_max_mm_s=2.0, a_max_mm_s2=1.0)
    pts, rots = detour(problem, 9.5)
    res = smooth_path(problem.start, problem.goal, pts, rots, scene_state_margins(problem.scene))
    d = res.path.dense(0.1)
    u, pos, rot = res.path.at_arc_length(np.linspace(0.0, 1.0, 165))
    s = np.interp(u, d.u, d.s_pose_mm)
    traj = fit_trajectory(
        s, rod_lengths_mm(problem.scene.geometry, pos, rot), kind=FitKind.PIECEWISE
    )
    desired = res.path.dense(0.02)
    cert = certify_trajectory(problem, traj, desired.positions_mm, desired.rotations, limits)
    t = _time(
        lambda: certify_trajectory(problem, traj, desired.positions_mm, desired.rotations, limits),
        repeat,
    )
    print(
        f"paper case certificate: {cert.n_samples} samples, passed={cert.passed}, median {t:.3f} s"
    )

    # docking: a solid fragment pulled out of the bone's end face and tilted on the way
    scene = dataclasses.replace(
        problem.scene,
        spheres=(),
        bone=BoneCylinder(np.array([0.0, 0.0]), BONE_R, 610.0, 700.0, safety_distance_mm=0.5),
        fragment=FragmentCylinder(11.0, FRAG_LEN),
    )
    tilt = Rotation.from_euler("ZYX", [20.0, 8.0, 0.0], degrees=True).as_matrix()
    start = Pose(np.array([0.0, 0.0, 595.0]), tilt)
    goal = Pose(np.array([0.0, 0.0, 610.0]), np.eye(3))
    dock = docking_problem(scene, start, goal)
    f = np.linspace(0.0, 1.0, 61)
    pos, rot = interpolate(start, goal, f)
    traj = fit_trajectory(f * 15.0, rod_lengths_mm(scene.geometry, pos, rot))
    dp, dr = interpolate(start, goal, np.linspace(0.0, 1.0, 4001))
    cert = certify_trajectory(dock, traj, dp, dr, limits)
    t = _time(lambda: certify_trajectory(dock, traj, dp, dr, limits), repeat)
    bone = cert.condition("bone_clearance")
    print(
        f"docking case certificate (fragment + bone, GJK every sample): {cert.n_samples} "
        f"samples, passed={cert.passed}, bone_clearance {bone.worst_margin:.4f} mm "
        f"({bone.detail}), median {t:.3f} s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200, help="random cases checked against SLSQP")
    ap.add_argument("--poses", type=int, default=20000, help="poses for the speed figure")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    bench_kernel(rng, args.poses, args.cases)
    bench_certificates(args.repeat)


if __name__ == "__main__":
    main()
