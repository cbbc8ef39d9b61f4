"""Planned polyline -> smoothed path, timed rod trajectory, certificate and schedule.

Pure translation between the CLI/API and the planning core: argparse options in,
plain JSON (mm, deg, s) out. Wiring into ``hexaplan plan``::

    from app.services.motion import add_motion_arguments, motion_json, motion_ok, \\
        motion_options_from_args, motion_requested, write_schedule_csv

    add_motion_arguments(plan_parser)                      # in register()
    ...
    if motion_requested(args):                             # in run(), after planning
        motion = motion_json(problem, positions_mm, rotations,
                             motion_options_from_args(args))
        data.update(motion)                                # smoothed, trajectory, ...
        write_schedule_csv(motion, args.schedule_csv)      # no-op without --schedule-csv
        if not motion_ok(motion):
            exit_code = 1                                  # "not certified"

Nothing is presented as usable unless it passed: a robot schedule is emitted only
for a certified trajectory, a fixator schedule only when its own checks pass;
otherwise ``schedule`` says ``usable: false`` and why, without rows.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from app.reports import rounded as _r
from planning.certify import (
    DEFAULT_CONDITION_NUMBER_MAX,
    DEFAULT_FK_TOLERANCE_DEG,
    DEFAULT_FK_TOLERANCE_MM,
    Certificate,
    CertificateLimits,
    certify_trajectory,
    scene_state_margins,
)
from planning.pose import euler_deg_from_matrix
from planning.robot import forward_kinematics_path, rod_lengths_mm
from planning.scene import PlanningProblem, inflated
from planning.schedule import (
    DEFAULT_ADJUSTMENTS_PER_DAY,
    DEFAULT_GRADUATION_MM,
    DEFAULT_RATE_MM_PER_DAY,
    DEFAULT_SAMPLE_RATE_HZ,
    FixatorSchedule,
    FixatorSettings,
    RobotSchedule,
    fixator_schedule,
    robot_schedule,
)
from planning.smoothing import SmoothingResult, SmoothingSettings, SmoothPath, smooth_path
from planning.trajectory import (
    DEFAULT_A_MAX_MM_S2,
    DEFAULT_SAMPLE_SPACING_MM,
    DEFAULT_V_MAX_MM_S,
    FitKind,
    RodLimits,
    RodTrajectory,
    fit_trajectory,
)

DESIRED_RESOLUTION_MM = 0.02
"""Sampling of the desired path for the FK deviation (well below the tolerance)."""
SMOOTHED_OUTPUT_SPACING_MM = 0.5
"""Spacing of the ``smoothed`` poses in the JSON (pose metric)."""


@dataclass(frozen=True)
class MotionOptions:
    """What ``--smooth`` / ``--schedule`` and their companions ask for (documented defaults)."""

    schedule: str | None = None
    fit: FitKind = FitKind.PIECEWISE
    v_max_mm_s: float = DEFAULT_V_MAX_MM_S
    a_max_mm_s2: float = DEFAULT_A_MAX_MM_S2
    sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ
    rate_mm_per_day: float = DEFAULT_RATE_MM_PER_DAY
    adjustments_per_day: int = DEFAULT_ADJUSTMENTS_PER_DAY
    graduation_mm: float = DEFAULT_GRADUATION_MM
    fk_tolerance_mm: float = DEFAULT_FK_TOLERANCE_MM
    fk_tolerance_deg: float = DEFAULT_FK_TOLERANCE_DEG
    condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX
    sample_spacing_mm: float = DEFAULT_SAMPLE_SPACING_MM
    compare_fits: bool = True
    clearance_buffer_mm: float | None = None
    """Extra clearance kept while planning and smoothing, on top of the safety margins;
    ``None`` = the default for the schedule (:attr:`buffer_mm`)."""

    def __post_init__(self) -> None:
        if self.schedule not in (None, "robot", "fixator"):
            raise ValueError(f"schedule must be 'robot' or 'fixator', got {self.schedule!r}")
        b = self.clearance_buffer_mm
        if b is not None and not (math.isfinite(b) and 0.0 <= b <= 10.0):
            raise ValueError(f"clearance_buffer_mm must be in [0, 10] mm, got {b}")

    @property
    def buffer_mm(self) -> float:
        """Execution buffer in force.

        The certificate accepts an actual (FK) motion up to ``fk_tolerance_mm`` off
        the smoothed path and then checks clearance on that actual motion, with a
        bound for what happens between its samples; so by default a robot plan
        keeps ``fk_tolerance_mm`` of extra clearance, and a path that hugs a
        keep-out zone still certifies. A manual fixator's struts are set to a
        graduation, which moves the fragment off the planned path by up to about
        one graduation, so by default the fixator plan keeps one graduation. The
        certificate and the prescription are checked against the real zones.
        """
        if self.clearance_buffer_mm is not None:
            return self.clearance_buffer_mm
        return self.graduation_mm if self.schedule == "fixator" else self.fk_tolerance_mm


def _bounded(kind: type, lo: float, hi: float, lo_open: bool = True) -> Any:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {kind.__name__}") from err
        ok = (value > lo if lo_open else value >= lo) and value <= hi and math.isfinite(value)
        if not ok:
            bracket = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(f"{value} is outside {bracket}{lo:g}, {hi:g}]")
        return value

    return parse


def add_motion_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the smoothing / trajectory / schedule options to a ``plan`` parser."""
    g = parser.add_argument_group("motion (smoothing, rod trajectory, certificate, schedule)")
    g.add_argument(
        "--smooth",
        action="store_true",
        help="smooth the path (cubic B-spline, repaired until valid), fit the timed rod "
        "trajectory and certify it",
    )
    g.add_argument(
        "--schedule",
        choices=("robot", "fixator"),
        default=None,
        help="add a robot time series or a fixator day-by-day prescription (implies --smooth)",
    )
    g.add_argument(
        "--fit",
        choices=[k.value for k in FitKind],
        default=FitKind.PIECEWISE.value,
        help="rod-length fit: piecewise 7th-degree C3 spline (default) or the paper's single "
        "7th-degree polynomial",
    )
    g.add_argument(
        "--v-max-mm-s",
        type=_bounded(float, 0.0, 1000.0),
        default=DEFAULT_V_MAX_MM_S,
        help=f"rod velocity limit, mm/s (default {DEFAULT_V_MAX_MM_S:g})",
    )
    g.add_argument(
        "--a-max-mm-s2",
        type=_bounded(float, 0.0, 1000.0),
        default=DEFAULT_A_MAX_MM_S2,
        help=f"rod acceleration limit, mm/s^2 (default {DEFAULT_A_MAX_MM_S2:g})",
    )
    g.add_argument(
        "--sample-rate-hz",
        type=_bounded(float, 0.0, 1000.0),
        default=DEFAULT_SAMPLE_RATE_HZ,
        help=f"robot schedule / trajectory sample rate, Hz (default {DEFAULT_SAMPLE_RATE_HZ:g})",
    )
    g.add_argument(
        "--rate-mm-per-day",
        type=_bounded(float, 0.0, 10.0),
        default=DEFAULT_RATE_MM_PER_DAY,
        help=f"fixator correction rate, mm/day (default {DEFAULT_RATE_MM_PER_DAY:g})",
    )
    g.add_argument(
        "--adjustments-per-day",
        type=int,
        choices=(1, 2, 3, 4),
        default=DEFAULT_ADJUSTMENTS_PER_DAY,
        help=f"fixator adjustments a day (default {DEFAULT_ADJUSTMENTS_PER_DAY})",
    )
    g.add_argument(
        "--graduation-mm",
        type=_bounded(float, 0.0, 5.0, lo_open=False),
        default=DEFAULT_GRADUATION_MM,
        help=f"fixator strut scale step, mm; 0 = no rounding (default {DEFAULT_GRADUATION_MM:g})",
    )
    g.add_argument(
        "--fk-tolerance-mm",
        type=_bounded(float, 0.0, 10.0),
        default=DEFAULT_FK_TOLERANCE_MM,
        help="certificate: largest deviation of the actual (FK) motion from the smoothed path, "
        f"mm (default {DEFAULT_FK_TOLERANCE_MM:g}; rotation {DEFAULT_FK_TOLERANCE_DEG:g} deg)",
    )
    g.add_argument(
        "--condition-number-max",
        type=_bounded(float, 1.0, 1e6, lo_open=False),
        default=DEFAULT_CONDITION_NUMBER_MAX,
        help="certificate: largest Jacobian condition number (distance from a singularity; "
        f"default {DEFAULT_CONDITION_NUMBER_MAX:g})",
    )
    g.add_argument(
        "--clearance-buffer-mm",
        type=_bounded(float, 0.0, 10.0, lo_open=False),
        default=None,
        help="extra clearance kept while planning and smoothing, on top of the case's safety "
        "margins (default: one strut graduation for --schedule fixator, else the FK "
        "tolerance); the certificate and the schedule check the real keep-out zones",
    )
    g.add_argument(
        "--schedule-csv",
        default=None,
        metavar="PATH",
        help="also write the schedule as CSV to PATH (only when it is usable)",
    )


