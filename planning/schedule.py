"""Schedules: a robot's rod time series, and a manual fixator's day-by-day prescription.

Robot
-----
:func:`robot_schedule` samples a certified :class:`~planning.trajectory.RodTrajectory`
at a sample rate: ``t``, six rod lengths, velocities and accelerations.

Fixator
-------
:func:`fixator_schedule` turns the smoothed path into a prescription *as it is
executed*: a patient sets the struts one at a time, ``adjustments_per_day``
sessions (1-4) a day. Per day and session it names the **strut order** and each
strut's **reading** after its move (the length rounded to the strut scale,
a multiple of ``graduation_mm``).

* Execution model (:mod:`planning.fixator`): within a session the struts that
  change are turned one by one; every single-strut move is checked as a
  continuous motion (dense forward kinematics along the one-strut change,
  :func:`planning.certify.pose_sequence_conditions`: every state condition of
  the robot certificate, with its rate bounds between samples) in the **real**
  scene. The order is the one that maximises the worst clearance among the
  orders passing every condition (exact bottleneck DP over the ``2**k`` subsets
  of moved struts).
* Correction rate: the **travel** of a day -- the summed path length of the
  farthest fragment point (``|dp| + rho * dtheta``; the reference point without
  a fragment) over every checked state of the day's moves, intermediate
  single-strut states included -- is at most ``rate_mm_per_day``; the summed
  turning at most ``rotation_rate_deg_per_day``. Both reported per day.
* Pacing (greedy, per session): the candidate settings are the roundings of the
  path's strut lengths ahead of the last target; the farthest one whose
  first-order travel estimate (``sum_i |dL_i| * (|J^-1 e_i|_p + rho |J^-1 e_i|_w)``,
  order independent) fits the session's share of what is left of the day is
  checked exactly (order search above, exact travel); if it fails, nearer ones,
  then subsets of the struts of the nearest are tried. A session with nothing
  that fits the day's remaining budget holds (no move). If no order of any
  candidate that fits is safe, the first is split into 2..``max_passes`` passes
  (each strut part of the way per pass, readings on the scale; a strut then
  appears once per pass in the order); if still none is safe the schedule
  **fails** and names day, session, strut and condition (no prescription is
  then usable).
* Sampling of every move: its largest body-point step is at most
  ``resolution_mm`` (default 0.05 mm; strut steps sized from the Jacobian,
  refined if the bound is missed), so the certificate's between-sample bound
  costs at most half of that in margin.
* The last setting is the goal's lengths rounded to the graduation (the valid
  rounding nearest the goal when the nearest is not valid, :func:`_clear_final_setting`);
  the final pose error this leaves is reported and flagged when above
  ``final_position_tolerance_mm`` / ``final_rotation_tolerance_deg``.
* Endgame: when no safe order leads on and every strut is within one graduation of
  the goal's rounding (a docked goal: the settings there are just clear or in the
  bone, and one strut's turn tilts the fragment), the settings next to the goal are
  searched breadth first by single-strut moves (:func:`_endgame`), and the
  prescription ends at the setting nearest the goal, valid and within the final
  tolerance, that they reach (``final_readings_note`` says so when it is not the
  nearest valid rounding); only when none is reached does it fail.
* Every reading outside the strut range is flagged with its day and session.

Structures at risk (:mod:`planning.treatment`, from ``scene.treatment``)
    Each structure's travel is measured on the same samples as the fragment's
    (:class:`planning.fixator.TrackedPoints`: a fragment point, or a soft-tissue
    point as ``weight`` times the fragment point coinciding with it at the start)
    and summed over the day; its rate is one more budget of the day beside the
    fragment's and the rotation's (first-order estimate to pick candidates, exact
    figure to accept them). Every limit's mean daily use is reported
    (``limits``); the most used one set the duration (``duration_set_by``, e.g.
    ``"structure 'peroneal nerve' at 0.5 mm/day"``), and each row names the limit
    most used that day (``limit``). On a fresh day where only the estimate's
    headroom (``pace_fraction``) blocks every move, the full day's allowance is
    tried (the exact check decides). A candidate never returns to a setting
    already passed (no back-and-forth between two roundings).

Strut sizes (``geometry.strut_sizes`` / ``strut_active_sizes``)
    Each strut starts in its mounted size; readings are on its size's scale
    (``graduation_mm`` of the size, else the prescription's). A setting that would
    take a strut beyond its size, or to within ``resolution_mm`` of its end (a move
    ending exactly at a limit cannot be proven between samples), swaps it before
    that session's turns, at its current reading, to a size holding both readings
    (the one holding the planned lengths furthest ahead, then the shortest): a
    :class:`StrutSwap` (row key ``swap``: strut, from, to; row key
    ``strut_sizes``). Every move is then checked against the active sizes' ranges.
    Swaps are only flagged and scheduled, not avoided: the order of a session does
    not change which readings a strut passes (each strut moves monotonically from
    its old to its new reading), so only another path could avoid one; the size
    each strut is mounted in is chosen to hold its start and goal lengths where
    one size does (:func:`planning.robot.choose_strut_sizes`). No size to swap to
    fails the prescription naming the strut, the day and ``strut_size``.

Rows in clinical terms
    ``date`` (with ``treatment.start_date``: day 0 = mounting = that date),
    ``strut_sizes``, ``swap``, ``limit``, ``flags`` (``start``, ``hold``, swaps,
    range flags) and ``structure_travel_mm`` are added to every row; the existing
    keys are unchanged. The CSV adds the columns ``date, limit, swap, strut_sizes,
    strut_colours`` at the end (:data:`CSV_COLUMNS`, :func:`prescription_csv`).
"""

from __future__ import annotations

import dataclasses
import io
import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planning.certify import (
    DEFAULT_CONDITION_NUMBER_MAX,
    STATE_UNITS,
    StateMargins,
    state_margins,
)
from planning.errors import InvalidInputError
from planning.fixator import (
    DEFAULT_RESOLUTION_MM,
    DEFAULT_STRUT_STEP_MM,
    NO_POINTS,
    SessionPlan,
    TrackedPoints,
    fragment_radius_mm,
    is_clearance,
    plan_passes,
    plan_session,
)
from planning.pose import Pose, euler_deg_from_matrix, rotation_angle_rad
from planning.robot import (
    ForwardKinematics,
    HexapodGeometry,
    StrutSize,
    forward_kinematics,
    jacobian,
    rod_lengths_mm,
)
from planning.scene import Scene
from planning.smoothing import SmoothPath
from planning.trajectory import RodTrajectory
from planning.treatment import Treatment
from planning.units import FloatArray, deg_from_rad, rad_from_deg

