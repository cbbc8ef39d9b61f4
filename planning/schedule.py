"""Schedules: a robot's rod time series, and a manual fixator's day-by-day prescription.

Robot
-----
:func:`robot_schedule` samples a certified :class:`~planning.trajectory.RodTrajectory`
at a sample rate: ``t``, six rod lengths, velocities and accelerations.

Fixator
-------
:func:`fixator_schedule` turns the smoothed path into daily strut settings for a
hexapod external fixator adjusted by hand, ``adjustments_per_day`` (1-4) times
a day, each strut set to a multiple of ``graduation_mm`` (the strut's scale).

* Pacing: target poses are placed along the path so that each adjustment
  advances the reference point (platform origin) by at most
  ``pace_fraction * rate_mm_per_day / adjustments_per_day`` of arc length and
  turns the fragment by at most the same fraction of
  ``rotation_rate_deg_per_day / adjustments_per_day``.
* Rounding with a guarantee: for every adjustment the six lengths are chosen
  among the 64 floor/ceil roundings of the target lengths (and of points part
  way to it) or "leave every strut as it is"; a choice is admissible only if
  the pose it produces (first-order, then verified by Newton forward
  kinematics), added to the day's earlier moves, keeps the day's *travel* of
  the reference point (sum of its moves between adjustments) within
  ``rate_mm_per_day`` and its turning within ``rotation_rate_deg_per_day``.
  The pose must also meet every state condition. Among admissible choices the
  one nearest the target is taken (errors do not accumulate). Holding all
  struts is always admissible, so the guarantee always holds: **no day moves
  the actual reference point more than the rate, neither net nor summed over
  its adjustments** -- verified on the forward kinematics of the rounded
  lengths and reported (``max_day_travel_mm``).
  A schedule that lags behind its targets catches up with extra adjustments
  at the end.
* The last setting is the goal's lengths rounded to the graduation; the
  residual pose error this leaves is reported.
* Every strut length outside the strut range is flagged with its day.
* The actual poses and the straight moves between them are checked with the
  certificate's state conditions.
"""

from __future__ import annotations

import io
import itertools
from dataclasses import dataclass, field

import numpy as np

from planning.certify import STATE_CONDITIONS, StateMargins
from planning.errors import InvalidInputError
from planning.pose import Pose, euler_deg_from_matrix, interpolate, rotation_angle_rad
from planning.robot import (
    HexapodGeometry,
    _rotation_from_vector,
    forward_kinematics,
    jacobian,
    rod_lengths_mm,
)
from planning.smoothing import SmoothPath
from planning.trajectory import RodTrajectory
from planning.units import FloatArray, deg_from_rad, rad_from_deg

DEFAULT_SAMPLE_RATE_HZ = 10.0
DEFAULT_RATE_MM_PER_DAY = 1.0
DEFAULT_ROTATION_RATE_DEG_PER_DAY = 1.0
DEFAULT_ADJUSTMENTS_PER_DAY = 1
DEFAULT_GRADUATION_MM = 0.5
DEFAULT_PACE_FRACTION = 0.9
_MAX_CATCH_UP_FACTOR = 4  # extra adjustments allowed, as a multiple of the planned count
_CHECK_RESOLUTION_MM = 0.1


