"""The one options model of a plan: the source of the CLI flags and the REST body.

Every option of ``hexaplan plan`` is declared here once, with its unit in its
name, its default and its bounds. ``hexaplan plan`` derives its flags from the
fields (``v_max_mm_s`` -> ``--v-max-mm-s``), ``POST /api/v1/cases/{id}/plans``
takes the same model as its body, and services take the model, never argparse.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt

if TYPE_CHECKING:
    from app.services.motion import MotionOptions
    from planning.planners import PostprocessConfig

# The defaults of the core, spelled out so that this model (and ``hexaplan --help``)
# loads without numpy/scipy; tests/app/test_cli_options.py asserts each equals
# the core's constant named beside it.
DEFAULT_V_MAX_MM_S = 2.0  # planning.trajectory.DEFAULT_V_MAX_MM_S
DEFAULT_A_MAX_MM_S2 = 1.0  # planning.trajectory.DEFAULT_A_MAX_MM_S2
DEFAULT_SAMPLE_RATE_HZ = 10.0  # planning.schedule.DEFAULT_SAMPLE_RATE_HZ
DEFAULT_RATE_MM_PER_DAY = 1.0  # planning.schedule.DEFAULT_RATE_MM_PER_DAY
DEFAULT_ADJUSTMENTS_PER_DAY = 1  # planning.schedule.DEFAULT_ADJUSTMENTS_PER_DAY
DEFAULT_GRADUATION_MM = 0.5  # planning.schedule.DEFAULT_GRADUATION_MM
DEFAULT_FK_TOLERANCE_MM = 0.1  # planning.certify.DEFAULT_FK_TOLERANCE_MM
DEFAULT_FK_TOLERANCE_DEG = 0.1  # planning.certify.DEFAULT_FK_TOLERANCE_DEG
DEFAULT_CONDITION_NUMBER_MAX = 10.0  # planning.certify.DEFAULT_CONDITION_NUMBER_MAX
DEFAULT_FIT: Literal["piecewise"] = "piecewise"  # planning.trajectory.FitKind.PIECEWISE.value

PlannerName = Literal["rrt-star", "improved-rrt-star", "prm", "lazy-prm", "rrt-connect", "lazy-rrt"]
"""Spelled out for the OpenAPI schema; a test keeps it equal to the planner registry."""

SEED_MAX = 2**63 - 1
MAX_TRAJECTORY_SAMPLES = 200_000
"""Most samples of a timed trajectory / robot schedule a plan may produce (duration x rate)."""
MAX_FIXATOR_DAYS = 3650
"""Longest fixator prescription a plan may produce, days (ten years)."""


GRADUATION_USE_MARGIN = 0.01
"""A graduation is refused before planning only when its first-order share of a day exceeds
1 by more than this (the schedule's exact figure differs from it by second-order terms,
~1e-3 for a one-graduation move)."""


def _num(default: float, lo: float, hi: float, lo_open: bool, help_: str) -> Any:
    """A bounded, finite float field (``(lo, hi]`` or ``[lo, hi]``)."""
    if lo_open:
        return Field(default, gt=lo, le=hi, allow_inf_nan=False, description=help_)
    return Field(default, ge=lo, le=hi, allow_inf_nan=False, description=help_)


class PlanOptions(BaseModel):
    """What a plan request asks for; names, units, defaults and bounds in one place."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    planner: PlannerName = Field("improved-rrt-star", description="planner name")
    seed: Annotated[StrictInt, Field(ge=0, le=SEED_MAX)] = Field(
        0, description="random seed (same seed, same result); stored with the plan"
    )
    raw: StrictBool = Field(False, description="skip the post-processing (raw planner path)")
    contact_optimisation: StrictBool | None = Field(
        None,
        description="orientation 'plan' with a docked goal: move the whole path at once to "
        "the shortest one in the configuration metric (1 rad weighs as the fragment radius, "
        "so it may add rotation: on sixdof_dock the fragment leans 10 deg further, 53 deg of "
        "rotation in all against 23); false: the local 6-DOF polish only, the rotation near "
        "the start-goal turn; unset (auto): with smooth or a schedule, the one that executes "
        "faster (the travel of the farthest fragment point for a fixator, of the platform "
        "joints for a robot: sixdof_dock's fixator prescription 384 days against 789), "
        "without, on",
    )
    edges: StrictBool = Field(False, description="include the tree/roadmap edges")
    orientation: Literal["interpolate", "plan"] = Field(
        "interpolate",
        description="'plan': plan position and rotation (6-DOF); 'interpolate': plan the "
        "position, rotation slerped by progress along the start-goal axis (the paper's mode)",
    )
    smooth: StrictBool = Field(
        False,
        description="smooth the path (cubic B-spline, repaired until valid), fit the timed rod "
        "trajectory and certify it",
    )
    schedule: Literal["robot", "fixator"] | None = Field(
        None,
        description="add a robot time series or a fixator day-by-day prescription (implies smooth)",
    )
    fit: Literal["piecewise", "single"] = Field(
        DEFAULT_FIT,
        description="rod-length fit: piecewise 7th-degree C3 spline or the paper's single "
        "7th-degree polynomial",
    )
    v_max_mm_s: float = _num(DEFAULT_V_MAX_MM_S, 0.0, 1000.0, True, "rod velocity limit, mm/s")
    a_max_mm_s2: float = _num(
        DEFAULT_A_MAX_MM_S2, 0.0, 1000.0, True, "rod acceleration limit, mm/s^2"
    )
    sample_rate_hz: float = _num(
        DEFAULT_SAMPLE_RATE_HZ, 0.0, 1000.0, True, "robot schedule / trajectory sample rate, Hz"
    )
    rate_mm_per_day: float = _num(
        DEFAULT_RATE_MM_PER_DAY, 0.0, 10.0, True, "fixator correction rate, mm/day"
    )
    adjustments_per_day: Annotated[StrictInt, Field(ge=1, le=4)] = Field(
        DEFAULT_ADJUSTMENTS_PER_DAY,
        description="fixator adjustment sessions a day (struts turned one at a time each session)",
    )
    graduation_mm: float = _num(
        DEFAULT_GRADUATION_MM, 0.0, 5.0, False, "fixator strut scale step, mm; 0 = no rounding"
    )
    fk_tolerance_mm: float = _num(
        DEFAULT_FK_TOLERANCE_MM,
        0.0,
        10.0,
        True,
        "certificate: largest deviation of the actual (FK) motion from the smoothed path, mm",
    )
    fk_tolerance_deg: float = _num(
        DEFAULT_FK_TOLERANCE_DEG,
        0.0,
        10.0,
        True,
        "certificate: largest rotation deviation of the actual (FK) motion, deg",
    )
    condition_number_max: float = _num(
        DEFAULT_CONDITION_NUMBER_MAX,
        1.0,
        1e6,
        False,
        "certificate: largest Jacobian condition number (distance from a singularity)",
    )
    clearance_buffer_mm: float | None = Field(
        None,
        ge=0.0,
        le=10.0,
        allow_inf_nan=False,
        description="extra clearance kept while planning and smoothing, on top of the case's "
        "safety margins (default: one strut graduation for a fixator schedule, else the FK "
        "tolerance); the certificate and the schedule check the real keep-out zones",
    )

    @property
    def motion_requested(self) -> bool:
        """Smoothing, trajectory and certificate are part of the result."""
        return self.smooth or self.schedule is not None

    def motion_options(self) -> MotionOptions | None:
        """The motion stage's options, ``None`` when no motion was asked for."""
        if not self.motion_requested:
            return None
        from app.services.motion import MotionOptions
        from planning.trajectory import FitKind

        return MotionOptions(
            schedule=self.schedule,
            fit=FitKind(self.fit),
            v_max_mm_s=self.v_max_mm_s,
            a_max_mm_s2=self.a_max_mm_s2,
            sample_rate_hz=self.sample_rate_hz,
            rate_mm_per_day=self.rate_mm_per_day,
            adjustments_per_day=self.adjustments_per_day,
            graduation_mm=self.graduation_mm,
            fk_tolerance_mm=self.fk_tolerance_mm,
            fk_tolerance_deg=self.fk_tolerance_deg,
            condition_number_max=self.condition_number_max,
            clearance_buffer_mm=self.clearance_buffer_mm,
        )

    def postprocessing(self) -> PostprocessConfig:
        from planning.planners import PostprocessConfig

        return PostprocessConfig(
            enabled=not self.raw, contact=self.contact_optimisation is not False
        )

    def size_problems(self, case: Any) -> list[dict[str, Any]]:
        """Requests that cannot end well, known before planning (empty list: none).

        From the case's start and goal alone, lower bounds of what the motion
        will produce: each rod must change by at least ``|L_goal - L_start|``,
        which under ``v_max_mm_s`` / ``a_max_mm_s2`` (at rest at both ends) takes
        at least ``d/v + v/a`` (or ``2 sqrt(d/a)``) seconds, i.e. that many
        seconds times ``sample_rate_hz`` samples; the fragment reference point
        must travel at least ``|p_goal - p_start|``, i.e. that distance over
        ``rate_mm_per_day`` days. A bound over :data:`MAX_TRAJECTORY_SAMPLES`
        or :data:`MAX_FIXATOR_DAYS` is refused (the true figure is larger
        still). Also refused: a start or goal whose Jacobian condition number
        already exceeds ``condition_number_max`` (the certificate cannot pass).
        And refused: a start or goal that is valid but lies inside the
        execution buffer (:attr:`MotionOptions.buffer_mm`), which the motion is
        planned with, so the planner could only answer ``invalid_start``.
        Each problem names the field, its value and the limit; the CLI shows
        the field as its flag, the REST API as the body key.

        Parameters
        ----------
        case : app.schemas.case.CaseSpec
        """
        if not self.motion_requested:
            return []
        days = self._fixator_days_problems(case)
        return (
            self._condition_problems(case)
            + self._buffer_problems(case)
            + self._duration_problems(case)
            + days
            # one problem per cause: a rate too slow for the days limit is too slow for a
            # graduation as well
            + ([] if days else self._fixator_graduation_problems(case))
        )

    def _condition_problems(self, case: Any) -> list[dict[str, Any]]:
        """Start or goal already above ``condition_number_max``."""
        import numpy as np

        from planning.robot import condition_number

        geometry = case.robot.to_geometry()
        out = []
        for where in ("start", "goal"):
            pose = getattr(case, where).to_pose()
            cond = float(condition_number(geometry, pose.position_mm, pose.rotation)[0])
            if not cond <= self.condition_number_max:
                out.append(
                    {
                        "field": "condition_number_max",
                        "message": f"the {where} pose has Jacobian condition number {cond:.4g}, "
                        f"above condition_number_max = {self.condition_number_max:g}: no motion "
                        "from it can be certified",
                        "value": self.condition_number_max,
                        "limit": round(cond, 6) if np.isfinite(cond) else None,
                    }
                )
        return out

    def min_duration_s(self, case: Any) -> tuple[float, int, float]:
        """A lower bound of the timed motion's duration, s; the rod behind it (0-based) and
        its length change, mm.

        Any motion from start to goal changes rod ``i`` by at least
        ``d = |L_i(goal) - L_i(start)|``; from rest to rest under ``|v| <= v_max``
        and ``|a| <= a_max`` that takes at least ``d/v + v/a`` (trapezoid) or
        ``2 sqrt(d/a)`` (triangle, when ``v_max`` is never reached).
        """
        import numpy as np

        from planning.robot import rod_lengths_mm

        start, goal = case.start.to_pose(), case.goal.to_pose()
        lengths = rod_lengths_mm(
            case.robot.to_geometry(),
            np.stack([start.position_mm, goal.position_mm]),
            np.stack([start.rotation, goal.rotation]),
        )
        change = np.abs(lengths[1] - lengths[0])
        rod = int(np.argmax(change))
        d, v, a = float(change[rod]), self.v_max_mm_s, self.a_max_mm_s2
        t_s = d / v + v / a if d >= v * v / a else 2.0 * float(np.sqrt(d / a))
        return t_s, rod, d

    def _duration_problems(self, case: Any) -> list[dict[str, Any]]:
        """Trajectory samples (duration x rate) over the limit, from the largest rod change."""
        import numpy as np

        t_s, rod, d = self.min_duration_s(case)
        v, a = self.v_max_mm_s, self.a_max_mm_s2
        samples = t_s * self.sample_rate_hz
        if samples <= MAX_TRAJECTORY_SAMPLES:
            return []
        field = "v_max_mm_s" if d / v >= 2.0 * np.sqrt(d / a) else "a_max_mm_s2"
        return [
            {
                "field": field,
                "message": f"{field} = {getattr(self, field):g}: rod {rod + 1} must change by "
                f"{d:.2f} mm, so with v_max_mm_s = {v:g}, a_max_mm_s2 = {a:g} the motion "
                f"lasts at least {t_s:.4g} s, which at sample_rate_hz = "
                f"{self.sample_rate_hz:g} is at least {samples:.4g} samples, over the limit "
                f"of {MAX_TRAJECTORY_SAMPLES}",
                "value": getattr(self, field),
                "limit": MAX_TRAJECTORY_SAMPLES,
            }
        ]

    def _fixator_days_problems(self, case: Any) -> list[dict[str, Any]]:
        """Fixator days (straight-line travel / rate) over the limit."""
        if self.schedule != "fixator":
            return []
        import numpy as np

        delta = np.subtract(case.goal.position_mm, case.start.position_mm)
        dist = float(np.linalg.norm(delta))
        days = dist / self.rate_mm_per_day
        if days <= MAX_FIXATOR_DAYS:
            return []
        return [
            {
                "field": "rate_mm_per_day",
                "message": f"rate_mm_per_day = {self.rate_mm_per_day:g}: the fragment "
                f"must travel at least {dist:.2f} mm, which takes at least {days:.4g} "
                f"days, over the limit of {MAX_FIXATOR_DAYS} days (rate at least "
                f"{dist / MAX_FIXATOR_DAYS:.4g} mm/day)",
                "value": self.rate_mm_per_day,
                "limit": MAX_FIXATOR_DAYS,
            }
        ]

    def _fixator_graduation_problems(self, case: Any) -> list[dict[str, Any]]:
        """One graduation of every strut alone is more than a day's allowance at the start
        or at the goal: no session can move there (after the first, a session turns whole
        graduations; the last ones end at the goal), so no path can help."""
        motion = self.motion_options()
        if self.schedule != "fixator" or motion is None or self.graduation_mm <= 0.0:
            return []
        import numpy as np

        from app.services.cases import problem_from_case
        from planning.schedule import graduation_day_use

        problem = problem_from_case(case)
        fixator = motion.fixator_settings()
        for where in ("start", "goal"):
            use = graduation_day_use(
                problem.scene, getattr(problem, where), fixator, start=problem.start
            )
            if np.all(use.use > 1.0 + GRADUATION_USE_MARGIN):
                break
        else:
            return []
        i = int(np.argmin(use.use))
        finest = float(use.graduation_mm[i] / use.use[i])
        return [
            {
                "field": "graduation_mm",
                "message": f"graduation_mm = {self.graduation_mm:g}: at the {where}, one "
                f"graduation of any strut alone takes more than a day of "
                f"{use.limit[i]} (the least, strut {i + 1}: {use.use[i]:.3g} days at "
                f"rate_mm_per_day = {self.rate_mm_per_day:g}), so no day's session can turn "
                f"one; a graduation of at most {finest:.3g} mm or a higher rate would",
                "value": self.graduation_mm,
                "limit": round(finest, 6),
            }
        ]

    def _buffer_problems(self, case: Any) -> list[dict[str, Any]]:
        """Start or goal inside the execution buffer the motion is planned with."""
        motion = self.motion_options()
        if motion is None or motion.buffer_mm <= 0.0:
            return []
        from app.services.cases import problem_from_case
        from planning.scene import inflated
        from planning.validity import StateValidator

        buffer_mm = motion.buffer_mm
        validator = StateValidator(inflated(problem_from_case(case).scene, buffer_mm))
        out = []
        for where in ("start", "goal"):
            pose = getattr(case, where).to_pose()
            reasons = validator.reasons(pose, f"the {where} pose")
            if reasons:
                out.append(
                    {
                        "field": "clearance_buffer_mm",
                        "message": f"with the execution buffer of {buffer_mm:g} mm (every keep-out "
                        f"zone grown by it for planning) {'; '.join(reasons)}; give a smaller "
                        "clearance_buffer_mm or move the pose",
                        "value": buffer_mm,
                        "limit": None,
                    }
                )
        return out
