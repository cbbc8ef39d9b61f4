"""The domain pipeline: plan -> smooth -> fit -> certify -> schedule, with recovery.

:func:`run_pipeline` is the one call behind ``hexaplan plan`` and the REST plan jobs.
It takes a problem, frozen bounded :class:`PipelineSettings` and a seed, and returns a
typed :class:`PipelineResult`: the planner's result, the motion (smoothing, timed rod
trajectory, certificate, schedule), every attempt made, and a verdict with its reason.
Front ends only translate: options -> settings, result -> JSON.

Stages of one attempt
---------------------
1. plan in the scene grown by the execution buffer (:attr:`MotionSettings.buffer_mm`);
2. smooth in the same grown scene; fit the timed rod trajectory;
3. certify the trajectory against the *real* scene (independent dense check);
4. robot time series (certified trajectory only) or fixator prescription.

Recovery
--------
When a motion is asked for and the smoothing, the certificate or the schedule refuses
it, or the planner runs out of time, the pipeline does not answer "not certified" at
once: it walks the ladder :attr:`PipelineSettings.recovery` (by default
:data:`DEFAULT_RECOVERY`: a straight docking approach, a larger execution buffer,
x2 and x4, and other seeds derived deterministically from the requested one,
:func:`derived_seed`) within
:attr:`PipelineSettings.time_budget_s`, and stops at the first certified motion.
The first step, "straight dock", is a local repair for a fragment docking onto a
bone: plan to the pose :data:`DOCK_APPROACH_MM` back along the fragment's axis and
dock by a pure translation (:func:`docking_approach`). Each step is one
:class:`RecoveryStep` (a line: buffer factor, seed index, settings overrides, the
kind of refusal it answers), so adding a step, e.g. planning the orientation
(``overrides=(("orientation", "plan"),)`` once that setting exists), is one line.
Every attempt is recorded (:class:`Attempt`) with its seed, buffer, docking
approach, planner time limit and why it failed: re-running :func:`run_pipeline`
with that seed, ``clearance_buffer_mm`` and ``dock_approach_mm`` and
``recovery=()`` reproduces it (up to the wall-clock planner time limit).

Failures re-planning cannot fix end the ladder at once: an invalid start or goal, a
rod velocity/acceleration or rest condition, or an FK deviation of the chosen fit
(a property of the fit and tolerance, not of the path; see :data:`RECOVERABLE`).

Bounded outputs
---------------
A robot schedule / trajectory time series longer than
:attr:`PipelineSettings.max_samples` samples, or a fixator prescription longer than
:attr:`PipelineSettings.max_days` days, is refused with
:class:`~planning.errors.InvalidInputError` naming the option, the derived count
and the limit, before anything of that size is allocated: first from lower bounds
before planning (rod travel over the velocity and acceleration limits; start-goal
distance over the daily rate), then from the exact duration or path length.

Stopping and progress
---------------------
``should_stop()`` (deadline or abort) is polled between stages and attempts; a stop
is a verdict (:attr:`Verdict.STOPPED`), not an exception. The planner itself is
bounded by its time limit (at most the remaining budget). ``progress(fraction)`` is
called at most every :data:`PROGRESS_INTERVAL_S` (and at 1.0), non-decreasing.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planning.certify import (
    DEFAULT_CONDITION_NUMBER_MAX,
    DEFAULT_FK_TOLERANCE_DEG,
    DEFAULT_FK_TOLERANCE_MM,
    STATE_CONDITIONS,
    Certificate,
    CertificateLimits,
    certify_trajectory,
    scene_state_margins,
)
from planning.errors import InvalidInputError, PlanningError
from planning.planners import PathSummary, PlanResult, PostprocessConfig, Status, plan
from planning.planners.registry import get_planner
from planning.pose import Pose, rotation_angle_rad
from planning.robot import rod_lengths_mm
from planning.scene import PlanningProblem, inflated, inflated_problem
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
from planning.units import FloatArray
from planning.validity import make_validators

DESIRED_RESOLUTION_MM = 0.02
"""Sampling of the desired path for the FK deviation (well below the tolerance)."""
MAX_SAMPLES_DEFAULT = 200_000
"""Default limit of the robot schedule / trajectory time series, samples."""
MAX_DAYS_DEFAULT = 3650
"""Default limit of a fixator prescription, days (ten years)."""
MAX_BUFFER_MM = 10.0
"""Largest execution buffer, mm (also the cap of a recovery step's buffer factor)."""
PROGRESS_INTERVAL_S = 0.2
"""Shortest interval between two progress reports, s."""
MIN_ATTEMPT_TIME_S = 0.05
"""An attempt is not started with less planner time left than this, s."""

RECOVERABLE = frozenset({*STATE_CONDITIONS, "smoothed_path", "schedule", "planner"})
"""Failed conditions another path can remove (geometry, smoothing, schedule checks,
a planner timeout); any other failed condition ends the recovery ladder."""


class OutputLimitError(InvalidInputError):
    """A schedule or trajectory would exceed its stated size limit (an input error)."""


def _check(name: str, value: float, lo: float, hi: float, lo_open: bool = True) -> None:
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise InvalidInputError(f"{name} = {value} must be in {bracket}{lo:g}, {hi:g}]")


# --------------------------------------------------------------------------------------
# settings
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MotionSettings:
    """The motion stage: smoothing, timed rod trajectory, certificate and schedule.

    Attributes
    ----------
    schedule : None, "robot" or "fixator"
        Add a robot time series or a fixator day-by-day prescription.
    fit : FitKind
        Piecewise 7th-degree C3 spline (default) or the paper's single polynomial.
    v_max_mm_s, a_max_mm_s2 : float in (0, 1000]
        Rod velocity and acceleration limits.
    sample_rate_hz : float in (0, 1000]
        Robot schedule / trajectory sample rate.
    rate_mm_per_day : float in (0, 10]
        Fixator correction rate.
    adjustments_per_day : int in 1..4
    graduation_mm : float in [0, 5]
        Fixator strut scale step (0: no rounding).
    fk_tolerance_mm, fk_tolerance_deg : float in (0, 10]
        Largest deviation of the actual (FK) motion from the smoothed path.
    condition_number_max : float in [1, 1e6]
    sample_spacing_mm : float in (0, 5]
        Spacing (pose metric) of the samples the rod trajectory is fitted to.
    compare_fits : bool
        Also fit and certify the other fit kind, for comparison.
    clearance_buffer_mm : float in [0, 10] or None
        Extra clearance kept while planning and smoothing, on top of the safety
        margins; ``None`` = the default for the schedule (:attr:`buffer_mm`).
    """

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

    def __post_init__(self) -> None:
        if self.schedule not in (None, "robot", "fixator"):
            raise InvalidInputError(f"schedule must be 'robot' or 'fixator', got {self.schedule!r}")
        object.__setattr__(self, "fit", FitKind(self.fit))
        _check("v_max_mm_s", self.v_max_mm_s, 0.0, 1000.0)
        _check("a_max_mm_s2", self.a_max_mm_s2, 0.0, 1000.0)
        _check("sample_rate_hz", self.sample_rate_hz, 0.0, 1000.0)
        _check("rate_mm_per_day", self.rate_mm_per_day, 0.0, 10.0)
        if self.adjustments_per_day not in (1, 2, 3, 4):
            raise InvalidInputError(
                f"adjustments_per_day must be 1, 2, 3 or 4, got {self.adjustments_per_day}"
            )
        _check("graduation_mm", self.graduation_mm, 0.0, 5.0, lo_open=False)
        _check("fk_tolerance_mm", self.fk_tolerance_mm, 0.0, 10.0)
        _check("fk_tolerance_deg", self.fk_tolerance_deg, 0.0, 10.0)
        _check("condition_number_max", self.condition_number_max, 1.0, 1e6, lo_open=False)
        _check("sample_spacing_mm", self.sample_spacing_mm, 0.0, 5.0)
        b = self.clearance_buffer_mm
        if b is not None:
            _check("clearance_buffer_mm", b, 0.0, MAX_BUFFER_MM, lo_open=False)

    @property
    def buffer_mm(self) -> float:
        """Execution buffer in force, mm.

        The certificate accepts an actual (FK) motion up to ``fk_tolerance_mm`` off
        the smoothed path and then checks clearance on that actual motion, so by
        default a robot plan keeps ``fk_tolerance_mm`` of extra clearance. A manual
        fixator's struts are set to a graduation, which moves the fragment off the
        planned path by up to about one graduation, so by default the fixator plan
        keeps one graduation -- and at least ``fk_tolerance_mm``, since its motion must
        pass the same certificate (with graduation 0, "no rounding", a buffer of 0 left
        the smoothed path touching the keep-out zones, the certificate refused it by
        ~5e-3 mm between samples and the prescription of that attempt alone could take
        the whole time budget). The certificate and the prescription check the real
        zones.
        """
        if self.clearance_buffer_mm is not None:
            return self.clearance_buffer_mm
        if self.schedule == "fixator":
            return max(self.graduation_mm, self.fk_tolerance_mm)
        return self.fk_tolerance_mm

    def certificate_limits(self) -> CertificateLimits:
        return CertificateLimits(
            v_max_mm_s=self.v_max_mm_s,
            a_max_mm_s2=self.a_max_mm_s2,
            fk_tolerance_mm=self.fk_tolerance_mm,
            fk_tolerance_deg=self.fk_tolerance_deg,
            condition_number_max=self.condition_number_max,
        )

    def fixator_settings(self) -> FixatorSettings:
        return FixatorSettings(
            rate_mm_per_day=self.rate_mm_per_day,
            adjustments_per_day=self.adjustments_per_day,
            graduation_mm=self.graduation_mm,
        )


@dataclass(frozen=True)
class RecoveryStep:
    """One rung of the recovery ladder: how an attempt differs from the request.

    Attributes
    ----------
    name : str
        Recorded in the attempt (e.g. ``"buffer x2"``).
    buffer_factor : float in [1, 100]
        Execution buffer = factor x the requested buffer (at least
        ``buffer_floor_mm``), capped at :data:`MAX_BUFFER_MM`.
    seed_index : int >= 0
        0: the requested seed; ``k > 0``: :func:`derived_seed` (seed, k).
    overrides : tuple of (name, value)
        Fields of :class:`PipelineSettings` or :class:`MotionSettings` to replace,
        e.g. ``(("planner", "rrt-connect"),)``.
    buffer_floor_mm : float in [0, 10]
        Smallest buffer of this step, mm (for a request with no buffer).
    for_failures : tuple of str
        Tried only when the previous attempt failed one of these conditions (empty:
        always); e.g. a larger buffer answers a clearance refusal, not a timeout.
    """

    name: str
    buffer_factor: float = 1.0
    seed_index: int = 0
    overrides: tuple[tuple[str, Any], ...] = ()
    buffer_floor_mm: float = 0.0
    for_failures: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.name:
            raise InvalidInputError("a recovery step needs a name")
        _check("buffer_factor", self.buffer_factor, 1.0, 100.0, lo_open=False)
        if not (isinstance(self.seed_index, int) and self.seed_index >= 0):
            raise InvalidInputError(f"seed_index must be an int >= 0, got {self.seed_index!r}")
        _check("buffer_floor_mm", self.buffer_floor_mm, 0.0, MAX_BUFFER_MM, lo_open=False)


DOCK_APPROACH_MM = 3.0
"""Length of the straight docking approach of the recovery ladder, mm."""

CLEARANCE_FAILURES: tuple[str, ...] = (*STATE_CONDITIONS, "smoothed_path", "schedule")
"""Refusals a larger execution buffer can answer."""

_DOCKED = (("dock_approach_mm", DOCK_APPROACH_MM),)
ORIENTATIONS = ("interpolate", "plan")
DEFAULT_RECOVERY: tuple[RecoveryStep, ...] = (
    RecoveryStep("straight dock", overrides=_DOCKED),
    RecoveryStep("plan orientation", overrides=(("orientation", "plan"),)),
    RecoveryStep("buffer x2", 2.0, 0, _DOCKED, 0.1, CLEARANCE_FAILURES),
    RecoveryStep("another seed", 1.0, 1, _DOCKED),
    RecoveryStep("buffer x4", 4.0, 0, _DOCKED, 0.2, CLEARANCE_FAILURES),
    RecoveryStep("another seed, buffer x2", 2.0, 2, _DOCKED, 0.1),
    RecoveryStep("a third seed", 1.0, 3, _DOCKED),
    RecoveryStep("another seed, buffer x4", 4.0, 4, _DOCKED, 0.2),
)
"""The default ladder, tried in order after the requested attempt fails. A step whose
plan and path equal an earlier attempt's (e.g. "straight dock" without a bone) is
skipped; a step whose plan equals an earlier one reuses it without re-planning."""


@dataclass(frozen=True)
class PipelineSettings:
    """Everything a plan request asks of the pipeline (frozen, bounded).

    Attributes
    ----------
    planner : str
        A registered planner name (:data:`planning.planners.PLANNER_NAMES`).
    postprocess : bool
        Post-process the planner's path (default true).
    contact : bool or None
        With the post-processing, the contact optimisation of docked 6-DOF paths
        (:attr:`planning.planners.PostprocessConfig.contact`, default true). ``None``
        (auto): with a motion and orientation "plan", the planner runs twice with the
        same seed (post-processed with and without it) and the path whose execution measure
        (:func:`execution_measure_mm`) is smaller is kept (the attempt says which and why);
        without a motion, on.
    motion : MotionSettings or None
        ``None``: plan only (no smoothing, certificate or schedule, no recovery).
    time_budget_s : float in (0, 3600]
        Wall-clock budget of the whole call, recovery included: an attempt starts
        only within it and its planner gets at most what is left; the motion stage
        of the last attempt (seconds) may run past it.
    planner_time_limit_s : float in (0, 600] or None
        Per-attempt planner limit (``None``: the planner's default), never more
        than the budget left.
    recovery : tuple of RecoveryStep
        The ladder tried when a requested motion is refused; ``()`` disables it.
    max_samples : int in [2, 10^7]
        Largest robot schedule / trajectory time series, samples.
    max_days : int in [1, 36500]
        Largest fixator prescription, days.
    orientation : {"interpolate", "plan"}
        The planners' orientation mode (:func:`planning.planners.plan`): the paper's
        interpolated orientation (default) or 6-DOF planning.
    dock_approach_mm : float in [0, 20]
        When > 0 and the scene has a bone: plan to (from) the pose this far back
        along the fragment's axis and dock (undock) by a straight move
        (:func:`docking_approach`); 0 (default): plan to the goal itself. The
        recovery ladder sets it.
    """

    planner: str = "improved-rrt-star"
    postprocess: bool = True
    contact: bool | None = True
    motion: MotionSettings | None = None
    time_budget_s: float = 60.0
    planner_time_limit_s: float | None = None
    recovery: tuple[RecoveryStep, ...] = DEFAULT_RECOVERY
    max_samples: int = MAX_SAMPLES_DEFAULT
    max_days: int = MAX_DAYS_DEFAULT
    dock_approach_mm: float = 0.0
    orientation: str = "interpolate"

    def __post_init__(self) -> None:
        get_planner(self.planner)  # InvalidInputError naming the choices
        if self.orientation not in ORIENTATIONS:
            raise InvalidInputError(
                f"orientation {self.orientation!r} must be one of {', '.join(ORIENTATIONS)}"
            )
        _check("time_budget_s", self.time_budget_s, 0.0, 3600.0)
        if self.planner_time_limit_s is not None:
            _check("planner_time_limit_s", self.planner_time_limit_s, 0.0, 600.0)
        if not 2 <= self.max_samples <= 10**7:
            raise InvalidInputError(f"max_samples = {self.max_samples} must be in [2, 1e7]")
        if not 1 <= self.max_days <= 36500:
            raise InvalidInputError(f"max_days = {self.max_days} must be in [1, 36500]")
        _check("dock_approach_mm", self.dock_approach_mm, 0.0, 20.0, lo_open=False)
        known = {f.name for f in dataclasses.fields(PipelineSettings)} | {
            f.name for f in dataclasses.fields(MotionSettings)
        }
        for step in self.recovery:
            for key, _ in step.overrides:
                if key not in known:
                    raise InvalidInputError(
                        f"recovery step {step.name!r} overrides unknown setting {key!r}"
                    )


def derived_seed(seed: int, index: int) -> int:
    """The ``index``-th seed derived from ``seed`` (deterministic; ``index`` 0 is ``seed``).

    From :class:`numpy.random.SeedSequence` over ``(seed, index)``, in ``[0, 2^63)``.
    """
    if index == 0:
        return int(seed)
    words = np.random.SeedSequence([int(seed), int(index)]).generate_state(2, np.uint32)
    return (int(words[0]) << 32 | int(words[1])) & (2**63 - 1)


def apply_step(
    settings: PipelineSettings, step: RecoveryStep
) -> tuple[PipelineSettings, MotionSettings | None]:
    """The settings of one attempt: ``step``'s overrides and buffer applied."""
    top = {f.name for f in dataclasses.fields(PipelineSettings)}
    over_top = {k: v for k, v in step.overrides if k in top}
    over_motion = {k: v for k, v in step.overrides if k not in top}
    s = dataclasses.replace(settings, **over_top) if over_top else settings
    m = s.motion
    if m is not None:
        if over_motion:
            m = dataclasses.replace(m, **over_motion)
        buffer = min(MAX_BUFFER_MM, max(step.buffer_floor_mm, step.buffer_factor * m.buffer_mm))
        if buffer != m.buffer_mm:
            m = dataclasses.replace(m, clearance_buffer_mm=buffer)
        s = dataclasses.replace(s, motion=m)
    return s, m


# --------------------------------------------------------------------------------------
# typed results
# --------------------------------------------------------------------------------------


class Verdict(StrEnum):
    """What the pipeline's answer is good for."""

    CERTIFIED = "certified"
    """A certified motion (and a usable schedule when one was asked for)."""
    PLANNED = "planned"
    """Plan only (no motion asked for): an exact path."""
    NOT_CERTIFIED = "not_certified"
    """A motion was asked for and none passed (the reason says why)."""
    NO_PATH = "no_path"
    """Plan only, and the planner found no exact path."""
    STOPPED = "stopped"
    """``should_stop()`` said stop (deadline or abort) before an answer."""


@dataclass(frozen=True)
class MotionOutcome:
    """The motion stage's objects for one planned path.

    Attributes
    ----------
    smoothing : SmoothingResult
    trajectory : RodTrajectory
    certificate : Certificate
    sample_u : (M,) float
        Path parameter of each fit sample (``trajectory.sample_t_s`` maps time to it).
    alternative : (RodTrajectory, Certificate) or None
        The other fit kind, when ``compare_fits``.
    robot : RobotSchedule or None
        Only for a certified trajectory with ``schedule="robot"``.
    fixator : FixatorSchedule or None
        With ``schedule="fixator"``, a certified trajectory and a smoothed path that
        passed.
    settings : MotionSettings
        The settings used (buffer included).
    """

    smoothing: SmoothingResult
    trajectory: RodTrajectory
    certificate: Certificate
    sample_u: FloatArray
    alternative: tuple[RodTrajectory, Certificate] | None
    robot: RobotSchedule | None
    fixator: FixatorSchedule | None
    settings: MotionSettings = field(default_factory=MotionSettings)

    @property
    def failed(self) -> tuple[str, ...]:
        """Failed conditions: the certificate's, ``smoothed_path``, ``schedule``."""
        out = list(self.certificate.failed)
        if not self.smoothing.passed:
            out.append("smoothed_path")
        sched = self.settings.schedule
        if sched == "fixator" and (
            (self.fixator is None and not out)
            or (self.fixator is not None and not self.fixator.passed)
        ):
            out.append("schedule")
        if sched == "robot" and self.robot is None and not out:
            out.append("schedule")
        return tuple(out)

    @property
    def passed(self) -> bool:
        """Certified, smoothed path valid, and the schedule (if asked for) usable."""
        return not self.failed


@dataclass(frozen=True)
class Attempt:
    """One planning attempt of the pipeline, enough to reproduce it.

    Attributes
    ----------
    index : int
        0 for the request as given, then one per recovery step tried.
    step : str
        ``"requested"`` or the recovery step's name.
    seed : int
    clearance_buffer_mm : float
        Execution buffer planned and smoothed with (0 without a motion).
    planner : str
    planner_time_limit_s : float
    status : Status
        The planner's status.
    certified : bool
        This attempt's answer was usable (certified motion or, plan only, exact path).
    failed : tuple of str
        Failed conditions (``"planner"`` when no exact path, ``"motion"`` when no
        motion could be made).
    reason : str
    time_s : float
        Wall time of the attempt.
    dock_approach_mm : float
        Straight docking approach applied (0: none; see :func:`docking_approach`).
    plan_reused_from : int or None
        Index of the earlier attempt whose plan was reused (same planner, seed and
        buffer), instead of planning again.
    contact_choice : str or None
        With ``contact`` auto and both post-processings made: which path was kept and
        the two execution measures (JSON ``contact_optimisation``); else ``None``.
    """

    index: int
    step: str
    seed: int
    clearance_buffer_mm: float
    planner: str
    planner_time_limit_s: float
    status: Status
    certified: bool
    failed: tuple[str, ...]
    reason: str
    time_s: float
    dock_approach_mm: float = 0.0
    plan_reused_from: int | None = None
    orientation: str = "interpolate"
    contact_choice: str | None = None

    def as_dict(self) -> dict[str, object]:
        return {
            "index": self.index,
            "step": self.step,
            "seed": self.seed,
            "clearance_buffer_mm": self.clearance_buffer_mm,
            "planner": self.planner,
            "planner_time_limit_s": self.planner_time_limit_s,
            "status": self.status.value,
            "certified": self.certified,
            "failed": list(self.failed),
            "reason": self.reason,
            "time_s": round(self.time_s, 6),
            "dock_approach_mm": self.dock_approach_mm,
            "plan_reused_from": self.plan_reused_from,
            "orientation": self.orientation,
            "contact_optimisation": self.contact_choice,
        }


@dataclass(frozen=True)
class PipelineResult:
    """Typed outcome of :func:`run_pipeline`.

    The plan and motion are those of the chosen attempt: the certified one, else the
    requested one (attempt 0), so the top level always answers what was asked.

    Attributes
    ----------
    plan : PlanResult or None
        ``None`` only when stopped before the first plan. With a docking approach its
        ``path`` is start -> planned path -> goal (the path that was smoothed) and
        ``raw`` the planner's own path between the moved ends.
    motion : MotionOutcome or None
        ``None`` without a motion request, or when none could be made.
    motion_error : str or None
        Why no motion could be made (no exact path, or the core refused it).
    settings : PipelineSettings
        Effective settings of the chosen attempt (its buffer included).
    seed : int
        Seed of the chosen attempt; ``requested_seed`` the one asked for.
    requested_seed : int
    buffer_mm : float
        Execution buffer of the chosen attempt (0 without a motion).
    attempts : tuple of Attempt
    verdict : Verdict
    reason : str
    time_s : float
    """

    plan: PlanResult | None
    motion: MotionOutcome | None
    motion_error: str | None
    settings: PipelineSettings
    seed: int
    requested_seed: int
    buffer_mm: float
    attempts: tuple[Attempt, ...]
    verdict: Verdict
    reason: str
    time_s: float

    @property
    def ok(self) -> bool:
        """The answer is usable: certified, or (plan only) an exact path."""
        return self.verdict in (Verdict.CERTIFIED, Verdict.PLANNED)


# --------------------------------------------------------------------------------------
# bounded outputs
# --------------------------------------------------------------------------------------


def robot_sample_count(duration_s: float, sample_rate_hz: float) -> int:
    """Samples of a time series over ``[0, duration_s]`` at ``sample_rate_hz`` (end included)."""
    x = duration_s * sample_rate_hz
    if not math.isfinite(x):
        return 2**62
    return int(min(2.0**62, math.floor(x + 1e-9))) + 2


def fixator_day_count(length_mm: float, rotation_deg: float, settings: FixatorSettings) -> int:
    """Days a prescription along a path of this length and rotation needs (paced)."""
    per_day = settings.pace_fraction
    days = max(
        length_mm / (per_day * settings.rate_mm_per_day),
        rotation_deg / (per_day * settings.rotation_rate_deg_per_day),
    )
    return int(min(2.0**62, math.ceil(days - 1e-9))) if math.isfinite(days) else 2**62


def _refuse_samples(n: int, limit: int, what: str, m: MotionSettings) -> None:
    if n > limit:
        raise OutputLimitError(
            f"the robot schedule / trajectory would need {n} samples ({what} at "
            f"sample_rate_hz = {m.sample_rate_hz:g} Hz, v_max_mm_s = {m.v_max_mm_s:g}, "
            f"a_max_mm_s2 = {m.a_max_mm_s2:g}); the limit is {limit} samples (max_samples): "
            "raise v_max_mm_s / a_max_mm_s2 or lower sample_rate_hz"
        )


def _refuse_days(n: int, limit: int, what: str, m: MotionSettings) -> None:
    if n > limit:
        raise OutputLimitError(
            f"the fixator prescription would need {n} days ({what} at rate_mm_per_day = "
            f"{m.rate_mm_per_day:g} mm/day); the limit is {limit} days (max_days): raise "
            "rate_mm_per_day"
        )


def check_output_bounds(problem: PlanningProblem, settings: PipelineSettings) -> None:
    """Refuse, before planning, a request whose outputs must exceed the limits.

    Lower bounds valid for any path: each rod travels at least ``|L_goal - L_start|``,
    which takes at least ``max(d / v_max, 2 sqrt(d / a_max))`` from rest to rest; the
    fragment travels at least the start-goal distance and rotation.

    Raises
    ------
    InvalidInputError
        Naming the option, the derived count and the limit.
    """
    m = settings.motion
    if m is None:
        return
    g = problem.scene.geometry
    ends = np.stack([problem.start.position_mm, problem.goal.position_mm])
    rots = np.stack([problem.start.rotation, problem.goal.rotation])
    lengths = rod_lengths_mm(g, ends, rots)
    d = float(np.max(np.abs(lengths[1] - lengths[0])))
    t_min = max(d / m.v_max_mm_s, 2.0 * math.sqrt(d / m.a_max_mm_s2))
    n = robot_sample_count(t_min, m.sample_rate_hz)
    _refuse_samples(n, settings.max_samples, f"at least {t_min:.6g} s of motion", m)
    if m.schedule == "fixator":
        dist = float(np.linalg.norm(ends[1] - ends[0]))
        turn = float(np.rad2deg(rotation_angle_rad(rots[0], rots[1])))
        fx = dataclasses.replace(m.fixator_settings(), pace_fraction=1.0)
        days = fixator_day_count(dist, turn, fx)
        _refuse_days(days, settings.max_days, f"at least {dist:.6g} mm of travel", m)


# --------------------------------------------------------------------------------------
# the motion stage
# --------------------------------------------------------------------------------------


def sample_for_fit(
    problem: PlanningProblem, path: SmoothPath, spacing_mm: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``u``, pose arc length ``s`` (mm) and IK rod lengths ``(M, 6)`` along ``path``."""
    dense = path.dense(min(0.1, spacing_mm / 2))
    m = max(8, int(np.ceil(dense.s_pose_mm[-1] / spacing_mm)) + 1)
    u, pos, rot = path.at_arc_length(np.linspace(0.0, 1.0, m))
    s = np.interp(u, dense.u, dense.s_pose_mm)
    keep = np.concatenate([[True], np.diff(s) > 1e-12])
    return u[keep], s[keep], rod_lengths_mm(problem.scene.geometry, pos[keep], rot[keep])


def fixator_stage(
    problem: PlanningProblem,
    path: SmoothPath,
    margins: Callable[[FloatArray, FloatArray], dict[str, FloatArray]],
    motion: MotionSettings,
    should_stop: Callable[[], bool] | None = None,
) -> FixatorSchedule:
    """The one call of the fixator prescription (its signature is about to change).

    Parameters
    ----------
    problem : PlanningProblem
        The real (not buffered) problem: scene, robot, start and goal.
    path : SmoothPath
        The smoothed path that passed.
    margins : callable
        State margins of the real scene (:func:`planning.certify.scene_state_margins`).
    motion : MotionSettings
    should_stop : callable, optional
        Polled every session (abort or the pipeline's time budget).
    """
    return fixator_schedule(
        problem.scene.geometry,
        path,
        margins,
        motion.fixator_settings(),
        should_stop=should_stop,
    )


def run_motion(
    problem: PlanningProblem,
    waypoint_positions_mm: ArrayLike,
    waypoint_rotations: ArrayLike,
    motion: MotionSettings | None = None,
    max_samples: int = MAX_SAMPLES_DEFAULT,
    max_days: int = MAX_DAYS_DEFAULT,
    should_stop: Callable[[], bool] | None = None,
    fixator_deadline_s: float | None = None,
) -> MotionOutcome | None:
    """Smooth, fit, certify and (optionally) schedule a planned polyline.

    Parameters
    ----------
    problem : PlanningProblem
        The real problem; smoothing keeps ``motion.buffer_mm`` on top of it.
    waypoint_positions_mm : (N, 3) float
        The planner's path, start exactly first and goal exactly last, base frame.
    waypoint_rotations : (N, 3, 3) float
    motion : MotionSettings, optional
    max_samples, max_days : int
        Output limits (see :func:`check_output_bounds`).
    should_stop : callable, optional
        Polled between stages; ``None`` is returned when it says stop.
    fixator_deadline_s : float, optional
        ``time.perf_counter()`` value past which the fixator prescription stops (polled
        every session, like ``should_stop``): a prescription that could not be
        finished in time is returned unusable, saying so.

    Raises
    ------
    OutputLimitError
        (an :class:`~planning.errors.InvalidInputError`) when the schedule or
        trajectory would exceed ``max_samples`` or ``max_days``.
    """
    opts = motion or MotionSettings()
    stop = should_stop or (lambda: False)
    margins = scene_state_margins(problem.scene, opts.condition_number_max)
    cert_problem = problem
    if opts.schedule == "fixator" and problem.scene.geometry.strut_sizes:
        # a prescription may swap struts: its own per-move checks use each strut's size
        # at that moment; the path and the timed trajectory keep the overall rod range
        g_any = problem.scene.geometry.any_size()
        cert_problem = dataclasses.replace(
            problem, scene=dataclasses.replace(problem.scene, geometry=g_any)
        )
    smoothing_margins = (
        scene_state_margins(inflated(cert_problem.scene, opts.buffer_mm), opts.condition_number_max)
        if opts.buffer_mm > 0.0
        else scene_state_margins(cert_problem.scene, opts.condition_number_max)
        if cert_problem is not problem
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
    if opts.schedule == "fixator":
        days = fixator_day_count(
            smoothing.length_mm, smoothing.rotation_deg, opts.fixator_settings()
        )
        _refuse_days(days, max_days, f"{smoothing.length_mm:.6g} mm of smoothed path", opts)
    if stop():
        return None
    u, s, lengths = sample_for_fit(problem, path, opts.sample_spacing_mm)
    limits = RodLimits(opts.v_max_mm_s, opts.a_max_mm_s2)
    desired = path.dense(DESIRED_RESOLUTION_MM)
    cert_limits = opts.certificate_limits()

    def fit_and_certify(kind: FitKind) -> tuple[RodTrajectory, Certificate]:
        traj = fit_trajectory(s, lengths, limits, kind)
        n = robot_sample_count(traj.duration_s, opts.sample_rate_hz)
        _refuse_samples(n, max_samples, f"{traj.duration_s:.6g} s of motion", opts)
        cert = certify_trajectory(
            cert_problem, traj, desired.positions_mm, desired.rotations, cert_limits
        )
        return traj, cert

    trajectory, certificate = fit_and_certify(opts.fit)
    if stop():
        return None
    alternative = None
    if opts.compare_fits:
        other = FitKind.SINGLE if opts.fit is FitKind.PIECEWISE else FitKind.PIECEWISE
        alternative = fit_and_certify(other)
    robot = None
    fixator = None
    if opts.schedule == "robot" and certificate.passed and smoothing.passed:
        robot = robot_schedule(trajectory, opts.sample_rate_hz)
    if opts.schedule == "fixator" and certificate.passed and smoothing.passed:
        # as the robot's: a prescription only for a certified motion (an uncertified
        # one is refused whatever its prescription; the order search near the keep-out
        # zones can take tens of seconds the recovery ladder then lacks)
        deadline = fixator_deadline_s

        def fixator_stop() -> bool:
            return stop() or (deadline is not None and time.perf_counter() > deadline)

        fixator = fixator_stage(problem, path, margins, opts, should_stop=fixator_stop)
    return MotionOutcome(
        smoothing, trajectory, certificate, u, alternative, robot, fixator, settings=opts
    )


@dataclass(frozen=True)
class DockingApproach:
    """A planning problem whose ends are moved back from the bone, and the moves.

    Attributes
    ----------
    problem : PlanningProblem
        What the planner is asked: from ``departure`` (or the start) to ``approach``
        (or the goal).
    start, goal : Pose
        The real ends.
    departure, approach : Pose or None
        The inserted poses; ``None`` where that end is unchanged.
    approach_mm : float
        The straight stretch length (0 when neither end was moved).
    """

    problem: PlanningProblem
    start: Pose
    goal: Pose
    departure: Pose | None
    approach: Pose | None
    approach_mm: float

    def full_path(
        self, positions_mm: FloatArray, rotations: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The planner's waypoints with the straight departure and approach added."""
        pos = [np.asarray(positions_mm, dtype=float).reshape(-1, 3)]
        rot = [np.asarray(rotations, dtype=float).reshape(-1, 3, 3)]
        if self.departure is not None:
            pos.insert(0, self.start.position_mm[None])
            rot.insert(0, self.start.rotation[None])
        if self.approach is not None:
            pos.append(self.goal.position_mm[None])
            rot.append(self.goal.rotation[None])
        return np.concatenate(pos), np.concatenate(rot)


def docking_approach(problem: PlanningProblem, approach_mm: float) -> DockingApproach:
    """Leave the start and dock at the goal by a pure translation along the fragment's axis.

    A reduction starts and ends against the bone (clinically: pull out to length,
    correct, then dock). A path that still turns in the last millimetres before
    contact leaves the certificate no room between its samples, and a planner
    asked to reach a goal in contact must hit a narrow passage. So the planner is
    asked to reach the pose ``approach_mm`` back along the goal's platform ``z``
    axis (base frame; the fragment's axis) with the goal's rotation, and the path
    ends with the straight move onto the goal; the same at the start. An end is
    moved only when its straight stretch passes the planner's motion validator in
    ``problem``'s scene (pass the buffered one); without a bone nothing changes.

    Parameters
    ----------
    problem : PlanningProblem
    approach_mm : float >= 0
    """
    unchanged = DockingApproach(problem, problem.start, problem.goal, None, None, 0.0)
    if problem.scene.bone is None or approach_mm <= 0.0:
        return unchanged
    mv = make_validators(problem.scene)

    def back(pose: Pose) -> Pose | None:
        moved = Pose(pose.position_mm - approach_mm * pose.rotation[:, 2], pose.rotation)
        return moved if mv.check_motion(moved, pose) else None

    departure, approach = back(problem.start), back(problem.goal)
    if departure is None and approach is None:
        return unchanged
    moved = dataclasses.replace(
        problem,
        start=problem.start if departure is None else departure,
        goal=problem.goal if approach is None else approach,
    )
    return DockingApproach(moved, problem.start, problem.goal, departure, approach, approach_mm)


# --------------------------------------------------------------------------------------
# the pipeline
# --------------------------------------------------------------------------------------


class _Progress:
    """Throttled, non-decreasing progress reports."""

    def __init__(self, callback: Callable[[float], None] | None) -> None:
        self.callback = callback
        self.last_t = -math.inf
        self.last = 0.0

    def __call__(self, fraction: float, force: bool = False) -> None:
        if self.callback is None:
            return
        f = min(1.0, max(self.last, float(fraction)))
        now = time.monotonic()
        if force or f >= 1.0 or now - self.last_t >= PROGRESS_INTERVAL_S:
            self.last_t, self.last = now, f
            self.callback(f)


@dataclass(frozen=True)
class _AttemptOutput:
    attempt: Attempt
    plan: PlanResult
    motion: MotionOutcome | None
    motion_error: str | None
    settings: PipelineSettings
    stopped: bool


def _planner_config(settings: PipelineSettings, time_limit_s: float) -> Any:
    cfg = get_planner(settings.planner).config
    common = dataclasses.replace(cfg.common, time_limit_s=time_limit_s)
    return dataclasses.replace(cfg, common=common)


def _plan_key(
    settings: PipelineSettings, motion: MotionSettings | None, seed: int, dock_mm: float
) -> tuple[Any, ...]:
    buffer_mm = motion.buffer_mm if motion is not None else 0.0
    return (
        settings.planner,
        settings.orientation,
        settings.postprocess,
        settings.contact,
        seed,
        buffer_mm,
        dock_mm,
    )


CONTACT_CHOICE_GAIN = 1e-3
"""The auto contact optimisation (:attr:`PipelineSettings.contact` ``None``) is left out only
when the path without it has an execution measure smaller by more than this fraction (a
tie keeps it: on ``docking_6dof_case`` both paths measure 27.77 mm)."""


def execution_measure_mm(positions_mm: FloatArray, rotations: FloatArray, rho_mm: float) -> float:
    """``sum_k |dp_k| + rho_mm * dtheta_k`` over a path's motions (mm): the path length of
    a body point ``rho_mm`` from the reference point, bounded above, to first order.

    What executing a path costs: a fixator's day count is its farthest fragment point's
    travel at the correction rate (``rho`` = :func:`planning.fixator.fragment_radius_mm`),
    a robot's duration its rods' travel at their velocity limit, which the platform
    joints' travel bounds (``rho`` = the joints' largest radius). The planners' metric
    weighs a radian as the fragment's radius, far less: on ``sixdof_dock`` the contact
    optimisation's path is shorter in it (30.6 against 34.9 mm smoothed) but turns 53 deg
    against 23, and takes 789 fixator days against 384 (65-72 s of robot motion against
    35-44 s)."""
    p = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
    r = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    if p.shape[0] < 2:
        return 0.0
    turn = rotation_angle_rad(r[:-1], r[1:])
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)) + rho_mm * np.sum(turn))


