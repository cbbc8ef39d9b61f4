"""Plan, smoothing and benchmark job bodies.

``PlanPublic`` carries the job fields and, once ``job.state`` is ``done``, the keys
of ``hexaplan plan --json`` at the top level (``status``, ``certificate``,
``trajectory``, ``schedule``, ...): a client reads a plan the same way from the
CLI and the API.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    create_model,
    field_validator,
)

from app.schemas.api_common import JobState
from app.schemas.options import PlannerName, PlanOptions

MOTION_FIELDS = (
    "schedule",
    "fit",
    "v_max_mm_s",
    "a_max_mm_s2",
    "sample_rate_hz",
    "rate_mm_per_day",
    "adjustments_per_day",
    "graduation_mm",
    "fk_tolerance_mm",
    "fk_tolerance_deg",
    "condition_number_max",
    "clearance_buffer_mm",
)

SmoothingRequest: type[BaseModel] = create_model(
    "SmoothingRequest",
    __config__=ConfigDict(extra="forbid", strict=True, frozen=True),
    __doc__="The motion options of a plan (same names, defaults and bounds as PlanOptions).",
    **{  # type: ignore[call-overload]
        name: (PlanOptions.model_fields[name].annotation, PlanOptions.model_fields[name])
        for name in MOTION_FIELDS
    },
)


class JobAccepted(BaseModel):
    id: str
    url: str
    job: JobState


class PlanPublic(BaseModel):
    """A plan job (or a derived smoothing record); the plan keys join once done."""

    model_config = ConfigDict(extra="allow")

    id: str
    url: str
    kind: Literal["plan", "smoothing"]
    case_id: str
    case_version: int
    derived_from: str | None = Field(description="the plan a smoothing record re-smoothed")
    options: dict[str, Any] = Field(description="every option, as stored (PlanOptions)")
    seed: int | None
    software_version: str
    job: JobState
    ok: bool | None = Field(description="done, and usable (exact path; certified motion)")
    # the main keys of `hexaplan plan --json`, present once job.state is done (absent before;
    # every other key of the plan JSON joins them, e.g. waypoints, path_length_mm, iterations)
    status: str | None = Field(
        None, description="once done: the planner's status (exact, approximate, stopped, ...)"
    )
    verdict: str | None = Field(
        None, description="once done: the pipeline's verdict (certified, refused, stopped, ...)"
    )
    verdict_reason: str | None = Field(None, description="once done: why, in one line")
    attempts: list[dict[str, Any]] | None = Field(
        None, description="once done: every pipeline attempt (step, seed, buffer, outcome)"
    )
    requested_seed: int | None = Field(None, description="once done: the seed asked for")
    certificate: dict[str, Any] | None = Field(
        None, description="once done, with a motion: the certificate (passed, failed, reason)"
    )
    trajectory: dict[str, Any] | None = Field(
        None, description="once done, with a motion: the timed rod trajectory"
    )
    schedule: dict[str, Any] | None = Field(
        None,
        description="once done, with option schedule: the robot time series (t_s, rod lengths, "
        "velocities, accelerations) or the fixator prescription (rows with day, session, order, "
        "readings_mm, ...); also GET /plans/{id}/schedule",
    )


class PlanList(BaseModel):
    count: int
    items: list[PlanPublic]


class BenchmarkRequest(BaseModel):
    """A benchmark of one case: every planner ``repetitions`` times, seeds ``seed0...``."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    planners: list[PlannerName] | None = Field(
        None, min_length=1, max_length=6, description="default: every planner"
    )
    repetitions: StrictInt = Field(10, ge=1, le=10_000)
    seed0: StrictInt = Field(0, ge=0, le=2**62)
    raw: StrictBool = Field(False, description="skip the post-processing")

    @field_validator("planners")
    @classmethod
    def _distinct(cls, v: list[str] | None) -> list[str] | None:
        # ["prm", "prm"] ran every seed twice and printed two identical rows
        if v is not None and len(set(v)) != len(v):
            raise ValueError(f"planners must be distinct, got {v}")
        return v


class BenchmarkPublic(BaseModel):
    id: str
    url: str
    case_id: str
    case_version: int
    options: dict[str, Any]
    software_version: str
    job: JobState
    tables: dict[str, Any] | None = Field(
        description="once done: rows (the paper's Tables 1-2), runs, csv"
    )
