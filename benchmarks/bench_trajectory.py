"""Trajectory figures on the paper case: prints figures, asserts nothing.

    python benchmarks/bench_trajectory.py [--repeat 3]

For two planner-style polylines around the paper's keep-out sphere (a relaxed
one, and a tight one whose plain B-spline cuts the sphere and is repaired):

* smoothing: status, length before/after, maximum curvature;
* FK deviation (max / RMS, mm and deg) of the piecewise 7th-degree fit (default)
  against the paper's single 7th-degree polynomial, and whether each certifies;
* duration against the time-optimal parameterisation of the same joint path
  under the same per-rod v/a limits, computed by ``toppra`` (PyPI, the peer;
  it need not stop with zero acceleration, so it is a lower bound): the ratio
  (target <= 1.3), for the default limits and two others;
* timings of smoothing, fit and certificate.
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from motion_paths import detour, paper_problem  # noqa: E402

from app.services.motion import DESIRED_RESOLUTION_MM, sample_for_fit  # noqa: E402
from planning.certify import (  # noqa: E402
    CertificateLimits,
    certify_trajectory,
    scene_state_margins,
)
from planning.schedule import FixatorSettings, fixator_schedule  # noqa: E402
from planning.smoothing import smooth_path  # noqa: E402
from planning.trajectory import (  # noqa: E402
    DEFAULT_SAMPLE_SPACING_MM,
    FitKind,
    RodLimits,
    fit_trajectory,
)


def _toppra_duration(s: np.ndarray, lengths: np.ndarray, lim: RodLimits) -> float | None:
    try:
        import toppra as ta
        import toppra.algorithm as algo
        import toppra.constraint as constraint
    except ImportError:  # pragma: no cover
        return None
    ta.setup_logging("WARNING")
    path = ta.SplineInterpolator(s, lengths)
    vel = constraint.JointVelocityConstraint(np.tile([[-lim.v_max_mm_s, lim.v_max_mm_s]], (6, 1)))
    acc = constraint.JointAccelerationConstraint(
        np.tile([[-lim.a_max_mm_s2, lim.a_max_mm_s2]], (6, 1))
    )
    inst = algo.TOPPRA([vel, acc], path, gridpoints=np.linspace(s[0], s[-1], 2001))
    traj = inst.compute_trajectory(0.0, 0.0)
    return None if traj is None else float(traj.duration)


def _best(fn, repeat: int) -> tuple[float, object]:  # type: ignore[no-untyped-def]
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return float(best), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    problem = paper_problem()
    margins = scene_state_margins(problem.scene)
    print("paper case, default limits v_max 2 mm/s, a_max 1 mm/s^2 per rod\n")
    for label, rho in (("relaxed detour (rho 9.5 mm)", 9.5), ("tight detour (rho 7.6 mm)", 7.6)):
        pts, rots = detour(problem, rho)
        t_sm, res = _best(
            partial(smooth_path, problem.start, problem.goal, pts, rots, margins), args.repeat
        )
        print(f"== {label}")
        print(
            f"smoothing: {res.status.value}, {res.repair_rounds} repair rounds, length "
            f"{res.input_length_mm:.3f} -> {res.length_mm:.3f} mm, rotation "
            f"{res.rotation_deg:.2f} deg, max curvature {res.max_curvature_per_mm:.4f} /mm, "
            f"clearance {res.worst_margins['obstacle_clearance']:.3f} mm  ({t_sm * 1e3:.0f} ms)"
        )
        path = res.path
        _, s, lengths = sample_for_fit(problem, path, DEFAULT_SAMPLE_SPACING_MM)
        desired = path.dense(DESIRED_RESOLUTION_MM)
        print(
            "fit        duration_s  toppra_s  ratio  FK max_mm   rms_mm    max_deg   "
            "certified  fit_ms  cert_ms"
        )
        for lim in (RodLimits(2.0, 1.0), RodLimits(5.0, 1.0), RodLimits(1.0, 2.0)):
            peer = _toppra_duration(s, lengths, lim)
            for kind in (FitKind.PIECEWISE, FitKind.SINGLE):
                t_fit, traj = _best(partial(fit_trajectory, s, lengths, lim, kind), args.repeat)
                limits = CertificateLimits(lim.v_max_mm_s, lim.a_max_mm_s2)
                t_c, cert = _best(
                    partial(
                        certify_trajectory,
                        problem,
                        traj,
                        desired.positions_mm,
                        desired.rotations,
                        limits,
                    ),
                    1,
                )
                ratio = f"{traj.duration_s / peer:5.3f}" if peer else "  n/a"
                peer_s = f"{peer:8.2f}" if peer else "     n/a"
                print(
                    f"{kind.value:9s} {traj.duration_s:10.2f}  {peer_s}  {ratio}  "
                    f"{cert.fk_max_deviation_mm:9.2e}  {cert.fk_rms_deviation_mm:8.2e}  "
                    f"{cert.fk_max_deviation_deg:8.2e}  {cert.passed!s:9s}  "
                    f"{t_fit * 1e3:6.0f}  {t_c * 1e3:7.0f}"
                    + (
                        f"   (v {lim.v_max_mm_s:g}, a {lim.a_max_mm_s2:g})"
                        if kind is FitKind.PIECEWISE
                        else ""
                    )
                )
            if lim == RodLimits(2.0, 1.0):
                traj = fit_trajectory(s, lengths, lim)
                ends = (
                    traj.evaluate([0.0, traj.duration_s], 1),
                    traj.evaluate([0.0, traj.duration_s], 2),
                )
                cert = certify_trajectory(
                    problem,
                    traj,
                    desired.positions_mm,
                    desired.rotations,
                    CertificateLimits(lim.v_max_mm_s, lim.a_max_mm_s2),
                )
                print(
                    f"  default fit: end |v| {np.max(np.abs(ends[0])):.1e} mm/s, end |a| "
                    f"{np.max(np.abs(ends[1])):.1e} mm/s^2; certificate margins: "
                    + ", ".join(f"{c.name} {c.worst_margin:.4g} {c.unit}" for c in cert.conditions)
                )
        for k in (1, 2, 4):
            t_fx, fx = _best(
                partial(
                    fixator_schedule,
                    problem.scene.geometry,
                    path,
                    margins,
                    FixatorSettings(adjustments_per_day=k),
                ),
                1,
            )
            print(
                f"fixator 1 mm/day, {k}/day, 0.5 mm graduation: {fx.total_days} days, "
                f"{len(fx.steps)} adjustments ({fx.held_adjustments} hold), max day travel "
                f"{fx.max_day_travel_mm:.3f} mm, final error {fx.final_position_error_mm:.3f} mm, "
                f"{len(fx.flags)} strut flags, passed {fx.passed}  ({t_fx * 1e3:.0f} ms)"
            )
        print()


if __name__ == "__main__":
    main()
