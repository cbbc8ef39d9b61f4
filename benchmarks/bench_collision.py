"""Cost of the whole-robot collision model (prints figures, not a timed test).

    python benchmarks/bench_collision.py [--repetitions N] [--pairs-only]

Per-call cost of the fragment-bone distance :func:`cylinder_cylinder_clearance_mm`
at batches of 1, 8 and 64 docking pairs (a fragment, r 10 mm, tilted up to 30 deg
under the bone's end face, r 12 mm), against the former kernel (alternating
projections, kept below as :func:`_projections_bracket_mm` for this comparison), with
how far each lower bound lies below the other; per-state cost of
:meth:`StateValidator.check` and :meth:`StateValidator.margins` (batches of 2 and 1000
states) on three scenes -- the paper case (spheres only), the paper case with rings
modelled (8 mm tube), and a docking scene with a solid fragment and an offset bone --
and the median time per plan of the default planner on the paper case
(post-processed, seeds 0..N-1).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import timeit
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.collision import (
    _DIRECTIONS,
    cylinder_cylinder_clearance_mm,
    cylinder_support_mm,
)
from planning.planners import PostprocessConfig, plan
from planning.scene import BoneCylinder, FragmentCylinder, Scene, docking_problem
from planning.units import FloatArray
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


_CONVERGED_MM = 1e-10
_EPS = 1e-12


def _norm(a: FloatArray) -> FloatArray:
    return np.asarray(np.sqrt(np.einsum("...i,...i->...", a, a)), dtype=float)


def _cylinder_projector(
    e0: FloatArray, e1: FloatArray, radius_mm: float
) -> Callable[[FloatArray], FloatArray]:
    """:func:`project_onto_cylinder_mm` onto fixed cylinders, their axes computed once."""
    axis = e1 - e0
    length = _norm(axis)
    u = axis / np.maximum(length, _EPS)[..., None]

    def project(points_mm: FloatArray) -> FloatArray:
        rel = points_mm - e0
        s = np.einsum("...i,...i->...", rel, u)
        radial = rel - s[..., None] * u
        rho = np.sqrt(np.einsum("...i,...i->...", radial, radial))
        scale = np.minimum(1.0, radius_mm / np.maximum(rho, _EPS))
        s_clipped = np.minimum(np.maximum(s, 0.0), length)
        return np.asarray(e0 + s_clipped[..., None] * u + scale[..., None] * radial, dtype=float)

    return project


def _projections_bracket_mm(
    a0: FloatArray,
    a1: FloatArray,
    radius_a_mm: float,
    b0: FloatArray,
    b1: FloatArray,
    radius_b_mm: float,
    iterations: int,
) -> tuple[FloatArray, FloatArray]:
    """The former kernel of :func:`cylinder_cylinder_clearance_mm`, verbatim (``(N, 3)`` ends).

    The separating-axis bound over the fixed directions (axes, their cross product,
    ``_DIRECTIONS``) is computed once; the projections stop early once no point
    moves by more than ``_CONVERGED_MM``.
    """
    n = a0.shape[0]
    ua = a1 - a0
    ub = b1 - b0
    cross = np.cross(ua, ub)
    fixed = np.concatenate(
        [
            np.stack([ua, -ua, ub, -ub, cross, -cross], axis=1),
            np.broadcast_to(_DIRECTIONS, (n, *_DIRECTIONS.shape)),
        ],
        axis=1,
    )
    fixed_lower = np.max(_separations_mm(fixed, a0, a1, radius_a_mm, b0, b1, radius_b_mm), axis=1)

    def bracket(pa: FloatArray, pb: FloatArray) -> tuple[FloatArray, FloatArray]:
        gap = pb - pa
        along = _separations_mm(gap[:, None, :], a0, a1, radius_a_mm, b0, b1, radius_b_mm)
        return np.maximum(fixed_lower, along[:, 0]), _norm(gap)

    project_a = _cylinder_projector(a0, a1, radius_a_mm)
    project_b = _cylinder_projector(b0, b1, radius_b_mm)
    pa = 0.5 * (a0 + a1)
    pb = project_b(pa)
    for step in range(1, iterations + 1):
        pa_new = project_a(pb)
        pb_new = project_b(pa_new)
        if step % 4 == 0:  # every 4th step (the test costs a few projections' overhead)
            moved = max(
                np.max(np.abs(pa_new - pa), initial=0.0), np.max(np.abs(pb_new - pb), initial=0.0)
            )
            if moved <= _CONVERGED_MM:  # a fixed point: more steps change nothing
                pa, pb = pa_new, pb_new
                break
        pa, pb = pa_new, pb_new
    lower, upper = bracket(pa, pb)
    return np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)


def _separations_mm(
    dirs: FloatArray,
    a0: FloatArray,
    a1: FloatArray,
    radius_a_mm: float,
    b0: FloatArray,
    b1: FloatArray,
    radius_b_mm: float,
) -> FloatArray:
    """``(N, D)`` separations ``min_B d.x - max_A d.x`` along directions ``(N, D, 3)``.

    Each is a lower bound of the signed clearance; near-zero directions give ``-inf``.
    """
    norms = _norm(dirs)
    ok = norms > 1e-9
    unit = dirs / np.where(ok, norms, 1.0)[..., None]
    sep = -(
        cylinder_support_mm(b0[:, None, :], b1[:, None, :], radius_b_mm, -unit)
        + cylinder_support_mm(a0[:, None, :], a1[:, None, :], radius_a_mm, unit)
    )
    return np.asarray(np.where(ok, sep, -np.inf), dtype=float)


def docking_pairs(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """End centres ``(n, 3)`` of fragments (r 10, 60 mm) near the bone's end face."""
    top = np.column_stack(
        [rng.uniform(-20.0, 20.0, n), rng.uniform(-20.0, 20.0, n), rng.uniform(596.0, 601.0, n)]
    )
    tilt = Rotation.from_euler(
        "zx", np.column_stack([rng.uniform(0, 360, n), rng.uniform(0, 30, n)]), degrees=True
    )
    return top, top + 60.0 * tilt.apply([0.0, 0.0, -1.0])