# --------------------------------------------------------------------------------------
# robot
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RobotSchedule:
    """Rod set-points at a fixed sample rate (the last sample is exactly at ``t_f``).

    Attributes
    ----------
    sample_rate_hz : float
    t_s : (N,) float
    rod_lengths_mm, rod_velocities_mm_s, rod_accelerations_mm_s2 : (N, 6) float
    """

    sample_rate_hz: float
    t_s: FloatArray
    rod_lengths_mm: FloatArray
    rod_velocities_mm_s: FloatArray
    rod_accelerations_mm_s2: FloatArray

    def as_dict(self, decimals: int = 6) -> dict[str, object]:
        def r(x: FloatArray) -> object:
            return np.round(x, decimals).tolist()

        return {
            "kind": "robot",
            "sample_rate_hz": self.sample_rate_hz,
            "n_samples": len(self.t_s),
            "duration_s": float(self.t_s[-1]),
            "t_s": r(self.t_s),
            "rod_lengths_mm": r(self.rod_lengths_mm),
            "rod_velocities_mm_s": r(self.rod_velocities_mm_s),
            "rod_accelerations_mm_s2": r(self.rod_accelerations_mm_s2),
        }

    def to_csv(self, decimals: int = 6) -> str:
        header = (
            ["t_s"]
            + [f"rod{i}_mm" for i in range(1, 7)]
            + [f"rod{i}_v_mm_s" for i in range(1, 7)]
            + [f"rod{i}_a_mm_s2" for i in range(1, 7)]
        )
        rows = np.column_stack(
            [self.t_s, self.rod_lengths_mm, self.rod_velocities_mm_s, self.rod_accelerations_mm_s2]
        )
        buf = io.StringIO()
        buf.write(",".join(header) + "\n")
        for row in rows:
            buf.write(",".join(f"{x:.{decimals}f}" for x in row) + "\n")
        return buf.getvalue()


def robot_schedule(
    trajectory: RodTrajectory, sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ
) -> RobotSchedule:
    """Sample a rod trajectory at ``sample_rate_hz`` (0 < rate <= 1000 Hz)."""
    if not (np.isfinite(sample_rate_hz) and 0.0 < sample_rate_hz <= 1000.0):
        raise InvalidInputError(f"sample_rate_hz must be in (0, 1000], got {sample_rate_hz}")
    tf = trajectory.duration_s
    n = int(np.floor(tf * sample_rate_hz + 1e-9)) + 1
    t = np.arange(n) / sample_rate_hz
    if t[-1] < tf - 1e-12:
        t = np.append(t, tf)
    else:
        t[-1] = tf
    return RobotSchedule(
        sample_rate_hz=float(sample_rate_hz),
        t_s=t,
        rod_lengths_mm=trajectory.evaluate(t, 0),
        rod_velocities_mm_s=trajectory.evaluate(t, 1),
        rod_accelerations_mm_s2=trajectory.evaluate(t, 2),
    )


# --------------------------------------------------------------------------------------
# fixator
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FixatorSettings:
    """Settings of :func:`fixator_schedule` (bounded, documented).

    Attributes
    ----------
    rate_mm_per_day : float
        Largest daily movement of the reference point, (0, 10] mm/day (default 1).
    adjustments_per_day : int
        1 to 4.
    graduation_mm : float
        Strut scale step the lengths are rounded to, [0, 5] mm (0: no rounding).
    rotation_rate_deg_per_day : float
        Largest daily rotation of the fragment, (0, 30] deg/day (default 1).
    pace_fraction : float
        Planned advance per adjustment as a fraction of the limit, (0, 1] (default 0.9):
        headroom for rounding, so the schedule rarely has to hold.
    """

    rate_mm_per_day: float = DEFAULT_RATE_MM_PER_DAY
    adjustments_per_day: int = DEFAULT_ADJUSTMENTS_PER_DAY
    graduation_mm: float = DEFAULT_GRADUATION_MM
    rotation_rate_deg_per_day: float = DEFAULT_ROTATION_RATE_DEG_PER_DAY
    pace_fraction: float = DEFAULT_PACE_FRACTION

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate_mm_per_day) and 0.0 < self.rate_mm_per_day <= 10.0):
            raise InvalidInputError(
                f"rate_mm_per_day must be in (0, 10], got {self.rate_mm_per_day}"
            )
        if self.adjustments_per_day not in (1, 2, 3, 4):
            raise InvalidInputError(
                f"adjustments_per_day must be 1, 2, 3 or 4, got {self.adjustments_per_day}"
            )
        if not (np.isfinite(self.graduation_mm) and 0.0 <= self.graduation_mm <= 5.0):
            raise InvalidInputError(f"graduation_mm must be in [0, 5], got {self.graduation_mm}")
        if not (0.0 < self.rotation_rate_deg_per_day <= 30.0):
            raise InvalidInputError(
                "rotation_rate_deg_per_day must be in (0, 30], got "
                f"{self.rotation_rate_deg_per_day}"
            )
        if not (0.0 < self.pace_fraction <= 1.0):
            raise InvalidInputError(f"pace_fraction must be in (0, 1], got {self.pace_fraction}")

    @property
    def step_limit_mm(self) -> float:
        return self.rate_mm_per_day / self.adjustments_per_day

    @property
    def step_limit_deg(self) -> float:
        return self.rotation_rate_deg_per_day / self.adjustments_per_day