def execution_radius_mm(problem: PlanningProblem, motion: MotionSettings) -> float:
    """The ``rho`` of :func:`execution_measure_mm` for this motion: the farthest fragment
    point for a fixator prescription, the platform joints' radius for a robot motion."""
    from planning.fixator import fragment_radius_mm

    if motion.schedule == "fixator":
        return fragment_radius_mm(problem.scene)
    return float(np.max(np.linalg.norm(problem.scene.geometry.platform_joints_mm, axis=1)))


def _choose_contact(
    problem: PlanningProblem,
    motion: MotionSettings,
    with_contact: PlanResult,
    without: PlanResult,
) -> tuple[PlanResult, str]:
    """The post-processed path (with the contact optimisation, or the local polish only)
    whose execution measure is smaller (by :data:`CONTACT_CHOICE_GAIN`; else with it),
    and a sentence saying which and why."""
    if not without.solved or without.path is None:
        return with_contact, "on (the path without it was not found)"
    assert with_contact.path is not None
    rho = execution_radius_mm(problem, motion)
    on = execution_measure_mm(with_contact.path.positions_mm, with_contact.path.rotations, rho)
    off = execution_measure_mm(without.path.positions_mm, without.path.rotations, rho)
    what = "farthest fragment point" if motion.schedule == "fixator" else "platform joints"
    tail = f" (execution measure, {what} at {rho:.1f} mm: {{}} mm against {{}} mm)"
    if off < on * (1.0 - CONTACT_CHOICE_GAIN):
        return without, "off: the local polish" + tail.format(f"{off:.2f}", f"{on:.2f}")
    return with_contact, "on" + tail.format(f"{on:.2f}", f"{off:.2f}")