def motion_requested(args: argparse.Namespace) -> bool:
    """``--smooth`` or ``--schedule`` was given."""
    return bool(getattr(args, "smooth", False) or getattr(args, "schedule", None))


def motion_options_from_args(args: argparse.Namespace) -> MotionOptions:
    return MotionOptions(
        schedule=args.schedule,
        fit=FitKind(args.fit),
        v_max_mm_s=args.v_max_mm_s,
        a_max_mm_s2=args.a_max_mm_s2,
        sample_rate_hz=args.sample_rate_hz,
        rate_mm_per_day=args.rate_mm_per_day,
        adjustments_per_day=args.adjustments_per_day,
        graduation_mm=args.graduation_mm,
        fk_tolerance_mm=args.fk_tolerance_mm,
        condition_number_max=args.condition_number_max,
        clearance_buffer_mm=getattr(args, "clearance_buffer_mm", None),
    )


@dataclass(frozen=True)
class MotionResult:
    """The core objects behind :func:`motion_json` (for the API and the benchmark)."""

    smoothing: SmoothingResult
    trajectory: RodTrajectory
    certificate: Certificate
    sample_u: np.ndarray
    alternative: tuple[RodTrajectory, Certificate] | None
    robot: RobotSchedule | None
    fixator: FixatorSchedule | None