DEFAULT_SAMPLE_RATE_HZ = 10.0
DEFAULT_RATE_MM_PER_DAY = 1.0
DEFAULT_ROTATION_RATE_DEG_PER_DAY = 1.0
DEFAULT_ADJUSTMENTS_PER_DAY = 1
DEFAULT_GRADUATION_MM = 0.5
DEFAULT_PACE_FRACTION = 0.95
DEFAULT_FINAL_ROTATION_TOLERANCE_DEG = 0.5
DEFAULT_MAX_CANDIDATES = 4
DEFAULT_MAX_PASSES = 4
_TARGET_RESOLUTION_MM = 0.1  # spacing of the path samples the settings are rounded from
_MAX_SESSIONS = 20_000
_FLOOR_CEIL = np.array(list(itertools.product((0.0, 1.0), repeat=6)))  # (64, 6)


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
        Largest travel in a day of any fragment point (reference point without a
        fragment), summed over every checked state of the day's single-strut moves,
        (0, 10] mm/day (default 1).
    adjustments_per_day : int
        Adjustment sessions a day, 1 to 4 (default 1). Each session turns the struts
        that change once, one at a time.
    graduation_mm : float
        Strut scale step the readings are multiples of, [0, 5] mm (default 0.5; 0: no
        rounding).
    rotation_rate_deg_per_day : float
        Largest summed turning of the fragment in a day, (0, 30] deg/day (default 1).
    pace_fraction : float
        A candidate setting is tried only if its first-order travel estimate is at most
        this fraction of the session's budget, (0, 1] (default 0.95): headroom for the
        estimate's error; the exact travel is then checked against the full budget.
    max_candidates : int
        Candidate settings checked exactly per session before falling back to single
        struts, 1 to 16 (default 4).
    max_passes : int
        When no order of any candidate is safe, the first candidate is split into up to
        this many passes (each strut part of the way per pass, readings on the scale;
        :func:`planning.fixator.plan_passes`), 1 to 8 (default 4; 1: never split).
    strut_step_mm : float
        Initial sampling step along one strut's change, (0, 1] mm (default 0.05).
    resolution_mm : float
        Largest body-point step between samples of a move (refined until met),
        (0, 1] mm (default 0.05).
    final_position_tolerance_mm : float or None
        The final position error after rounding is flagged above this, [0, 10] mm;
        ``None`` (default): one graduation (0.01 mm with no rounding).
    final_rotation_tolerance_deg : float
        The final rotation error is flagged above this, [0, 10] deg (default 0.5).
    """

    rate_mm_per_day: float = DEFAULT_RATE_MM_PER_DAY
    adjustments_per_day: int = DEFAULT_ADJUSTMENTS_PER_DAY
    graduation_mm: float = DEFAULT_GRADUATION_MM
    rotation_rate_deg_per_day: float = DEFAULT_ROTATION_RATE_DEG_PER_DAY
    pace_fraction: float = DEFAULT_PACE_FRACTION
    max_candidates: int = DEFAULT_MAX_CANDIDATES
    max_passes: int = DEFAULT_MAX_PASSES
    strut_step_mm: float = DEFAULT_STRUT_STEP_MM
    resolution_mm: float = DEFAULT_RESOLUTION_MM
    final_position_tolerance_mm: float | None = None
    final_rotation_tolerance_deg: float = DEFAULT_FINAL_ROTATION_TOLERANCE_DEG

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
        if not (isinstance(self.max_candidates, int) and 1 <= self.max_candidates <= 16):
            raise InvalidInputError(f"max_candidates must be in 1..16, got {self.max_candidates}")
        if not (isinstance(self.max_passes, int) and 1 <= self.max_passes <= 8):
            raise InvalidInputError(f"max_passes must be in 1..8, got {self.max_passes}")
        for name in ("strut_step_mm", "resolution_mm"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0.0 < v <= 1.0):
                raise InvalidInputError(f"{name} must be in (0, 1] mm, got {v}")
        tol = self.final_position_tolerance_mm
        if tol is not None and not (np.isfinite(tol) and 0.0 <= tol <= 10.0):
            raise InvalidInputError(f"final_position_tolerance_mm must be in [0, 10], got {tol}")
        if not (0.0 <= self.final_rotation_tolerance_deg <= 10.0):
            raise InvalidInputError(
                "final_rotation_tolerance_deg must be in [0, 10], got "
                f"{self.final_rotation_tolerance_deg}"
            )

    @property
    def position_tolerance_mm(self) -> float:
        """The final position error bound in effect, mm."""
        if self.final_position_tolerance_mm is not None:
            return self.final_position_tolerance_mm
        return self.graduation_mm if self.graduation_mm > 0 else 0.01


@dataclass(frozen=True)
class StrutMove:
    """One strut turned: ``strut`` is 1-based, ``reading_mm`` its reading after the move."""

    strut: int
    reading_mm: float
    clearance_mm: float
    travel_mm: float

    def as_dict(self, decimals: int = 4) -> dict[str, object]:
        return {
            "strut": self.strut,
            "reading_mm": round(self.reading_mm, decimals),
            "clearance_mm": _num(self.clearance_mm, decimals),
            "travel_mm": round(self.travel_mm, decimals),
        }


@dataclass(frozen=True)
class FixatorSession:
    """One adjustment session: turn ``order``'s struts one by one (held: no move).

    ``readings_mm`` are the six readings after the session (strut 1..6);
    ``position_mm`` / ``euler_deg`` the actual pose they give (forward kinematics);
    ``clearance_mm`` the worst clearance over the session's moves; ``travel_mm`` /
    ``rotation_deg`` summed over its moves; ``point_travel_mm`` ``(S,)`` the travel of
    each structure at risk over them. ``strut_sizes``: the six struts' sizes after the
    session (empty without sizes); ``swaps``: struts swapped before its turns.
    """

    day: int
    session: int
    order: tuple[int, ...]
    readings_mm: FloatArray
    moves: tuple[StrutMove, ...]
    clearance_mm: float
    travel_mm: float
    rotation_deg: float
    position_mm: FloatArray
    euler_deg: FloatArray
    passes: int = 1
    point_travel_mm: FloatArray = field(default_factory=lambda: np.zeros(0))
    strut_sizes: tuple[str, ...] = ()
    swaps: tuple[StrutSwap, ...] = ()

    @property
    def held(self) -> bool:
        return not self.order

    @property
    def order_text(self) -> str:
        """E.g. ``"3-1-2-6-4-5"`` (empty when held)."""
        return "-".join(str(s) for s in self.order)

    def as_dict(self, decimals: int = 4) -> dict[str, object]:
        """The row; ``treatment`` adds ``date``, ``limit`` is the day's binding limit."""
        return {
            "day": self.day,
            "session": self.session,
            "order": self.order_text,
            "readings_mm": np.round(self.readings_mm, decimals).tolist(),
            "moves": [m.as_dict(decimals) for m in self.moves],
            "worst_clearance_mm": _num(self.clearance_mm, decimals),
            "travel_mm": round(self.travel_mm, decimals),
            "rotation_deg": round(self.rotation_deg, decimals),
            "position_mm": np.round(self.position_mm, decimals).tolist(),
            "euler_deg": np.round(self.euler_deg, decimals).tolist(),
            "passes": self.passes,
            "held": self.held,
            **_legacy_keys(self.session, self.readings_mm, self.position_mm, self.travel_mm),
            "structure_travel_mm": np.round(self.point_travel_mm, decimals).tolist(),
            "strut_sizes": list(self.strut_sizes) or None,
            "swap": [w.as_dict() for w in self.swaps],
        }


@dataclass(frozen=True)
class StrutSwap:
    """Strut ``strut`` (1-based) is replaced, before the turns of ``day``/``session``, by
    one of size ``to_size``, set to the length the old one had (``length_mm``)."""

    strut: int
    day: int
    session: int
    from_size: str
    to_size: str
    length_mm: float

    @property
    def message(self) -> str:
        return (
            f"day {self.day}, session {self.session}: swap strut {self.strut} from size "
            f"'{self.from_size}' to '{self.to_size}' at {self.length_mm:.2f} mm before turning"
        )

    def as_dict(self) -> dict[str, object]:
        return {
            "strut": self.strut,
            "from": self.from_size,
            "to": self.to_size,
            "length_mm": round(self.length_mm, 4),
            "day": self.day,
            "session": self.session,
            "message": self.message,
        }


@dataclass(frozen=True)
class StrutFlag:
    """A strut reading outside its range. ``strut`` is 1-based; day 0 is the start."""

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
            "session": self.adjustment,
            "length_mm": self.length_mm,
            "limit_mm": self.limit_mm,
            "kind": self.kind,
            "message": (
                f"strut {self.strut} length {self.length_mm:.2f} mm is "
                f"{'above the maximum' if self.kind == 'above_max' else 'below the minimum'} "
                f"{self.limit_mm:g} mm on day {self.day} (session {self.adjustment})"
            ),
        }


@dataclass(frozen=True)
class FixatorFailure:
    """Why no safe prescription exists: the first session no candidate order passed."""

    day: int
    session: int
    strut: int
    conditions: tuple[str, ...]
    margins: dict[str, float]
    message: str

    def as_dict(self) -> dict[str, object]:
        return {
            "day": self.day,
            "session": self.session,
            "strut": self.strut,
            "conditions": list(self.conditions),
            "margins": {k: _num(v, 6) for k, v in self.margins.items()},
            "message": self.message,
        }


@dataclass(frozen=True)
class DurationLimit:
    """One limit of the day's pace and how much of it the prescription used.

    ``label`` e.g. ``"fragment at 1 mm/day"``, ``"rotation at 1 deg/day"``,
    ``"structure 'peroneal nerve' at 0.5 mm/day"``; ``day_use`` ``(days,)`` the
    fraction of the day's allowance used each day; ``use`` the mean over the days
    (the limit with the largest one set the duration).
    """

    label: str
    kind: str
    rate: float
    unit: str
    day_use: FloatArray

    @property
    def use(self) -> float:
        return float(np.mean(self.day_use)) if len(self.day_use) else 0.0

    def as_dict(self) -> dict[str, object]:
        return {
            "limit": self.label,
            "kind": self.kind,
            "rate": self.rate,
            "unit": self.unit,
            "max_day_use": round(float(np.max(self.day_use)), 4) if len(self.day_use) else 0.0,
            "mean_day_use": round(self.use, 4),
        }