def _attempt(
    problem: PlanningProblem,
    settings: PipelineSettings,
    motion: MotionSettings | None,
    seed: int,
    index: int,
    step: RecoveryStep,
    time_limit_s: float,
    stop: Callable[[], bool],
    cached: tuple[int, PlanResult] | None,
    deadline_s: float | None = None,
) -> _AttemptOutput:
    t0 = time.perf_counter()
    contact_choice: str | None = None
    buffer_mm = motion.buffer_mm if motion is not None else 0.0
    dock = docking_approach(inflated_problem(problem, buffer_mm), settings.dock_approach_mm)
    planning_problem = dock.problem
    if cached is not None:
        reused_from: int | None = cached[0]
        result = cached[1]
    else:
        reused_from = None

        def planned(contact: bool) -> PlanResult:
            return plan(
                planning_problem,
                settings.planner,
                seed,
                config=_planner_config(settings, time_limit_s),
                postprocessing=PostprocessConfig(enabled=settings.postprocess, contact=contact),
                orientation=settings.orientation,
            )

        result = planned(settings.contact is not False)
        if (
            settings.contact is None
            and motion is not None
            and settings.orientation == "plan"
            and settings.postprocess
            and result.solved
            and result.path is not None
            and not stop()
        ):
            result, contact_choice = _choose_contact(problem, motion, result, planned(False))
        if dock.approach_mm > 0.0 and result.path is not None and result.solved:
            # the returned path is the one smoothed: the straight stretches included
            result = dataclasses.replace(
                result,
                path=PathSummary.of(
                    *dock.full_path(result.path.positions_mm, result.path.rotations)
                ),
            )
    outcome: MotionOutcome | None = None
    error: str | None = None
    stopped = False
    dock_mm = dock.approach_mm
    if motion is None:
        failed: tuple[str, ...] = () if result.solved else ("planner",)
        reason = result.reason
    elif not result.solved or result.path is None:
        failed = ("planner",)
        error = f"no path was planned ({result.status.value}: {result.reason})"
        if buffer_mm > 0.0 and result.status in (Status.INVALID_START, Status.INVALID_GOAL):
            # the planner's figure is against the grown zones, not the real ones
            error += (
                f" (planned with every keep-out zone grown by this attempt's {buffer_mm:g} mm "
                "execution buffer)"
            )
        reason = error
    elif stop():
        stopped, failed, reason = True, ("stopped",), "stopped before the motion stage"
    else:
        pos, rot = result.path.positions_mm, result.path.rotations
        try:
            outcome = run_motion(
                problem,
                pos,
                rot,
                motion,
                settings.max_samples,
                settings.max_days,
                stop,
                fixator_deadline_s=deadline_s,
            )
        except OutputLimitError:
            raise  # the request's fault, not an outcome
        except PlanningError as err:  # e.g. start == goal: nothing to smooth or time
            error = f"no motion could be made: {err}"
        if error is not None:
            failed, reason = ("motion",), error
        elif outcome is None:
            stopped, failed, reason = True, ("stopped",), "stopped during the motion stage"
        else:
            failed = outcome.failed
            reason = "certified" if not failed else "motion refused: " + ", ".join(failed)
    attempt = Attempt(
        index=index,
        step=step.name,
        seed=seed,
        clearance_buffer_mm=buffer_mm,
        planner=settings.planner,
        planner_time_limit_s=time_limit_s,
        status=result.status,
        certified=not failed,
        failed=failed,
        reason=reason,
        time_s=time.perf_counter() - t0,
        dock_approach_mm=dock_mm,
        plan_reused_from=reused_from,
        orientation=settings.orientation,
        contact_choice=contact_choice,
    )
    return _AttemptOutput(attempt, result, outcome, error, settings, stopped)