def bench_pairs(repeat: int = 5) -> None:
    """Per-call time of the fragment-bone distance, before and after, at three batches."""
    rng = np.random.default_rng(1)
    b0, b1 = np.array([0.0, 0.0, 600.0]), np.array([0.0, 0.0, 700.0])
    a0, a1 = docking_pairs(rng, 2000)
    new_lo, _ = cylinder_cylinder_clearance_mm(a0, a1, 10.0, b0, b1, 12.0)
    old_lo, _ = _projections_bracket_mm(
        a0, a1, 10.0, np.broadcast_to(b0, a0.shape), np.broadcast_to(b1, a0.shape), 12.0, 40
    )
    apart = new_lo > 0.0
    print(
        f"fragment-bone pairs: {apart.sum()} of {a0.shape[0]} apart; former lower bound below "
        f"the new one by up to {np.max(new_lo - old_lo):.4f} mm (median "
        f"{np.median((new_lo - old_lo)[apart]):.2e}); new above former by at most "
        f"{max(np.max(old_lo - new_lo), 0.0):.2e} mm"
    )
    for n in (1, 8, 64):
        per = []
        for before in (True, False):
            calls = []
            for k in range(20):
                p0, p1 = a0[k * n : (k + 1) * n], a1[k * n : (k + 1) * n]
                if not before:
                    calls.append(
                        lambda p0=p0, p1=p1: cylinder_cylinder_clearance_mm(
                            p0, p1, 10.0, b0, b1, 12.0, refine_below_mm=30.0
                        )
                    )
                else:
                    q0, q1 = np.broadcast_to(b0, p0.shape), np.broadcast_to(b1, p0.shape)
                    calls.append(
                        lambda p0=p0, p1=p1, q0=q0, q1=q1: _projections_bracket_mm(
                            p0, p1, 10.0, q0, q1, 12.0, 40
                        )
                    )
            best = min(
                timeit.repeat(lambda calls=calls: [c() for c in calls], number=5, repeat=repeat)
            )
            per.append(best / (5 * len(calls)))
        print(
            f"cylinder_cylinder N={n:3d}  before {1e3 * per[0]:7.3f} ms/call  "
            f"after {1e3 * per[1]:7.3f} ms/call  speed-up {per[0] / per[1]:5.2f}x"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repetitions", type=int, default=20)
    ap.add_argument("--pairs-only", action="store_true", help="only the fragment-bone pairs")
    args = ap.parse_args()
    bench_pairs()
    if args.pairs_only:
        return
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
