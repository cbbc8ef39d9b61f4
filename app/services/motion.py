"""Motion stage as the CLI and the API see it: settings in, plain JSON (mm, deg, s) out.

The stage itself (smooth -> fit -> certify -> schedule) is domain logic in
:mod:`planning.pipeline`; this module only translates: :func:`motion_result_json`
turns its typed :class:`MotionResult` into the ``smoothed``, ``trajectory``,
``certificate`` and ``schedule`` keys, :func:`write_schedule_csv` writes a usable
schedule. Options come from :class:`app.schemas.options.PlanOptions` (the CLI flags
and the REST body alike); nothing here parses arguments.

Nothing is presented as usable unless it passed: a robot schedule is emitted only
for a certified trajectory, a fixator schedule only when its own checks pass;
otherwise ``schedule`` says ``usable: false`` and why, without rows.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from app.reports import rounded as _r
from planning import pipeline
from planning.pipeline import (
    DESIRED_RESOLUTION_MM,
    MotionOutcome,
    MotionSettings,
    sample_for_fit,
)
from planning.pose import euler_deg_from_matrix
from planning.robot import forward_kinematics_path
from planning.scene import PlanningProblem

__all__ = [
    "DESIRED_RESOLUTION_MM",
    "MotionOptions",
    "MotionResult",
    "full_precision",
    "motion_json",
    "motion_ok",
    "motion_result_json",
    "run_motion",
    "sample_for_fit",
    "write_schedule_csv",
]

SMOOTHED_OUTPUT_SPACING_MM = 0.5
"""Spacing of the ``smoothed`` poses in the JSON (pose metric)."""


def full_precision(x: ArrayLike) -> Any:
    """A float array as nested lists at full precision, for a returned path.

    Paths are written unrounded so that what is written is itself valid: a path
    touching a keep-out zone, rounded to 6 decimals, would read as penetrating
    by ~1e-7 mm to anyone re-checking the JSON.
    """
    return np.asarray(x, dtype=float).tolist()


MotionOptions = MotionSettings
"""What ``--smooth`` / ``--schedule`` and their companions ask for: the core's
:class:`planning.pipeline.MotionSettings` (frozen, bounded, documented defaults)."""
MotionResult = MotionOutcome
"""The core objects behind :func:`motion_json` (:class:`planning.pipeline.MotionOutcome`)."""


def run_motion(
    problem: PlanningProblem,
    waypoint_positions_mm: ArrayLike,
    waypoint_rotations: ArrayLike,
    options: MotionOptions | None = None,
) -> MotionResult:
    """Smooth, fit, certify and (optionally) schedule a planned polyline (the core's stage)."""
    out = pipeline.run_motion(problem, waypoint_positions_mm, waypoint_rotations, options)
    assert out is not None  # only a should_stop() makes it None
    return out


def _clean(x: Any) -> Any:
    """JSON-safe: numpy to lists, non-finite floats to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, np.generic):
        return _clean(x.item())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    return x


def motion_result_json(
    problem: PlanningProblem, result: MotionResult, options: MotionOptions
) -> dict[str, Any]:
    """Plain JSON of a :class:`MotionResult` (keys ``smoothed``, ``trajectory``, ...)."""
    sm = result.smoothing
    path = sm.path
    n_out = max(2, int(np.ceil(sm.length_mm / SMOOTHED_OUTPUT_SPACING_MM)) + 1)
    _, sp, sr = path.at_arc_length(np.linspace(0.0, 1.0, n_out))
    smoothed = {
        **sm.as_dict(),
        "clearance_buffer_mm": options.buffer_mm,
        "position_mm": full_precision(sp),
        "euler_deg": full_precision(euler_deg_from_matrix(sr)),
    }

    traj = result.trajectory
    tf = traj.duration_s
    n = int(np.floor(tf * options.sample_rate_hz + 1e-9)) + 1
    t = np.arange(n) / options.sample_rate_hz
    t = np.append(t, tf) if t[-1] < tf - 1e-12 else np.concatenate([t[:-1], [tf]])
    lengths = traj.evaluate(t, 0)
    u_t = np.interp(t, traj.sample_t_s, result.sample_u)
    des_p, _ = path.evaluate(u_t)
    g = problem.scene.geometry
    fk = forward_kinematics_path(g, lengths, problem.start.position_mm, problem.start.rotation)
    cert = result.certificate
    trajectory: dict[str, Any] = {
        "fit": traj.kind.value,
        "duration_s": tf,
        "v_max_mm_s": options.v_max_mm_s,
        "a_max_mm_s2": options.a_max_mm_s2,
        "max_abs_velocity_mm_s": _r(traj.max_abs_velocity_mm_s, 9),
        "max_abs_acceleration_mm_s2": _r(traj.max_abs_acceleration_mm_s2, 9),
        "end_velocity_mm_s": float(np.max(np.abs(traj.evaluate([0.0, tf], 1)))),
        "end_acceleration_mm_s2": float(np.max(np.abs(traj.evaluate([0.0, tf], 2)))),
        "fk_max_deviation_mm": cert.fk_max_deviation_mm,
        "fk_rms_deviation_mm": cert.fk_rms_deviation_mm,
        "fk_max_deviation_deg": cert.fk_max_deviation_deg,
        "fk_rms_deviation_deg": cert.fk_rms_deviation_deg,
        "n_fit_samples": len(traj.sample_t_s),
        "coefficients": None if traj.coefficients is None else _r(traj.coefficients, 12),
        "sample_rate_hz": options.sample_rate_hz,
        "t_s": _r(t),
        "rod_lengths_mm": _r(lengths),
        "rod_velocities_mm_s": _r(traj.evaluate(t, 1)),
        "rod_accelerations_mm_s2": _r(traj.evaluate(t, 2)),
        "desired_position_mm": _r(des_p),
        "fk_position_mm": _r(fk.position_mm),
        "fk_euler_deg": _r(euler_deg_from_matrix(fk.rotation)),
    }
    if result.alternative is not None:
        alt, alt_cert = result.alternative
        trajectory["comparison"] = {
            "fit": alt.kind.value,
            "duration_s": alt.duration_s,
            "fk_max_deviation_mm": alt_cert.fk_max_deviation_mm,
            "fk_rms_deviation_mm": alt_cert.fk_rms_deviation_mm,
            "fk_max_deviation_deg": alt_cert.fk_max_deviation_deg,
            "fk_rms_deviation_deg": alt_cert.fk_rms_deviation_deg,
            "certified": alt_cert.passed,
            "failed": list(alt_cert.failed),
        }
    certificate = cert.as_dict()
    certificate["passed"] = bool(cert.passed and sm.passed)
    if not sm.passed:
        certificate["failed"] = [*certificate["failed"], "smoothed_path"]  # type: ignore[misc]
    # the arrays stay for inspection and the 3D view, but only a certified one is usable
    trajectory["usable"] = certificate["passed"]

    schedule: dict[str, Any] | None = None
    if options.schedule == "robot":
        if result.robot is not None:
            schedule = {"usable": True, **result.robot.as_dict()}
        else:
            schedule = {
                "kind": "robot",
                "usable": False,
                "reason": "the trajectory did not pass the certificate: "
                + ", ".join(certificate["failed"]),  # type: ignore[arg-type]
            }
    elif options.schedule == "fixator":
        fx = result.fixator
        if fx is None:
            schedule = {
                "kind": "fixator",
                "usable": False,
                "reason": "no prescription for a motion that did not pass the certificate: "
                + ", ".join(certificate["failed"]),  # type: ignore[arg-type]
            }
        elif fx.passed:
            schedule = {"usable": True, **fx.as_dict()}
        else:
            body = fx.as_dict()
            body.pop("rows")
            why = [fx.failure.message] if fx.failure is not None else []
            why += list(fx.notes)
            if fx.flags:
                first = fx.flags[0].as_dict()["message"]
                why.append(f"{len(fx.flags)} strut range flag(s), first: {first}")
            schedule = {
                "usable": False,
                "reason": "the prescription did not pass its own checks (rate, strut range, "
                "clearance)" + (": " + "; ".join(why) if why else ""),
                **body,
            }
    return {
        "smoothed": _clean(smoothed),
        "trajectory": _clean(trajectory),
        "certificate": _clean(certificate),
        "schedule": _clean(schedule),
    }


def motion_json(
    problem: PlanningProblem,
    waypoint_positions_mm: ArrayLike,
    waypoint_rotations: ArrayLike,
    options: MotionOptions | None = None,
) -> dict[str, Any]:
    """Smooth, time, certify and schedule a planned polyline; plain JSON.

    Parameters
    ----------
    problem : PlanningProblem
    waypoint_positions_mm : (N, 3) float
        The planner's path, start exactly first and goal exactly last.
    waypoint_rotations : (N, 3, 3) float
    options : MotionOptions, optional

    Returns
    -------
    dict
        ``smoothed``, ``trajectory``, ``certificate``, ``schedule`` (``None`` without
        ``--schedule``).
    """
    opts = options or MotionOptions()
    return motion_result_json(
        problem, run_motion(problem, waypoint_positions_mm, waypoint_rotations, opts), opts
    )


def motion_ok(data: dict[str, Any]) -> bool:
    """Certified, and the schedule (if one was asked for) is usable."""
    sched = data.get("schedule")
    return bool(data["certificate"]["passed"]) and (sched is None or bool(sched["usable"]))


def write_schedule_csv(data: dict[str, Any], path: str | None) -> bool:
    """Write a usable schedule from :func:`motion_json` output as CSV; ``False`` if none.

    The text is :func:`app.reports.schedule_csv_text` (the CLI's ``--schedule-csv``).
    """
    from app.reports import schedule_csv_text

    text = schedule_csv_text(data.get("schedule"))
    if path is None or text is None:
        return False
    Path(path).write_text(text, encoding="utf-8")
    return True