def _recoverable(out: _AttemptOutput) -> bool:
    if out.stopped or out.attempt.certified:
        return False
    if out.plan.status in (Status.INVALID_START, Status.INVALID_GOAL):
        return out.attempt.index > 0  # a larger buffer may close a start; later steps may not
    return set(out.attempt.failed) <= RECOVERABLE


def run_pipeline(
    problem: PlanningProblem,
    settings: PipelineSettings,
    seed: int,
    *,
    progress: Callable[[float], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PipelineResult:
    """Plan, and with ``settings.motion`` smooth, time, certify and schedule, recovering.

    Parameters
    ----------
    problem : PlanningProblem
        The real problem (build it with :func:`planning.scene.docking_problem` when the
        fragment docks onto a bone).
    settings : PipelineSettings
    seed : int >= 0
        The requested seed (attempt 0); recovery derives others from it.
    progress : callable, optional
        ``progress(fraction)``, fraction in [0, 1], throttled and non-decreasing.
    should_stop : callable, optional
        Polled between stages and attempts; when true, the verdict is ``stopped``.

    Returns
    -------
    PipelineResult

    Raises
    ------
    InvalidInputError
        Bad settings or seed, or outputs that would exceed the stated limits.
    """
    if not (isinstance(seed, int | np.integer) and 0 <= int(seed) < 2**63):
        raise InvalidInputError(f"seed = {seed!r} must be an integer in [0, 2^63)")
    seed = int(seed)
    t0 = time.perf_counter()
    report = _Progress(progress)
    stop = should_stop or (lambda: False)
    check_output_bounds(problem, settings)
    report(0.0, force=True)

    steps: list[RecoveryStep] = [RecoveryStep("requested")]
    if settings.motion is not None:
        steps += list(settings.recovery)
    outputs: list[_AttemptOutput] = []
    plans: dict[tuple[Any, ...], tuple[int, PlanResult]] = {}
    tried: set[tuple[Any, ...]] = set()
    has_bone = problem.scene.bone is not None
    stopped_reason = ""
    exhausted = False
    for k, step in enumerate(steps):
        if stop():
            stopped_reason = f"stopped (deadline or abort) before attempt {len(outputs)}"
            break
        last_failed = set(outputs[-1].attempt.failed) if outputs else set()
        if step.for_failures and not last_failed & set(step.for_failures):
            continue  # this step answers another kind of refusal
        s, m = apply_step(settings, step)
        attempt_seed = derived_seed(seed, step.seed_index)
        key = _plan_key(s, m, attempt_seed, s.dock_approach_mm if has_bone else 0.0)
        full_key = (*key, m)
        if full_key in tried:
            continue  # the same attempt again: nothing new to learn
        tried.add(full_key)
        left = settings.time_budget_s - (time.perf_counter() - t0)
        if left < MIN_ATTEMPT_TIME_S and outputs:
            exhausted = True
            break
        default_limit = float(get_planner(s.planner).config.common.time_limit_s)
        limit = s.planner_time_limit_s if s.planner_time_limit_s is not None else default_limit
        limit = max(MIN_ATTEMPT_TIME_S, min(limit, left))
        cached = plans.get(key)
        if cached is not None and cached[1].status is Status.TIMEOUT:
            cached = None  # a timed-out plan may do better with the time it gets now
        out = _attempt(
            problem,
            s,
            m,
            attempt_seed,
            len(outputs),
            step,
            limit,
            stop,
            cached,
            deadline_s=t0 + settings.time_budget_s,
        )
        if cached is None:
            plans[key] = (len(outputs), out.plan)
        outputs.append(out)
        report((k + 1) / len(steps))
        if out.stopped:
            stopped_reason = f"stopped (deadline or abort) during attempt {out.attempt.index}"
            break
        if not _recoverable(out):
            break

    attempts = tuple(o.attempt for o in outputs)
    chosen = next((o for o in outputs if o.attempt.certified), outputs[0] if outputs else None)
    if chosen is None:
        verdict, reason = Verdict.STOPPED, stopped_reason
    elif chosen.attempt.certified:
        verdict = Verdict.CERTIFIED if settings.motion is not None else Verdict.PLANNED
        reason = (
            chosen.attempt.reason
            if chosen.attempt.index == 0
            else f"certified after recovery (attempt {chosen.attempt.index}: "
            f"{chosen.attempt.step}, seed {chosen.attempt.seed}, buffer "
            f"{chosen.attempt.clearance_buffer_mm:g} mm)"
        )
    elif stopped_reason:
        verdict, reason = Verdict.STOPPED, stopped_reason
    elif settings.motion is None:
        verdict, reason = Verdict.NO_PATH, f"{chosen.plan.status.value}: {chosen.plan.reason}"
    else:
        verdict = Verdict.NOT_CERTIFIED
        last = outputs[-1].attempt
        if exhausted:
            tail = f"time budget of {settings.time_budget_s:g} s exhausted"
        elif len(steps) == 1:
            tail = "recovery off"
        elif _recoverable(outputs[-1]):
            tail = "recovery ladder exhausted"
        else:
            tail = "not recoverable by re-planning"
        reason = (
            f"{outputs[0].attempt.reason}; {len(outputs)} attempt(s), {tail} "
            f"(last: {last.step}: {last.reason})"
        )
    report(1.0, force=True)
    return PipelineResult(
        plan=None if chosen is None else chosen.plan,
        motion=None if chosen is None else chosen.motion,
        motion_error=None if chosen is None else chosen.motion_error,
        settings=settings if chosen is None else chosen.settings,
        seed=seed if chosen is None else chosen.attempt.seed,
        requested_seed=seed,
        buffer_mm=0.0 if chosen is None else chosen.attempt.clearance_buffer_mm,
        attempts=attempts,
        verdict=verdict,
        reason=reason,
        time_s=time.perf_counter() - t0,
    )