@dataclass(frozen=True)
class FixatorSchedule:
    """Day-by-day, session-by-session prescription; see the module docstring.

    Attributes
    ----------
    settings : FixatorSettings
    start_strut_lengths_mm : (6,) float
        Readings at the start pose (day 0), unrounded.
    start_position_mm : (3,) float
        Reference point at the start pose (base frame).
    sessions : tuple of FixatorSession
        In execution order (day 1 session 1 first).
    total_days : int
    flags : tuple of StrutFlag
    day_travel_mm, day_rotation_deg : (total_days,) float
        Per day: summed travel of the farthest fragment point, and summed turning.
    worst_clearance_mm : float
        Over every move of the prescription.
    state_worst_margins : dict of float
        Every condition's worst margin over every move (its own unit; JSON
        ``state_worst_margin_units`` names each, :data:`planning.certify.STATE_UNITS`).
    final_position_error_mm, final_rotation_error_deg : float
        Actual final pose against the goal (rounding residual).
    final_error_flagged : bool
        The final error exceeds the settings' tolerance.
    failure : FixatorFailure or None
    passed : bool
        No failure, every rate held every day (fragment, rotation, each structure at
        risk), no strut flag, final error within tolerance.
    moves_checked : int
        Single-strut moves checked (all candidates, all orders).
    treatment : Treatment
        Structures at risk, start date, strut colours of the scene.
    day_point_travel_mm : (total_days, S) float
        Per day, the summed travel of each structure at risk.
    swaps : tuple of StrutSwap
        Strut swaps, in execution order (a swap is a planned step, not a failure).
    strut_sizes : tuple of StrutSize
        The frame's sizes (empty without sizes).
    start_strut_sizes : tuple of str
        The six struts' sizes as mounted (empty without sizes).
    position_tolerance_mm : float or None
        The final position tolerance applied (``None``: the settings'); with strut sizes
        and no explicit tolerance, one graduation of the coarsest active scale.
    final_readings_note : str
        Why the last settings are what they are when the search next to the goal chose
        them (:func:`_endgame`; JSON ``final_readings_note``, ``None`` otherwise).
    """

    settings: FixatorSettings
    start_strut_lengths_mm: FloatArray
    start_position_mm: FloatArray
    sessions: tuple[FixatorSession, ...]
    total_days: int
    flags: tuple[StrutFlag, ...]
    day_travel_mm: FloatArray
    day_rotation_deg: FloatArray
    worst_clearance_mm: float
    state_worst_margins: dict[str, float]
    final_position_error_mm: float
    final_rotation_error_deg: float
    final_error_flagged: bool
    failure: FixatorFailure | None
    passed: bool
    moves_checked: int = 0
    notes: tuple[str, ...] = field(default=())
    treatment: Treatment = field(default_factory=Treatment)
    day_point_travel_mm: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    swaps: tuple[StrutSwap, ...] = ()
    strut_sizes: tuple[StrutSize, ...] = ()
    start_strut_sizes: tuple[str, ...] = ()
    position_tolerance_mm: float | None = None
    final_readings_note: str = ""

    @property
    def max_day_travel_mm(self) -> float:
        return float(np.max(self.day_travel_mm)) if len(self.day_travel_mm) else 0.0

    @property
    def max_day_rotation_deg(self) -> float:
        return float(np.max(self.day_rotation_deg)) if len(self.day_rotation_deg) else 0.0

    @property
    def held_sessions(self) -> int:
        return sum(1 for s in self.sessions if s.held)

    @property
    def steps(self) -> tuple[FixatorSession, ...]:
        """Alias of :attr:`sessions` (name of the previous release)."""
        return self.sessions

    @property
    def held_adjustments(self) -> int:
        """Alias of :attr:`held_sessions` (name of the previous release)."""
        return self.held_sessions

    @property
    def limits(self) -> tuple[DurationLimit, ...]:
        """Every pace limit with the share of each day's allowance it used: the
        fragment's rate, the rotation rate, each structure at risk's rate."""
        s = self.settings
        out = [
            DurationLimit(
                f"fragment at {s.rate_mm_per_day:g} mm/day",
                "fragment",
                s.rate_mm_per_day,
                "mm/day",
                self.day_travel_mm / s.rate_mm_per_day,
            ),
            DurationLimit(
                f"rotation at {s.rotation_rate_deg_per_day:g} deg/day",
                "rotation",
                s.rotation_rate_deg_per_day,
                "deg/day",
                self.day_rotation_deg / s.rotation_rate_deg_per_day,
            ),
        ]
        pts = self.day_point_travel_mm
        for k, st in enumerate(self.treatment.structures_at_risk):
            use = pts[:, k] / st.rate_mm_per_day if pts.shape[0] else np.zeros(0)
            out.append(DurationLimit(st.label, "structure", st.rate_mm_per_day, "mm/day", use))
        return tuple(out)

    @property
    def duration_set_by(self) -> str:
        """The limit that set the duration: the one whose daily allowance was used most
        (mean over the days of the day's use / the limit); ``""`` with no day."""
        if not self.total_days:
            return ""
        return max(self.limits, key=lambda lim: lim.use).label

    def day_limits(self) -> list[str]:
        """Per day (1-based index ``d - 1``): the limit most used that day."""
        lims = self.limits
        if not self.total_days:
            return []
        use = np.stack([lim.day_use for lim in lims])  # (L, days)
        return [lims[int(k)].label for k in np.argmax(use, axis=0)]

    def _date(self, day: int) -> str | None:
        d = self.treatment.date_of_day(day)
        return None if d is None else d.isoformat()

    def start_row(self) -> dict[str, object]:
        """The day-0 row: the starting readings."""
        return {
            "day": 0,
            "session": 0,
            "order": "",
            "readings_mm": np.round(self.start_strut_lengths_mm, 4).tolist(),
            "moves": [],
            "worst_clearance_mm": None,
            "travel_mm": 0.0,
            "rotation_deg": 0.0,
            "held": True,
            **_legacy_keys(0, self.start_strut_lengths_mm, self.start_position_mm, 0.0),
            "structure_travel_mm": [0.0] * len(self.treatment.structures_at_risk),
            "strut_sizes": list(self.start_strut_sizes) or None,
            "swap": [],
            "date": self._date(0),
            "limit": "",
            "flags": self._row_flags(0, 0, held=False, swaps=()),
        }

    def _row_flags(
        self, day: int, session: int, held: bool, swaps: tuple[StrutSwap, ...]
    ) -> list[str]:
        """Text flags of a row: ``start``, ``hold``, ``swap strut 3 short->long``,
        range flags ``strut3:above_max``."""
        out = ["start"] if day == 0 else (["hold"] if held else [])
        out += [f"swap strut {w.strut} {w.from_size}->{w.to_size}" for w in swaps]
        out += [
            f"strut{f.strut}:{f.kind}"
            for f in self.flags
            if (f.day, f.adjustment) == (day, session)
        ]
        return out

    def rows(self) -> list[dict[str, object]]:
        """The day-0 row, then one per session (JSON ``rows``)."""
        by_day = self.day_limits()
        out = [self.start_row()]
        for st in self.sessions:
            row = st.as_dict()
            row["date"] = self._date(st.day)
            row["limit"] = by_day[st.day - 1] if st.day - 1 < len(by_day) else ""
            row["flags"] = self._row_flags(st.day, st.session, st.held, st.swaps)
            out.append(row)
        return out

    def as_dict(self) -> dict[str, object]:
        s = self.settings
        t = self.treatment
        return {
            "kind": "fixator",
            "rate_mm_per_day": s.rate_mm_per_day,
            "rotation_rate_deg_per_day": s.rotation_rate_deg_per_day,
            "adjustments_per_day": s.adjustments_per_day,
            "graduation_mm": s.graduation_mm,
            "total_days": self.total_days,
            "total_sessions": len(self.sessions),
            "held_sessions": self.held_sessions,
            "start_strut_lengths_mm": np.round(self.start_strut_lengths_mm, 4).tolist(),
            "day_travel_mm": np.round(self.day_travel_mm, 4).tolist(),
            "max_day_travel_mm": self.max_day_travel_mm,
            "day_rotation_deg": np.round(self.day_rotation_deg, 4).tolist(),
            "max_day_rotation_deg": self.max_day_rotation_deg,
            "worst_clearance_mm": _num(self.worst_clearance_mm, 6),
            "final_position_error_mm": self.final_position_error_mm,
            "final_rotation_error_deg": self.final_rotation_error_deg,
            "final_position_tolerance_mm": (
                s.position_tolerance_mm
                if self.position_tolerance_mm is None
                else self.position_tolerance_mm
            ),
            "final_rotation_tolerance_deg": s.final_rotation_tolerance_deg,
            "final_error_flagged": self.final_error_flagged,
            "final_readings_note": self.final_readings_note or None,
            "flags": [f.as_dict() for f in self.flags],
            "state_worst_margins": {k: _num(v, 6) for k, v in self.state_worst_margins.items()},
            "state_worst_margin_units": {
                k: STATE_UNITS.get(k, "") for k in self.state_worst_margins
            },
            "failure": None if self.failure is None else self.failure.as_dict(),
            "moves_checked": self.moves_checked,
            "passed": self.passed,
            "notes": list(self.notes),
            "duration_set_by": self.duration_set_by,
            "limits": [lim.as_dict() for lim in self.limits],
            "structures_at_risk": [
                {
                    "name": st.name,
                    "location": st.location,
                    "point_mm": np.round(st.point_mm, 4).tolist(),
                    "weight": st.weight,
                    "rate_mm_per_day": st.rate_mm_per_day,
                    "day_travel_mm": np.round(self.day_point_travel_mm[:, k], 4).tolist(),
                    "max_day_travel_mm": (
                        float(np.max(self.day_point_travel_mm[:, k]))
                        if self.day_point_travel_mm.shape[0]
                        else 0.0
                    ),
                    "total_travel_mm": round(float(np.sum(self.day_point_travel_mm[:, k])), 4),
                }
                for k, st in enumerate(t.structures_at_risk)
            ],
            "start_date": None if t.start_date is None else t.start_date.isoformat(),
            "end_date": self._date(self.total_days),
            "strut_colours": list(t.strut_colours) or None,
            "strut_sizes": [
                {
                    "name": sz.name,
                    "length_min_mm": sz.length_min_mm,
                    "length_max_mm": sz.length_max_mm,
                    "graduation_mm": _size_grad(sz.graduation_mm, s.graduation_mm),
                    "colour": sz.colour,
                }
                for sz in self.strut_sizes
            ],
            "start_strut_sizes": list(self.start_strut_sizes) or None,
            "swaps": [w.as_dict() for w in self.swaps],
            "rows": self.rows(),
        }

    def to_csv(self) -> str:
        """One row per session after a day-0 row of the starting readings
        (:func:`prescription_csv` of :meth:`as_dict`)."""
        return prescription_csv(self.as_dict())