def _limits(options: MotionOptions) -> CertificateLimits:
    return CertificateLimits(
        v_max_mm_s=options.v_max_mm_s,
        a_max_mm_s2=options.a_max_mm_s2,
        fk_tolerance_mm=options.fk_tolerance_mm,
        fk_tolerance_deg=options.fk_tolerance_deg,
        condition_number_max=options.condition_number_max,
    )


def sample_for_fit(
    problem: PlanningProblem, path: SmoothPath, spacing_mm: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``u``, pose arc length ``s`` (mm) and IK rod lengths ``(M, 6)`` along ``path``."""
    dense = path.dense(min(0.1, spacing_mm / 2))
    m = max(8, int(np.ceil(dense.s_pose_mm[-1] / spacing_mm)) + 1)
    u, pos, rot = path.at_arc_length(np.linspace(0.0, 1.0, m))
    s = np.interp(u, dense.u, dense.s_pose_mm)
    keep = np.concatenate([[True], np.diff(s) > 1e-12])
    return u[keep], s[keep], rod_lengths_mm(problem.scene.geometry, pos[keep], rot[keep])


def run_motion(
    problem: PlanningProblem,
    waypoint_positions_mm: ArrayLike,
    waypoint_rotations: ArrayLike,
    options: MotionOptions | None = None,
) -> MotionResult:
    """Smooth, fit, certify and (optionally) schedule a planned polyline."""
    opts = options or MotionOptions()
    margins = scene_state_margins(problem.scene, opts.condition_number_max)
    # smoothing keeps the execution buffer; certificate and schedules check the real scene
    smoothing_margins = (
        scene_state_margins(inflated(problem.scene, opts.buffer_mm), opts.condition_number_max)
        if opts.buffer_mm > 0.0
        else margins
    )
    smoothing = smooth_path(
        problem.start,
        problem.goal,
        waypoint_positions_mm,
        waypoint_rotations,
        smoothing_margins,
        SmoothingSettings(),
    )
    path = smoothing.path
    u, s, lengths = sample_for_fit(problem, path, opts.sample_spacing_mm)
    limits = RodLimits(opts.v_max_mm_s, opts.a_max_mm_s2)
    desired = path.dense(DESIRED_RESOLUTION_MM)
    cert_limits = _limits(opts)

    def fit_and_certify(kind: FitKind) -> tuple[RodTrajectory, Certificate]:
        traj = fit_trajectory(s, lengths, limits, kind)
        cert = certify_trajectory(
            problem, traj, desired.positions_mm, desired.rotations, cert_limits
        )
        return traj, cert

    trajectory, certificate = fit_and_certify(opts.fit)
    alternative = None
    if opts.compare_fits:
        other = FitKind.SINGLE if opts.fit is FitKind.PIECEWISE else FitKind.PIECEWISE
        alternative = fit_and_certify(other)
    robot = None
    fixator = None
    if opts.schedule == "robot" and certificate.passed and smoothing.passed:
        robot = robot_schedule(trajectory, opts.sample_rate_hz)
    if opts.schedule == "fixator" and smoothing.passed:
        fixator = fixator_schedule(
            problem.scene.geometry,
            path,
            margins,
            FixatorSettings(
                rate_mm_per_day=opts.rate_mm_per_day,
                adjustments_per_day=opts.adjustments_per_day,
                graduation_mm=opts.graduation_mm,
            ),
        )
    return MotionResult(smoothing, trajectory, certificate, u, alternative, robot, fixator)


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
        "position_mm": _r(sp),
        "euler_deg": _r(euler_deg_from_matrix(sr)),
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
                "reason": "the smoothed path did not pass its validity check",
            }
        elif fx.passed:
            schedule = {"usable": True, **fx.as_dict()}
        else:
            body = fx.as_dict()
            body.pop("rows")
            schedule = {
                "usable": False,
                "reason": "the prescription did not pass its own checks (rate, strut range, "
                "clearance)",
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
    """Write a usable schedule from :func:`motion_json` output as CSV; ``False`` if none."""
    sched = data.get("schedule")
    if path is None or not sched or not sched.get("usable"):
        return False
    if sched["kind"] == "robot":
        header = (
            ["t_s"]
            + [f"rod{i}_mm" for i in range(1, 7)]
            + [f"rod{i}_v_mm_s" for i in range(1, 7)]
            + [f"rod{i}_a_mm_s2" for i in range(1, 7)]
        )
        rows = [
            [t, *ls, *vs, *acc]
            for t, ls, vs, acc in zip(
                sched["t_s"],
                sched["rod_lengths_mm"],
                sched["rod_velocities_mm_s"],
                sched["rod_accelerations_mm_s2"],
                strict=True,
            )
        ]
    else:
        header = (
            ["day", "adjustment"]
            + [f"strut{i}_mm" for i in range(1, 7)]
            + ["x_mm", "y_mm", "z_mm", "step_mm"]
        )
        rows = [
            [r["day"], r["adjustment"], *r["strut_lengths_mm"], *r["position_mm"], r["step_mm"]]
            for r in sched["rows"]
        ]
    text = ",".join(header) + "\n" + "\n".join(",".join(str(x) for x in row) for row in rows)
    Path(path).write_text(text + "\n", encoding="utf-8")
    return True
