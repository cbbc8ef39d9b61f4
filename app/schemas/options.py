"""The one options model of a plan: the source of the CLI flags and the REST body.

Every option of ``hexaplan plan`` is declared here once, with its unit in its
name, its default and its bounds. ``hexaplan plan`` derives its flags from the
fields (``v_max_mm_s`` -> ``--v-max-mm-s``), ``POST /api/v1/cases/{id}/plans``
takes the same model as its body, and services take the model, never argparse.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt

from app.services.motion import MotionOptions
from planning.certify import (
    DEFAULT_CONDITION_NUMBER_MAX,
    DEFAULT_FK_TOLERANCE_DEG,
    DEFAULT_FK_TOLERANCE_MM,
)
from planning.planners import PostprocessConfig
from planning.schedule import (
    DEFAULT_ADJUSTMENTS_PER_DAY,
    DEFAULT_GRADUATION_MM,
    DEFAULT_RATE_MM_PER_DAY,
    DEFAULT_SAMPLE_RATE_HZ,
)
from planning.trajectory import DEFAULT_A_MAX_MM_S2, DEFAULT_V_MAX_MM_S, FitKind

PlannerName = Literal["rrt-star", "improved-rrt-star", "prm", "lazy-prm", "rrt-connect", "lazy-rrt"]
"""Spelled out for the OpenAPI schema; a test keeps it equal to the planner registry."""

SEED_MAX = 2**63 - 1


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
        FitKind.PIECEWISE.value,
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
        return PostprocessConfig(enabled=not self.raw)