CSV_COLUMNS = (
    ["day", "session", "order"]
    + [f"strut{i}_mm" for i in range(1, 7)]
    + ["worst_clearance_mm", "travel_mm", "rotation_deg"]
    + ["x_mm", "y_mm", "z_mm", "euler_z_deg", "euler_y_deg", "euler_x_deg", "flag"]
    + ["date", "limit", "swap", "strut_sizes", "strut_colours"]
)
"""Columns of the prescription CSV; later releases add columns at the end, never rename."""


def prescription_csv(schedule: Mapping[str, Any]) -> str:
    """The prescription (the JSON of :meth:`FixatorSchedule.as_dict`) as CSV text.

    One row per session after a day-0 row of the readings as mounted. ``order`` is e.g.
    ``3-1-2-6-4-5`` (empty, and ``hold`` in ``flag``, for a session with nothing to
    turn); ``strut1_mm..strut6_mm`` the readings after the session; ``flag`` ``start``,
    ``hold`` and range flags (``strut3:above_max``); ``date`` the calendar date (with a
    start date); ``limit`` the pace limit most used that day; ``swap`` the struts
    swapped before the session (``3:short>long``); ``strut_sizes`` the six sizes after
    it (``1:short 2:long ...``); ``strut_colours`` on the day-0 row
    (``1:red 2:orange ...``). Older readers of this CSV (and of the JSON) may lack
    the last five keys: they default to empty.
    """

    def f4(x: Any) -> str:
        return "" if x is None else f"{float(x):.4f}"

    flagged: dict[tuple[int, int], list[str]] = {}
    for fl in schedule.get("flags") or []:
        flagged.setdefault((fl["day"], fl["session"]), []).append(
            f"strut{fl['strut']}:{fl['kind']}"
        )
    colours = schedule.get("strut_colours") or []
    lines = [",".join(CSV_COLUMNS)]
    for r in schedule["rows"]:
        key = (r["day"], r["session"])
        if r["day"] == 0:
            vals = ["0", "0", "", *[f4(x) for x in r["readings_mm"]], *[""] * 9]
            vals.append(" ".join(["start", *flagged.get(key, [])]))
        else:
            vals = [
                str(r["day"]),
                str(r["session"]),
                r["order"],
                *[f4(x) for x in r["readings_mm"]],
                f4(r["worst_clearance_mm"]),
                f4(r["travel_mm"]),
                f4(r["rotation_deg"]),
                *[f4(x) for x in r["position_mm"]],
                *[f4(x) for x in r["euler_deg"]],
                " ".join((["hold"] if r["held"] else []) + flagged.get(key, [])),
            ]
        sizes = r.get("strut_sizes") or []
        vals += [
            r.get("date") or "",
            r.get("limit") or "",
            " ".join(f"{w['strut']}:{w['from']}>{w['to']}" for w in r.get("swap") or []),
            " ".join(f"{i}:{n}" for i, n in enumerate(sizes, start=1)),
            " ".join(f"{i}:{c}" for i, c in enumerate(colours, start=1)) if r["day"] == 0 else "",
        ]
        lines.append(",".join(_csv_cell(v) for v in vals))
    return "\n".join(lines) + "\n"