@dataclass(frozen=True)
class FixatorStep:
    """One adjustment: set the struts to ``strut_lengths_mm``.

    ``position_mm`` / ``euler_deg`` are the *actual* pose these (rounded) lengths give
    (forward kinematics); ``step_mm`` / ``step_deg`` its move from the previous setting.
    """

    day: int
    adjustment: int
    strut_lengths_mm: FloatArray
    position_mm: FloatArray
    euler_deg: FloatArray
    step_mm: float
    step_deg: float
    held: bool

    def as_dict(self, decimals: int = 4) -> dict[str, object]:
        return {
            "day": self.day,
            "adjustment": self.adjustment,
            "strut_lengths_mm": np.round(self.strut_lengths_mm, decimals).tolist(),
            "position_mm": np.round(self.position_mm, decimals).tolist(),
            "euler_deg": np.round(self.euler_deg, decimals).tolist(),
            "step_mm": round(self.step_mm, decimals),
            "step_deg": round(self.step_deg, decimals),
            "held": self.held,
        }


@dataclass(frozen=True)
class StrutFlag:
    """A strut set outside its range. ``strut`` is 1-based."""

    strut: int
    day: int
    adjustment: int
    length_mm: float
    limit_mm: float
    kind: str

    def as_dict(self) -> dict[str, object]:
        return {
            "strut": self.strut,
            "day": self.day,
            "adjustment": self.adjustment,
            "length_mm": self.length_mm,
            "limit_mm": self.limit_mm,
            "kind": self.kind,
            "message": (
                f"strut {self.strut} length {self.length_mm:.2f} mm is "
                f"{'above the maximum' if self.kind == 'above_max' else 'below the minimum'} "
                f"{self.limit_mm:g} mm on day {self.day} (adjustment {self.adjustment})"
            ),
        }


@dataclass(frozen=True)
class FixatorSchedule:
    """Day-by-day prescription; see the module docstring for its guarantee.

    Attributes
    ----------
    settings : FixatorSettings
    start_strut_lengths_mm : (6,) float
        Lengths at the start pose (day 0), unrounded.
    steps : tuple of FixatorStep
    total_days : int
    flags : tuple of StrutFlag
    max_day_net_mm, max_day_travel_mm : float
        Largest net displacement of the reference point over a day, and largest sum of
        its adjustment moves over a day (actual poses).
    max_day_rotation_deg : float
    final_position_error_mm, final_rotation_error_deg : float
        Actual final pose against the goal (rounding residual).
    state_worst_margins : dict of float
        Certificate state conditions over the actual poses and the moves between them.
    passed : bool
        Rate respected every day, no strut flag, every state condition >= 0.
    """

    settings: FixatorSettings
    start_strut_lengths_mm: FloatArray
    steps: tuple[FixatorStep, ...]
    total_days: int
    flags: tuple[StrutFlag, ...]
    max_day_net_mm: float
    max_day_travel_mm: float
    max_day_rotation_deg: float
    final_position_error_mm: float
    final_rotation_error_deg: float
    state_worst_margins: dict[str, float]
    passed: bool
    held_adjustments: int = 0
    notes: tuple[str, ...] = field(default=())

    def as_dict(self) -> dict[str, object]:
        s = self.settings
        return {
            "kind": "fixator",
            "rate_mm_per_day": s.rate_mm_per_day,
            "rotation_rate_deg_per_day": s.rotation_rate_deg_per_day,
            "adjustments_per_day": s.adjustments_per_day,
            "graduation_mm": s.graduation_mm,
            "total_days": self.total_days,
            "total_adjustments": len(self.steps),
            "held_adjustments": self.held_adjustments,
            "start_strut_lengths_mm": np.round(self.start_strut_lengths_mm, 4).tolist(),
            "max_day_net_mm": self.max_day_net_mm,
            "max_day_travel_mm": self.max_day_travel_mm,
            "max_day_rotation_deg": self.max_day_rotation_deg,
            "final_position_error_mm": self.final_position_error_mm,
            "final_rotation_error_deg": self.final_rotation_error_deg,
            "flags": [f.as_dict() for f in self.flags],
            "state_worst_margins": self.state_worst_margins,
            "passed": self.passed,
            "notes": list(self.notes),
            "rows": [st.as_dict() for st in self.steps],
        }

    def to_csv(self) -> str:
        header = (
            ["day", "adjustment"]
            + [f"strut{i}_mm" for i in range(1, 7)]
            + ["x_mm", "y_mm", "z_mm", "euler_z_deg", "euler_y_deg", "euler_x_deg", "step_mm"]
            + ["flag"]
        )
        flagged: dict[tuple[int, int], list[str]] = {}
        for f in self.flags:
            flagged.setdefault((f.day, f.adjustment), []).append(f"strut{f.strut}:{f.kind}")
        buf = io.StringIO()
        buf.write(",".join(header) + "\n")
        start = [0, 0, *np.round(self.start_strut_lengths_mm, 4).tolist()]
        buf.write(",".join(str(x) for x in start) + ",,,,,,,,start\n")
        for st in self.steps:
            vals = [
                str(st.day),
                str(st.adjustment),
                *[f"{x:.4f}" for x in st.strut_lengths_mm],
                *[f"{x:.4f}" for x in st.position_mm],
                *[f"{x:.4f}" for x in st.euler_deg],
                f"{st.step_mm:.4f}",
                " ".join(flagged.get((st.day, st.adjustment), [])),
            ]
            buf.write(",".join(vals) + "\n")
        return buf.getvalue()