def _csv_cell(text: str) -> str:
    """A CSV field: quoted when it holds a comma, a quote or a line break."""
    if any(c in text for c in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _legacy_keys(
    session: int, readings_mm: FloatArray, position_mm: FloatArray, travel_mm: float
) -> dict[str, object]:
    """Row keys of the previous release (``adjustment``, ``strut_lengths_mm``,
    ``position_mm``, ``step_mm``), read by ``app.services.motion.write_schedule_csv``
    until it uses :meth:`FixatorSchedule.to_csv`; duplicates of ``session``,
    ``readings_mm`` and ``travel_mm``."""
    return {
        "adjustment": session,
        "strut_lengths_mm": np.round(readings_mm, 4).tolist(),
        "position_mm": np.round(position_mm, 4).tolist(),
        "step_mm": round(travel_mm, 4),
    }


def _num(x: float, decimals: int) -> float | None:
    """JSON-safe number: ``None`` for +-inf / NaN (e.g. no obstacle to clear)."""
    return round(float(x), decimals) if np.isfinite(x) else None


def _round_to(x: FloatArray, g: float) -> FloatArray:
    if g <= 0:
        return x.copy()
    return np.asarray(np.round(x / g) * g, dtype=float)


def _range_flags(
    geometry: HexapodGeometry, readings_mm: FloatArray, day: int, session: int
) -> list[StrutFlag]:
    """Readings outside each strut's limits (its active size's range, if sized)."""
    lo, hi = geometry.rod_length_limits_mm
    out = []
    for s in range(6):
        if readings_mm[s] > hi[s] + 1e-9:
            out.append(StrutFlag(s + 1, day, session, float(readings_mm[s]), hi[s], "above_max"))
        elif readings_mm[s] < lo[s] - 1e-9:
            out.append(StrutFlag(s + 1, day, session, float(readings_mm[s]), lo[s], "below_min"))
    return out


@dataclass
class _Day:
    """Budget left in the current day (``points_mm``: one per structure at risk)."""

    travel_mm: float
    rotation_rad: float
    points_mm: FloatArray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class _Costs:
    """First-order travel per mm of each strut's change: farthest fragment point (mm),
    turning (rad) and every structure at risk ``(S, 6)`` (mm)."""

    travel: FloatArray
    turn: FloatArray
    points: FloatArray

    def fits(self, d_mm: FloatArray, day: _Day, fraction: float) -> np.ndarray:
        """``(M,)``: which strut changes ``|dL|`` ``(M, 6)`` fit ``fraction`` of ``day``."""
        d = np.atleast_2d(d_mm)
        ok = (d @ self.travel <= fraction * day.travel_mm) & (
            d @ self.turn <= fraction * day.rotation_rad
        )
        if self.points.shape[0]:
            ok &= np.all(d @ self.points.T <= fraction * day.points_mm[None, :], axis=1)
        return np.asarray(ok)


def _strut_costs(
    scene: Scene,
    position_mm: FloatArray,
    rotation: FloatArray,
    rho_mm: float,
    points: TrackedPoints = NO_POINTS,
) -> _Costs:
    """First-order costs per mm of each strut's change at the given pose."""
    jac = jacobian(scene.geometry, position_mm, rotation)[0]
    inv = np.linalg.inv(jac)  # columns: twist [dp, w] per unit strut change
    turn = np.linalg.norm(inv[3:], axis=0)
    return _Costs(
        np.linalg.norm(inv[:3], axis=0) + rho_mm * turn, turn, points.rates_mm(inv, rotation)
    )


@dataclass(frozen=True)
class GraduationUse:
    """What one graduation of each strut alone uses of a day at a pose (first order).

    ``use[i]``: the largest share of the day's allowance (the fragment's farthest point at
    the correction rate, the rotation rate, each structure at risk at its rate) that
    turning strut ``i`` by one graduation of its scale takes; ``limit[i]`` names that
    allowance. When every ``use`` is above 1 no session can change a setting there (a
    session turns whole graduations), whatever the path."""

    graduation_mm: FloatArray
    use: FloatArray
    limit: tuple[str, ...]


def graduation_day_use(
    scene: Scene, pose: Pose, settings: FixatorSettings, start: Pose | None = None
) -> GraduationUse:
    """:class:`GraduationUse` at ``pose`` (the first-order costs the schedule paces by). The
    structures at risk are fixed to the platform where they are at ``start`` (default
    ``pose``), as the schedule takes them at the path's start."""
    g = scene.geometry
    grads = _graduations(g, settings.graduation_mm)
    st = scene.treatment.structures_at_risk
    points = _tracked_points(scene, pose if start is None else start)
    costs = _strut_costs(scene, pose.position_mm, pose.rotation, fragment_radius_mm(scene), points)
    shares = [
        (costs.travel * grads / settings.rate_mm_per_day, "the fragment's rate"),
        (
            costs.turn * grads / float(rad_from_deg(settings.rotation_rate_deg_per_day)),
            "the rotation rate",
        ),
    ]
    for k, s in enumerate(st):
        shares.append((costs.points[k] * grads / s.rate_mm_per_day, f"structure '{s.name}'"))
    table = np.stack([sh for sh, _ in shares])  # (L, 6)
    worst = np.argmax(table, axis=0)
    return GraduationUse(
        grads,
        np.asarray(table[worst, np.arange(6)], dtype=float),
        tuple(shares[int(k)][1] for k in worst),
    )


def _failure_message(day: int, session: int, plan: SessionPlan) -> FixatorFailure:
    bad = plan.first_failure()
    assert bad is not None
    margins = {c: bad.worst_margins[c] for c in bad.failed if c in bad.worst_margins}
    text = ", ".join(f"{c} {margins[c]:.3f}" if c in margins else c for c in bad.failed)
    return FixatorFailure(
        day=day,
        session=session,
        strut=bad.strut + 1,
        conditions=bad.failed,
        margins=margins,
        message=(
            f"no safe strut order on day {day}, session {session}: in the best order "
            f"(struts {'-'.join(str(s + 1) for s in plan.order)}) turning strut "
            f"{bad.strut + 1} violates {text} (margins below 0)"
        ),
    )


def fixator_schedule(
    scene: Scene | HexapodGeometry,
    path: SmoothPath,
    settings: FixatorSettings | StateMargins | None = None,
    legacy_settings: FixatorSettings | None = None,
    *,
    condition_number_max: float | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> FixatorSchedule:
    """Strut-by-strut prescription along ``path`` (see the module docstring).

    Parameters
    ----------
    scene : Scene
        The **real** scene (not the planner's inflated one): every single-strut move
        is checked in it. Strut range (and strut sizes) from its geometry; structures
        at risk, start date and strut colours from its ``treatment``.
    path : SmoothPath
        The smoothed path from the start to the goal pose.
    settings : FixatorSettings, optional
    condition_number_max : float, optional
        Bound of the condition-number condition (default
        :data:`planning.certify.DEFAULT_CONDITION_NUMBER_MAX`).
    should_stop : callable, optional
        Polled before every session (abort, or the caller's time budget): when it says
        stop the prescription ends there and is returned unusable, with a note saying
        where it stopped (never a partial prescription presented as passed).

    Notes
    -----
    Transitional form: ``fixator_schedule(geometry, path, state_margins, settings)``
    of the previous release is still accepted when ``state_margins`` comes from
    :func:`planning.certify.scene_state_margins` (which carries its scene); the
    execution model is the same. Use the ``Scene`` form in new code.
    """
    cfg: FixatorSettings
    if isinstance(scene, HexapodGeometry):  # previous signature
        bound = getattr(settings, "scene", None)
        if not isinstance(bound, Scene):
            raise InvalidInputError(
                "fixator_schedule needs the Scene (strut-by-strut moves are checked in it): "
                "call fixator_schedule(scene, path, settings)"
            )
        if condition_number_max is None:
            condition_number_max = getattr(settings, "condition_number_max", None)
        real = bound if bound.geometry is scene else dataclasses.replace(bound, geometry=scene)
        cfg = legacy_settings or FixatorSettings()
    else:
        real = scene
        if settings is not None and not isinstance(settings, FixatorSettings):
            raise InvalidInputError("settings must be a FixatorSettings")
        cfg = settings or FixatorSettings()
    if condition_number_max is None:
        condition_number_max = DEFAULT_CONDITION_NUMBER_MAX
    return _prescribe(real, path, cfg, float(condition_number_max), should_stop)


def _candidates(
    targets_mm: FloatArray,
    readings_mm: FloatArray,
    j_cur: int,
    cur_mm: FloatArray,
    costs: _Costs,
    day: _Day,
    sessions_left: int,
    cfg: FixatorSettings,
    grads_mm: FloatArray,
) -> list[tuple[int, FloatArray]]:
    """Settings to try this session, best first: ``(path index reached, readings)``."""
    n = len(readings_mm)
    pf = cfg.pace_fraction
    idx = np.arange(min(j_cur + 1, n - 1), n)
    ahead = readings_mm[idx]
    d_mm = np.abs(ahead - cur_mm[None, :])
    moving = np.max(d_mm, axis=1) > 1e-12
    out: list[tuple[int, FloatArray]] = []
    seen: set[bytes] = set()
    for share in (1.0 / sessions_left, 1.0):
        ok = moving & costs.fits(d_mm, day, pf * share)
        picked = 0
        for j in idx[ok][::-1]:  # farthest first
            key = readings_mm[j].tobytes()
            if key in seen:
                continue
            seen.add(key)
            out.append((int(j), readings_mm[j]))
            picked += 1
            if picked >= cfg.max_candidates:
                break
    if not np.any(moving):
        return out
    # fallback: some of the struts of the nearest new setting (no progress along the path)
    near = readings_mm[idx[int(np.argmax(moving))]]
    changed = [s for s in range(6) if abs(near[s] - cur_mm[s]) > 1e-12]
    subsets = []
    for r in range(len(changed) - 1, 0, -1):
        for sub in itertools.combinations(changed, r):
            q = cur_mm.copy()
            q[list(sub)] = near[list(sub)]
            d = np.abs(q - cur_mm)
            if costs.fits(d, day, pf)[0]:
                subsets.append((-r, float(d @ costs.travel), q))
    subsets.sort(key=lambda x: (x[0], x[1]))
    out.extend((j_cur, q) for _, _, q in subsets[: cfg.max_candidates])
    if not np.all(grads_mm > 0):
        return out
    # last resort: the other roundings (floor / ceil per strut) of the path a little ahead
    others = []
    for j in idx[moving][:: max(1, int(np.sum(moving)) // 8)][:8]:
        t = targets_mm[j]
        q_all = np.floor(t / grads_mm)[None, :] * grads_mm + grads_mm * _FLOOR_CEIL
        d = np.abs(q_all - cur_mm[None, :])
        ok = (np.max(d, axis=1) > 1e-12) & costs.fits(d, day, pf)
        off = np.abs(q_all - t[None, :]) @ costs.travel  # first-order distance to the path
        for i in np.flatnonzero(ok):
            others.append((float(off[i]), int(j), q_all[i]))
    others.sort(key=lambda x: x[0])
    picked = 0
    for _, j, q in others:
        if q.tobytes() in seen:
            continue
        seen.add(q.tobytes())
        out.append((j, q))
        picked += 1
        if picked >= cfg.max_candidates:
            break
    return out


@dataclass(frozen=True)
class _Swaps:
    """Strut swaps a candidate setting needs before its session (:func:`_needed_swaps`)."""

    active: tuple[int, ...]
    readings_mm: FloatArray
    swaps: tuple[tuple[int, int, int], ...] = ()  # (strut 0-based, from size, to size)
    impossible: str = ""


def _needed_swaps(
    geometry: HexapodGeometry,
    cur_mm: FloatArray,
    q_mm: FloatArray,
    targets_mm: FloatArray,
    j_new: int,
    default_grad_mm: float,
    end_mm: float = 0.0,
) -> _Swaps:
    """Which struts of setting ``q_mm`` leave their size, and the size to swap each to.

    A strut is swapped at its current reading, before the session, to a size that
    holds both that reading and the new one; among those, the one that holds the
    strut's planned lengths furthest along the path (then the shortest size). Its
    new reading is rounded to the new size's graduation. ``impossible`` says why
    when no size holds both readings. A reading within ``end_mm`` of its size's end
    counts as leaving it (a move that ends exactly at a strut's limit cannot be
    proven between samples): it is swapped like one beyond it.
    """
    active = list(geometry.strut_active_sizes)
    q = np.array(q_mm, dtype=float)
    if not active:
        return _Swaps((), q)
    sizes = geometry.strut_sizes
    swaps: list[tuple[int, int, int]] = []
    for i in range(6):
        sz = sizes[active[i]]
        if _inside(sz, float(q[i]), end_mm):
            continue
        ahead = targets_mm[j_new:, i]
        best: tuple[bool, int, float, int] | None = None
        for k, cand in enumerate(sizes):
            if k == active[i] or not (cand.contains(float(cur_mm[i])) and cand.contains(q[i])):
                continue
            inside = (ahead >= cand.length_min_mm - 1e-9) & (ahead <= cand.length_max_mm + 1e-9)
            reach = int(np.argmin(inside)) if not np.all(inside) else len(ahead)
            key = (_inside(cand, float(q[i]), end_mm), reach, -cand.length_max_mm, k)
            if best is None or key[:3] > best[:3]:
                best = key
        if best is None:
            return _Swaps(
                tuple(active),
                q,
                tuple(swaps),
                f"strut {i + 1} must go from {cur_mm[i]:.2f} to {q[i]:.2f} mm, to within "
                f"{end_mm:g} mm of or beyond the end of its size '{sz.name}' "
                f"[{sz.length_min_mm:g}, {sz.length_max_mm:g}] mm, and no declared size "
                "holds both lengths",
            )
        k = best[3]
        swaps.append((i, active[i], k))
        active[i] = k
        g = _size_grad(sizes[k].graduation_mm, default_grad_mm)
        if g > 0:
            q[i] = float(np.round(q[i] / g) * g)
    return _Swaps(tuple(active), q, tuple(swaps))


def _inside(size: StrutSize, length_mm: float, end_mm: float) -> bool:
    """``length_mm`` in the size's range at least ``end_mm`` from both ends."""
    return size.length_min_mm + end_mm <= length_mm <= size.length_max_mm - end_mm


def _size_grad(size_grad_mm: float | None, default_mm: float) -> float:
    return default_mm if size_grad_mm is None else float(size_grad_mm)


def _graduations(geometry: HexapodGeometry, default_mm: float) -> FloatArray:
    """``(6,)`` scale step of each strut: its active size's, else the prescription's."""
    out = np.full(6, float(default_mm))
    for i in range(6):
        sz = geometry.active_size(i)
        if sz is not None:
            out[i] = _size_grad(sz.graduation_mm, default_mm)
    return out


@dataclass
class _Attempt:
    """Outcome of one session's search (:func:`_attempt_session`)."""

    chosen: tuple[int, FloatArray, SessionPlan, _Swaps] | None = None
    first_bad: SessionPlan | None = None
    over_budget: bool = False
    moves_checked: int = 0
    no_size: str = ""


def _attempt_session(
    scene: Scene,
    cur_mm: FloatArray,
    cur_p: FloatArray,
    cur_r: FloatArray,
    cands: list[tuple[int, FloatArray]],
    budget: _Day,
    cfg: FixatorSettings,
    condition_number_max: float,
    targets_mm: FloatArray,
    points: TrackedPoints = NO_POINTS,
) -> _Attempt:
    """Check the candidates in turn (exact order search); split the first into passes
    when no order of any is safe. ``chosen`` is the first safe one within the budget.
    A candidate that takes a strut out of its size is checked with that strut swapped
    (:func:`_needed_swaps`): the per-move checks use the new size's limits."""
    out = _Attempt()
    bad_target: tuple[int, FloatArray, _Swaps, Scene] | None = None

    def fits(plan: SessionPlan) -> bool:
        ok = plan.travel_mm <= budget.travel_mm and plan.rotation_rad <= budget.rotation_rad
        if len(points):
            ok = ok and bool(np.all(plan.point_travel_mm <= budget.points_mm + 1e-12))
        return ok

    g = scene.geometry
    for j_new, q0 in cands:
        sw = _needed_swaps(g, cur_mm, q0, targets_mm, j_new, cfg.graduation_mm, cfg.resolution_mm)
        if sw.impossible:
            out.no_size = out.no_size or sw.impossible
            continue
        q = sw.readings_mm
        if np.allclose(q, cur_mm, rtol=0.0, atol=1e-12):
            continue
        sc = (
            scene
            if not sw.swaps
            else dataclasses.replace(scene, geometry=g.with_active_sizes(sw.active))
        )
        plan = plan_session(
            sc,
            cur_mm,
            q,
            cur_p,
            cur_r,
            condition_number_max,
            cfg.strut_step_mm,
            cfg.resolution_mm,
            points,
        )
        out.moves_checked += plan.n_moves_checked
        if not plan.passed:
            if out.first_bad is None:
                out.first_bad, bad_target = plan, (j_new, q, sw, sc)
        elif not fits(plan):
            out.over_budget = True
        else:
            out.chosen = (j_new, q, plan, sw)
            return out
    if bad_target is None or out.over_budget:
        return out
    for n_pass in range(2, cfg.max_passes + 1):
        plan = plan_passes(
            bad_target[3],
            cur_mm,
            bad_target[1],
            cur_p,
            cur_r,
            n_pass,
            cfg.graduation_mm,
            condition_number_max,
            cfg.strut_step_mm,
            cfg.resolution_mm,
            points,
        )
        out.moves_checked += plan.n_moves_checked
        if plan.passed and fits(plan):
            out.chosen = (bad_target[0], bad_target[1], plan, bad_target[2])
            return out
    return out


def _tracked_points(scene: Scene, start: Pose) -> TrackedPoints:
    """The structures at risk as platform points fixed at the ``start`` pose, weighted."""
    st = scene.treatment.structures_at_risk
    if not st:
        return NO_POINTS
    p0, r0 = start.position_mm, start.rotation
    return TrackedPoints(
        np.stack([s.platform_point_mm(p0, r0) for s in st]),
        np.array([s.weight for s in st], dtype=float),
    )


def _stuck_reason(
    scene: Scene,
    readings_mm: FloatArray,
    j_cur: int,
    cur_mm: FloatArray,
    costs: _Costs,
    cfg: FixatorSettings,
    point_rates: FloatArray,
) -> str:
    """Why no setting fits a fresh day: of the struts the next setting along the path
    changes, the one whose change alone comes closest to fitting, and the rate it still
    exceeds (first-order estimate, as the candidates are judged)."""
    ahead = readings_mm[min(j_cur + 1, len(readings_mm) - 1) :]
    moving = np.max(np.abs(ahead - cur_mm[None, :]), axis=1) > 1e-12
    if not moving.any():
        return "the path ahead holds no other setting"
    nxt = ahead[int(np.argmax(moving))]
    best: tuple[float, str] | None = None
    for i in np.flatnonzero(np.abs(nxt - cur_mm) > 1e-12):
        d = float(abs(nxt[i] - cur_mm[i]))
        items = [
            (d * costs.travel[i], cfg.rate_mm_per_day, "the fragment", "mm"),
            (
                float(deg_from_rad(d * costs.turn[i])),
                cfg.rotation_rate_deg_per_day,
                "its rotation",
                "deg",
            ),
        ]
        for k, st in enumerate(scene.treatment.structures_at_risk):
            items.append(
                (d * costs.points[k, i], float(point_rates[k]), f"structure '{st.name}'", "mm")
            )
        cost, limit, what, unit = max(items, key=lambda it: it[0] / it[1])
        ratio = cost / limit
        text = (
            f"the next setting along the path changes strut {i + 1} by {d:g} mm, which alone "
            f"moves {what} about {cost:.2f} {unit} (its limit {limit:g} {unit} a day)"
        )
        if best is None or ratio < best[0]:
            best = (ratio, text)
    assert best is not None
    if best[0] <= 1.0:  # within the estimate: the candidates were refused otherwise
        return best[1] + "; every setting within the rate returns to one already passed"
    return best[1] + "; a finer graduation or a higher rate would let it move"


def _settings_near_goal(
    scene: Scene, readings_mm: FloatArray, goal: Pose, condition_number_max: float
) -> tuple[ForwardKinematics, np.ndarray]:
    """The poses of strut settings ``(M, 6)`` next to the goal (forward kinematics from the
    goal pose) and which satisfy every state condition, ``(M,)`` bool."""
    m = readings_mm.shape[0]
    fk = forward_kinematics(
        scene.geometry,
        readings_mm,
        np.repeat(goal.position_mm[None], m, 0),
        np.repeat(goal.rotation[None], m, 0),
    )
    margins = state_margins(scene, fk.position_mm, fk.rotation, condition_number_max)
    valid = np.asarray(fk.converged, dtype=bool).copy()
    for v in margins.values():
        valid &= np.asarray(v) >= 0.0
    return fk, valid


def _clear_final_setting(
    scene: Scene,
    goal_mm: FloatArray,
    nearest_mm: FloatArray,
    grads_mm: FloatArray,
    goal: Pose,
    rho_mm: float,
    condition_number_max: float,
) -> FloatArray:
    """The final readings: the nearest rounding of the goal's strut lengths when its pose
    satisfies every state condition, else the valid one of the 64 roundings (each strut
    down or up to its scale) whose pose is nearest the goal (``|dp| + rho * dtheta``).

    A docked goal sits in contact: rounding every strut to the nearest graduation can put
    the fragment into the bone (docking_shortening: all six struts 691.82 -> 692.0 mm,
    0.31 mm deep), a setting no order of turns reaches safely; struts 2, 4, 6 rounded up
    and 1, 3, 5 down leave it 0.04 mm clear, 0.08 mm from the goal. When no rounding is
    valid the nearest is kept (the prescription then fails, naming the condition)."""
    if not np.any(grads_mm > 0):
        return nearest_mm
    lo = np.where(grads_mm > 0, np.floor(goal_mm / np.where(grads_mm > 0, grads_mm, 1.0)), 0.0)
    combos = np.where(grads_mm > 0, (lo + _FLOOR_CEIL) * grads_mm, goal_mm)
    combos = np.concatenate([nearest_mm[None], np.unique(combos, axis=0)])
    n = combos.shape[0]
    fk, valid = _settings_near_goal(scene, combos, goal, condition_number_max)
    if valid[0] or not valid.any():
        return nearest_mm
    err = np.linalg.norm(fk.position_mm - goal.position_mm, axis=1) + rho_mm * rotation_angle_rad(
        fk.rotation, np.repeat(goal.rotation[None], n, 0)
    )
    err[~valid] = np.inf
    return np.asarray(combos[int(np.argmin(err))], dtype=float)


_ENDGAME_MAX_MOVES = 600
"""Most single-strut moves the endgame search (:func:`_endgame`) checks (docking_shortening,
default settings: 45)."""


@dataclass(frozen=True)
class _Endgame:
    """The endgame's way to the final readings: the readings after each single-strut
    move, in order (empty: the current readings are final), and why they are final."""

    states: tuple[FloatArray, ...]
    final_mm: FloatArray
    note: str
    moves_checked: int


def _endgame(
    scene: Scene,
    cur_mm: FloatArray,
    cur_p: FloatArray,
    cur_r: FloatArray,
    goal_mm: FloatArray,
    final_mm: FloatArray,
    grads_mm: FloatArray,
    goal: Pose,
    rho_mm: float,
    pos_tol_mm: float,
    rot_tol_deg: float,
    condition_number_max: float,
    cfg: FixatorSettings,
) -> _Endgame | None:
    """The readings to end at, and single-strut moves that reach them, when the
    prescription is stuck next to the goal (no safe order towards ``final_mm``).

    A docked goal sits in contact, and a single strut's turn tilts the fragment: near the
    goal the settings on the scale are either just clear or in the bone, and the final
    readings nearest the goal (:func:`_clear_final_setting`) may have no neighbour on the
    scale from which one strut's turn reaches them without an edge entering the bone
    (docking_shortening: none of the six). Any setting whose pose is valid and within the
    final tolerance (``pos_tol_mm``, ``rot_tol_deg`` from the goal) is an acceptable end.

    Applies when every strut is within one graduation of the goal's rounding down or up.
    The settings are the lattice of each strut's reading down and up from the goal and
    its current one (at most 3 ** 6); every single-strut move between neighbours (one
    step on one strut) is checked as :func:`planning.fixator.plan_session` checks any,
    breadth first from the current readings (at most :data:`_ENDGAME_MAX_MOVES`). Of the
    acceptable settings reached, the one nearest the goal (``|dp| + rho * dtheta``, then
    the fewest moves) is the end; the moves are those of the breadth-first tree (the
    prescription packs them into sessions and checks each session's order again).
    ``None`` when it does not apply or no acceptable setting is reached."""
    if not np.all(grads_mm > 0):
        return None
    lo = np.floor(goal_mm / grads_mm) * grads_mm
    hi = lo + grads_mm
    if np.any(cur_mm < lo - grads_mm - 1e-9) or np.any(cur_mm > hi + grads_mm + 1e-9):
        return None
    vals = [np.unique(np.array([lo[i], hi[i], cur_mm[i]])) for i in range(6)]
    grid = np.array(list(itertools.product(*vals)), dtype=float)  # (M, 6)
    m = grid.shape[0]
    fk, ok = _settings_near_goal(scene, grid, goal, condition_number_max)
    turn = rotation_angle_rad(fk.rotation, np.repeat(goal.rotation[None], m, 0))
    pos_err = np.linalg.norm(fk.position_mm - goal.position_mm, axis=1)
    ok &= (pos_err <= pos_tol_mm) & (deg_from_rad(turn) <= rot_tol_deg)
    err = pos_err + rho_mm * turn
    acceptable = {grid[k].tobytes(): float(err[k]) for k in np.flatnonzero(ok)}
    if not acceptable:
        return None
    index = [{float(x): k for k, x in enumerate(v)} for v in vals]
    start = tuple(int(index[i][float(cur_mm[i])]) for i in range(6))
    parent: dict[tuple[int, ...], tuple[int, ...] | None] = {start: None}
    pose = {start: (cur_p, cur_r)}
    depth = {start: 0}
    queue = [start]
    checked = 0
    while queue and checked < _ENDGAME_MAX_MOVES:
        node = queue.pop(0)
        here = np.array([vals[i][node[i]] for i in range(6)])
        for i in range(6):
            for step in (-1, 1):
                k = node[i] + step
                if not 0 <= k < len(vals[i]):
                    continue
                nxt = (*node[:i], k, *node[i + 1 :])
                if nxt in parent or checked >= _ENDGAME_MAX_MOVES:
                    continue
                there = here.copy()
                there[i] = vals[i][k]
                plan = plan_session(
                    scene,
                    here,
                    there,
                    *pose[node],
                    condition_number_max,
                    cfg.strut_step_mm,
                    cfg.resolution_mm,
                )
                checked += plan.n_moves_checked
                if plan.passed:
                    parent[nxt] = node
                    pose[nxt] = (plan.end_position_mm, plan.end_rotation)
                    depth[nxt] = depth[node] + 1
                    queue.append(nxt)

    def readings(node: tuple[int, ...]) -> FloatArray:
        return np.array([vals[i][node[i]] for i in range(6)], dtype=float)

    reached = [n for n in parent if readings(n).tobytes() in acceptable]
    if not reached:
        return None
    best = min(reached, key=lambda n: (acceptable[readings(n).tobytes()], depth[n]))
    chain: list[FloatArray] = []
    back: tuple[int, ...] | None = best
    while back is not None and back != start:
        chain.append(readings(back))
        back = parent[back]
    chain.reverse()
    end = readings(best)
    k_end = int(np.flatnonzero((grid == end[None]).all(axis=1))[0])
    fmt = "-".join(f"{x:g}" for x in final_mm)
    if np.array_equal(end, final_mm):
        note = (
            f"the last {len(chain)} single-strut turns to the final readings ({fmt} mm) were "
            "found by a search of the settings next to the goal (the path's roundings "
            "had no safe order)"
        )
    else:
        note = (
            f"the final readings nearest the goal ({fmt} mm) cannot be reached by "
            "single-strut turns without violating a condition; the prescription ends at "
            f"{'-'.join(f'{x:g}' for x in end)} mm, {pos_err[k_end]:.3f} mm / "
            f"{float(deg_from_rad(turn[k_end])):.3f} deg from the goal (within the final "
            f"tolerance {pos_tol_mm:g} mm / {rot_tol_deg:g} deg)"
        )
    return _Endgame(tuple(chain), end, note, checked)


def _round_columns(x: FloatArray, grads_mm: FloatArray) -> FloatArray:
    """Each column of ``x`` ``(D, 6)`` rounded to its own graduation (0: not rounded)."""
    out = np.array(x, dtype=float)
    for i in range(out.shape[1]):
        out[:, i] = _round_to(out[:, i], float(grads_mm[i]))
    return out


def _position_tolerance_mm(
    cfg: FixatorSettings, geometry: HexapodGeometry, grads_mm: FloatArray
) -> float:
    """The final position tolerance in effect: the settings', and with strut sizes and no
    explicit tolerance at least one graduation of the coarsest active scale."""
    tol = cfg.position_tolerance_mm
    if cfg.final_position_tolerance_mm is None and geometry.strut_sizes:
        tol = max(tol, float(np.max(grads_mm)))
    return tol


def _endgame_candidates(
    cur_mm: FloatArray, left: list[FloatArray], j_end: int
) -> list[tuple[int, FloatArray]]:
    """The endgame's next sessions to try, longest first: the readings after the first
    ``k`` of its moves still to turn, for every ``k`` up to the first repeat of a strut
    (a session turns each strut once)."""
    out: list[tuple[int, FloatArray]] = []
    moved: set[int] = set()
    prev = cur_mm
    for q in left:
        changed = {int(i) for i in np.flatnonzero(np.abs(q - prev) > 1e-12)}
        if moved & changed:
            break
        moved |= changed
        out.append((j_end, q))
        prev = q
    return out[::-1]


def _prescribe(
    scene: Scene,
    path: SmoothPath,
    cfg: FixatorSettings,
    condition_number_max: float,
    should_stop: Callable[[], bool] | None = None,
) -> FixatorSchedule:
    g = scene.geometry
    k_day = cfg.adjustments_per_day
    rho = fragment_radius_mm(scene)
    points = _tracked_points(scene, path.start)
    point_rates = np.array(
        [s.rate_mm_per_day for s in scene.treatment.structures_at_risk], dtype=float
    )
    dense = path.dense(_TARGET_RESOLUTION_MM)
    target_mm = rod_lengths_mm(g, dense.positions_mm, dense.rotations)  # (D, 6)
    grads = _graduations(g, cfg.graduation_mm)
    readings = _round_columns(target_mm, grads)
    readings[-1] = _clear_final_setting(
        scene, target_mm[-1], readings[-1], grads, path.goal, rho, condition_number_max
    )
    final_mm = readings[-1].copy()
    start_mm = target_mm[0].copy()
    start_sizes = g.strut_active_sizes
    cur_mm = start_mm.copy()
    # settings already passed: a candidate never returns to one (no cycles; letting
    # progress along the path return to one made rounding chatter turn a strut up and
    # down on alternate days near a docked goal)
    visited = {cur_mm.tobytes()}
    cur_p, cur_r = path.start.position_mm.copy(), path.start.rotation.copy()
    rate_rad = float(rad_from_deg(cfg.rotation_rate_deg_per_day))
    j_cur = 0
    sessions: list[FixatorSession] = []
    flags = _range_flags(g, cur_mm, 0, 0)
    swaps: list[StrutSwap] = []
    notes: list[str] = []
    worst: dict[str, float] = {}
    travel_by_day: list[float] = []
    rot_by_day: list[float] = []
    points_by_day: list[FloatArray] = []
    moves_checked = 0
    failure: FixatorFailure | None = None
    day_no, sess_no = 1, 1
    endgame: _Endgame | None = None  # the settings next to the goal, once searched
    endgame_tried = False
    endgame_left: list[FloatArray] = []

    def new_day() -> _Day:
        return _Day(cfg.rate_mm_per_day, rate_rad, point_rates.copy())

    budget = new_day()

    def record(
        order: tuple[int, ...],
        moves: tuple[StrutMove, ...],
        plan: SessionPlan | None,
        done: tuple[StrutSwap, ...] = (),
    ) -> None:
        while len(travel_by_day) < day_no:
            travel_by_day.append(0.0)
            rot_by_day.append(0.0)
            points_by_day.append(np.zeros(len(points)))
        travel = plan.travel_mm if plan else 0.0
        rot = plan.rotation_rad if plan else 0.0
        travel_by_day[day_no - 1] += travel
        rot_by_day[day_no - 1] += rot
        if plan is not None and len(points):
            points_by_day[day_no - 1] = points_by_day[day_no - 1] + plan.point_travel_mm
        sessions.append(
            FixatorSession(
                day=day_no,
                session=sess_no,
                order=order,
                readings_mm=cur_mm.copy(),
                moves=moves,
                clearance_mm=plan.clearance_mm if plan else float("inf"),
                travel_mm=travel,
                rotation_deg=float(deg_from_rad(rot)),
                position_mm=cur_p.copy(),
                euler_deg=euler_deg_from_matrix(cur_r),
                passes=plan.passes if plan else 0,
                point_travel_mm=(
                    plan.point_travel_mm.copy() if plan is not None else np.zeros(len(points))
                ),
                strut_sizes=tuple(g.strut_sizes[k].name for k in g.strut_active_sizes),
                swaps=done,
            )
        )

    while not np.allclose(cur_mm, final_mm, rtol=0.0, atol=1e-9):
        if len(sessions) >= _MAX_SESSIONS:
            notes.append(f"stopped after {_MAX_SESSIONS} sessions without reaching the goal")
            break
        if should_stop is not None and should_stop():
            notes.append(
                f"stopped on day {day_no}, session {sess_no} (abort or the time budget) "
                "before the prescription reached the goal"
            )
            break
        fresh = (
            budget.travel_mm >= cfg.rate_mm_per_day
            and budget.rotation_rad >= rate_rad
            and bool(np.all(budget.points_mm >= point_rates))
        )
        costs = _strut_costs(scene, cur_p, cur_r, rho, points)
        if endgame is not None:
            cands = _endgame_candidates(cur_mm, endgame_left, len(target_mm) - 1)
        else:
            cands = _candidates(
                target_mm, readings, j_cur, cur_mm, costs, budget, k_day - sess_no + 1, cfg, grads
            )
            cands = [c for c in cands if c[1].tobytes() not in visited]  # never back
        att = _attempt_session(
            scene,
            cur_mm,
            cur_p,
            cur_r,
            cands,
            budget,
            cfg,
            condition_number_max,
            target_mm,
            points,
        )
        moves_checked += att.moves_checked
        if (
            endgame is None
            and att.chosen is None
            and att.first_bad is None
            and fresh
            and cfg.pace_fraction < 1.0
        ):
            # nothing passes the estimate's headroom on a fresh day: let the exact check
            # decide on the full day (a one-graduation move just under a slow rate)
            full = dataclasses.replace(cfg, pace_fraction=1.0)
            cands = _candidates(
                target_mm, readings, j_cur, cur_mm, costs, budget, k_day, full, grads
            )
            cands = [c for c in cands if c[1].tobytes() not in visited]
            retry = _attempt_session(
                scene,
                cur_mm,
                cur_p,
                cur_r,
                cands,
                budget,
                full,
                condition_number_max,
                target_mm,
                points,
            )
            moves_checked += retry.moves_checked
            if retry.chosen is not None or retry.first_bad is not None:
                att = retry
        chosen, first_bad, over_budget = att.chosen, att.first_bad, att.over_budget
        if chosen is None:
            if first_bad is not None and not over_budget and not endgame_tried:
                # stuck next to the goal: search the settings there (module docstring)
                endgame_tried = True
                endgame = _endgame(
                    scene,
                    cur_mm,
                    cur_p,
                    cur_r,
                    target_mm[-1],
                    final_mm,
                    grads,
                    path.goal,
                    rho,
                    _position_tolerance_mm(cfg, g, grads),
                    cfg.final_rotation_tolerance_deg,
                    condition_number_max,
                    cfg,
                )
                if endgame is not None:
                    moves_checked += endgame.moves_checked
                    final_mm = endgame.final_mm.copy()
                    endgame_left = list(endgame.states)
                    continue  # the same session, now towards the endgame's readings
            if first_bad is not None and not over_budget:
                failure = _failure_message(day_no, sess_no, first_bad)
                break
            if att.no_size and not over_budget:
                failure = FixatorFailure(
                    day=day_no,
                    session=sess_no,
                    strut=int(att.no_size.split()[1]),
                    conditions=("strut_size",),
                    margins={},
                    message=f"day {day_no}, session {sess_no}: {att.no_size}",
                )
                break
            if fresh:
                notes.append(
                    f"day {day_no}: no setting change fits the day's rate "
                    f"({cfg.rate_mm_per_day:g} mm, {cfg.rotation_rate_deg_per_day:g} deg"
                    + "".join(f", {s.label}" for s in scene.treatment.structures_at_risk)
                    + "): "
                    + _stuck_reason(scene, readings, j_cur, cur_mm, costs, cfg, point_rates)
                )
                break
            record((), (), None)  # hold: nothing fits what is left of today
        else:
            j_new, q, plan, sw = chosen
            done = tuple(
                StrutSwap(
                    strut=i + 1,
                    day=day_no,
                    session=sess_no,
                    from_size=g.strut_sizes[a].name,
                    to_size=g.strut_sizes[b].name,
                    length_mm=float(cur_mm[i]),
                )
                for i, a, b in sw.swaps
            )
            if sw.swaps:
                g = g.with_active_sizes(sw.active)
                scene = dataclasses.replace(scene, geometry=g)
                grads = _graduations(g, cfg.graduation_mm)
                for i, _, _ in sw.swaps:  # later readings of a swapped strut: its new scale
                    readings[:, i] = _round_to(target_mm[:, i], float(grads[i]))
                    final_mm[i] = readings[-1, i]
                swaps.extend(done)
            moves = tuple(
                StrutMove(m.strut + 1, m.reading_mm, m.clearance_mm, m.travel_mm)
                for m in plan.moves
            )
            for m in plan.moves:
                for name, v in m.worst_margins.items():
                    worst[name] = min(worst.get(name, float("inf")), v)
            cur_mm = q.copy()
            visited.add(cur_mm.tobytes())
            if endgame is not None:  # the endgame's moves this session turned
                done_at = [k for k, x in enumerate(endgame_left) if np.array_equal(x, q)]
                endgame_left = endgame_left[done_at[0] + 1 :] if done_at else endgame_left
            cur_p, cur_r = plan.end_position_mm.copy(), plan.end_rotation.copy()
            j_cur = max(j_cur, j_new)
            budget.travel_mm -= plan.travel_mm
            budget.rotation_rad -= plan.rotation_rad
            if len(points):
                budget.points_mm = budget.points_mm - plan.point_travel_mm
            record(tuple(s + 1 for s in plan.order), moves, plan, done)
            flags.extend(_range_flags(g, cur_mm, day_no, sess_no))
        sess_no += 1
        if sess_no > k_day:
            day_no, sess_no = day_no + 1, 1
            budget = new_day()

    fin_mm = float(np.linalg.norm(cur_p - path.goal.position_mm))
    fin_deg = float(deg_from_rad(rotation_angle_rad(cur_r, path.goal.rotation)))
    reached = np.allclose(cur_mm, final_mm, rtol=0.0, atol=1e-9)
    if not reached and failure is None and not notes:
        notes.append("the goal readings were not reached")
    pos_tol = _position_tolerance_mm(cfg, g, grads)
    flagged = fin_mm > pos_tol or fin_deg > cfg.final_rotation_tolerance_deg
    if flagged and reached:
        notes.append(
            f"final pose error after rounding {fin_mm:.3f} mm / {fin_deg:.3f} deg exceeds "
            f"the tolerance {pos_tol:g} mm / "
            f"{cfg.final_rotation_tolerance_deg:g} deg"
        )
    day_travel = np.asarray(travel_by_day, dtype=float)
    day_rot = np.asarray(rot_by_day, dtype=float)
    day_points = (np.stack(points_by_day) if points_by_day else np.zeros((0, len(points)))).reshape(
        len(travel_by_day), len(points)
    )
    clear = [v for name, v in worst.items() if is_clearance(name)]
    passed = bool(
        failure is None
        and reached
        and not notes
        and not flags
        and not flagged
        and all(v >= 0.0 for v in worst.values())
        and np.all(day_travel <= cfg.rate_mm_per_day + 1e-9)
        and np.all(deg_from_rad(day_rot) <= cfg.rotation_rate_deg_per_day + 1e-9)
        and np.all(day_points <= point_rates[None, :] + 1e-9)
    )
    return FixatorSchedule(
        settings=cfg,
        start_strut_lengths_mm=start_mm,
        start_position_mm=path.start.position_mm.copy(),
        sessions=tuple(sessions),
        total_days=len(travel_by_day),
        flags=tuple(flags),
        day_travel_mm=day_travel,
        day_rotation_deg=np.asarray(deg_from_rad(day_rot), dtype=float),
        worst_clearance_mm=float(min(clear)) if clear else float("inf"),
        state_worst_margins=worst,
        final_position_error_mm=fin_mm,
        final_rotation_error_deg=fin_deg,
        final_error_flagged=bool(flagged),
        failure=failure,
        passed=passed,
        moves_checked=moves_checked,
        notes=tuple(notes),
        treatment=scene.treatment,
        day_point_travel_mm=day_points,
        swaps=tuple(swaps),
        strut_sizes=g.strut_sizes,
        start_strut_sizes=tuple(g.strut_sizes[k].name for k in start_sizes),
        position_tolerance_mm=pos_tol,
        final_readings_note=endgame.note if endgame is not None else "",
    )