def _round_to(x: FloatArray, g: float) -> FloatArray:
    if g <= 0:
        return x.copy()
    return np.asarray(np.round(x / g) * g, dtype=float)


def _pacing_parameters(path: SmoothPath, cfg: FixatorSettings) -> FloatArray:
    """Target path parameters, evenly spaced in the binding one of arc length and angle."""
    d = path.dense(_CHECK_RESOLUTION_MM)
    ds = np.diff(d.s_position_mm) / (cfg.pace_fraction * cfg.step_limit_mm)
    dth = deg_from_rad(rotation_angle_rad(d.rotations[:-1], d.rotations[1:])) / (
        cfg.pace_fraction * cfg.step_limit_deg
    )
    q = np.concatenate([[0.0], np.cumsum(np.maximum(ds, dth))])
    n = max(1, int(np.ceil(q[-1] - 1e-9)))
    return np.asarray(np.interp(np.linspace(0.0, q[-1], n + 1), q, d.u), dtype=float)


def fixator_schedule(
    geometry: HexapodGeometry,
    path: SmoothPath,
    state_margins: StateMargins,
    settings: FixatorSettings | None = None,
) -> FixatorSchedule:
    """Day-by-day strut prescription along ``path`` (see module docstring).

    Parameters
    ----------
    geometry : HexapodGeometry
        Strut range from ``rod_length_min_mm`` / ``rod_length_max_mm``.
    path : SmoothPath
        The smoothed (certified) path from the start to the goal pose.
    state_margins : StateMargins
        State conditions checked on the actual poses (e.g.
        :func:`planning.certify.scene_state_margins`).
    settings : FixatorSettings, optional
    """
    cfg = settings or FixatorSettings()
    g = cfg.graduation_mm
    k_day = cfg.adjustments_per_day
    u = _pacing_parameters(path, cfg)
    t_pos, t_rot = path.evaluate(u)
    t_len = rod_lengths_mm(geometry, t_pos, t_rot)
    start = Pose(t_pos[0], t_rot[0])
    goal = path.goal
    final_len = _round_to(t_len[-1], g)
    combos = np.array(list(itertools.product((0.0, 1.0), repeat=6)))  # (64, 6)

    cur_len = t_len[0].copy()
    cur_p, cur_r = start.position_mm.copy(), start.rotation.copy()
    chosen: list[FloatArray] = []
    held: list[bool] = []
    planned = len(u) - 1
    max_steps = planned * (1 + _MAX_CATCH_UP_FACTOR) + 8
    notes: list[str] = []

    day_mm = cfg.rate_mm_per_day
    day_rad = float(rad_from_deg(cfg.rotation_rate_deg_per_day))
    used = [0.0, 0.0]  # travel (mm) and turn (rad) so far today

    def admissible(p: FloatArray, r: FloatArray, slack: float = 1.0) -> np.ndarray:
        move = np.linalg.norm(p - cur_p, axis=-1)
        turn = rotation_angle_rad(r, cur_r)
        return np.asarray((used[0] + move <= slack * day_mm) & (used[1] + turn <= slack * day_rad))

    def choose(idx: int) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """Best admissible rounded setting towards target ``idx``, or None (hold)."""
        for frac in (1.0, 0.5, 0.25, 0.125):
            want = cur_len + frac * (t_len[idx] - cur_len)
            if frac == 1.0:
                tp, tr = t_pos[idx], t_rot[idx]
            else:
                fk0 = forward_kinematics(geometry, want, cur_p, cur_r)
                tp, tr = fk0.position_mm[0], fk0.rotation[0]
            if idx == planned and frac == 1.0:
                cands = final_len[None, :]
            elif g > 0:
                cands = (np.floor(want / g) * g)[None, :] + g * combos
            else:
                cands = want[None, :]
            jac = jacobian(geometry, tp, tr)[0]
            step = np.linalg.solve(jac, (cands - want).T).T  # first order: [dp, w]
            c_pos = tp[None, :] + step[:, :3]
            c_rot = _rotation_from_vector(step[:, 3:]) @ tr
            ok = admissible(c_pos, c_rot, 0.99)
            ok &= np.any(np.abs(cands - cur_len) > 1e-9, axis=1)  # a real move
            if np.any(ok):  # and a valid pose (clearance, rods, hinges, ...)
                m = state_margins(c_pos, c_rot)
                for name in STATE_CONDITIONS:
                    if name in m:
                        ok &= m[name] >= 0.0
            err = np.linalg.norm(c_pos - tp, axis=1) + 100.0 * rotation_angle_rad(c_rot, tr)
            for pick in np.argsort(np.where(ok, err, np.inf)):
                if not ok[pick]:
                    break
                fk = forward_kinematics(geometry, cands[pick], c_pos[pick], c_rot[pick])
                p_new, r_new = fk.position_mm[0], fk.rotation[0]
                if fk.converged[0] and bool(admissible(p_new, r_new)):
                    return cands[pick].copy(), p_new, r_new
        return None

    j = 1
    while True:
        idx = min(j, planned)
        if (j - 1) % k_day == 0:  # a new day
            used[0] = used[1] = 0.0
        pick = choose(idx)
        if pick is None:  # holding every strut is always within the rate
            chosen.append(cur_len.copy())
            held.append(True)
        else:
            used[0] += float(np.linalg.norm(pick[1] - cur_p))
            used[1] += float(rotation_angle_rad(pick[2], cur_r))
            cur_len, cur_p, cur_r = pick
            chosen.append(cur_len.copy())
            held.append(False)
        if idx == planned and np.allclose(cur_len, final_len, atol=1e-9):
            break
        j += 1
        if j > max_steps:
            notes.append(f"stopped after {max_steps} adjustments without reaching the goal lengths")
            break

    lengths = np.asarray(chosen, dtype=float)
    n_steps = len(lengths)
    # actual poses: Newton FK of the rounded lengths, warm-started along the schedule
    poses_p = np.empty((n_steps, 3))
    poses_r = np.empty((n_steps, 3, 3))
    prev_p, prev_r = start.position_mm, start.rotation
    for i in range(n_steps):
        fk = forward_kinematics(geometry, lengths[i], prev_p, prev_r)
        poses_p[i], poses_r[i] = fk.position_mm[0], fk.rotation[0]
        if not fk.converged[0]:
            notes.append(f"forward kinematics did not converge at adjustment {i + 1}")
        prev_p, prev_r = poses_p[i], poses_r[i]
    all_p = np.concatenate([start.position_mm[None, :], poses_p])
    all_r = np.concatenate([start.rotation[None, :, :], poses_r])
    step_mm = np.linalg.norm(np.diff(all_p, axis=0), axis=1)
    step_rad = rotation_angle_rad(all_r[1:], all_r[:-1])

    days = int(np.ceil(n_steps / k_day))
    steps: list[FixatorStep] = []
    flags: list[StrutFlag] = []
    eul = euler_deg_from_matrix(poses_r)
    for i in range(n_steps):
        day, adj = i // k_day + 1, i % k_day + 1
        steps.append(
            FixatorStep(
                day=day,
                adjustment=adj,
                strut_lengths_mm=lengths[i],
                position_mm=poses_p[i],
                euler_deg=eul[i],
                step_mm=float(step_mm[i]),
                step_deg=float(deg_from_rad(step_rad[i])),
                held=held[i],
            )
        )
        for s in range(6):
            if lengths[i, s] > geometry.rod_length_max_mm:
                flags.append(
                    StrutFlag(
                        s + 1,
                        day,
                        adj,
                        float(lengths[i, s]),
                        geometry.rod_length_max_mm,
                        "above_max",
                    )
                )
            elif lengths[i, s] < geometry.rod_length_min_mm:
                flags.append(
                    StrutFlag(
                        s + 1,
                        day,
                        adj,
                        float(lengths[i, s]),
                        geometry.rod_length_min_mm,
                        "below_min",
                    )
                )
    # per day: net and summed move of the reference point, rotation
    ends = np.minimum(np.arange(1, days + 1) * k_day, n_steps)  # index into all_p
    begins = np.concatenate([[0], ends[:-1]])
    day_net = np.linalg.norm(all_p[ends] - all_p[begins], axis=1)
    cum = np.concatenate([[0.0], np.cumsum(step_mm)])
    day_travel = cum[ends] - cum[begins]
    day_rot = deg_from_rad(rotation_angle_rad(all_r[ends], all_r[begins]))

    # state conditions on the actual poses and the straight moves between them
    check_p: list[FloatArray] = [all_p]
    check_r: list[FloatArray] = [all_r]
    for i in range(n_steps):
        a, b = Pose(all_p[i], all_r[i]), Pose(all_p[i + 1], all_r[i + 1])
        span = step_mm[i] + 100.0 * step_rad[i]
        if span > _CHECK_RESOLUTION_MM:
            f = np.linspace(0.0, 1.0, int(np.ceil(span / _CHECK_RESOLUTION_MM)) + 1)[1:-1]
            ip, ir = interpolate(a, b, f)
            check_p.append(ip)
            check_r.append(ir)
    margins = state_margins(np.concatenate(check_p), np.concatenate(check_r))
    worst = {name: float(np.min(margins[name])) for name in STATE_CONDITIONS if name in margins}
    fin_mm = float(np.linalg.norm(all_p[-1] - goal.position_mm))
    fin_deg = float(deg_from_rad(rotation_angle_rad(all_r[-1], goal.rotation)))
    rate_ok = bool(
        np.all(day_travel <= cfg.rate_mm_per_day + 1e-9)
        and np.all(day_rot <= cfg.rotation_rate_deg_per_day + 1e-9)
    )
    passed = rate_ok and not flags and all(v >= 0 for v in worst.values()) and not notes
    return FixatorSchedule(
        settings=cfg,
        start_strut_lengths_mm=t_len[0],
        steps=tuple(steps),
        total_days=days,
        flags=tuple(flags),
        max_day_net_mm=float(np.max(day_net)),
        max_day_travel_mm=float(np.max(day_travel)),
        max_day_rotation_deg=float(np.max(day_rot)),
        final_position_error_mm=fin_mm,
        final_rotation_error_deg=fin_deg,
        state_worst_margins=worst,
        passed=passed,
        held_adjustments=int(np.sum(held)),
        notes=tuple(notes),
    )
