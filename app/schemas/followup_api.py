"""Follow-up (residual correction) bodies: ``POST /plans/{id}/follow-ups`` and its answer.

At a follow-up the clinician enters the day of the prescription, the six strut
readings and the fragment's pose measured on new radiographs (in the case's pose
terms, like its ``start``). The service computes the frame's actual pose, the
mounting error and the corrected goal (:mod:`planning.residual`), stores a new case
version and plans it as a job.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt

from app.schemas.api_common import JobState
from app.schemas.case import COORD_LIMIT_MM, PoseSpec

Reading = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=COORD_LIMIT_MM)]


class FollowUpRequest(BaseModel):
    """What the clinician enters at a follow-up.

    The measurement is a fragment pose today (``measured_pose``); clinical deformity
    parameters will be accepted beside it and converted in one place
    (:func:`app.services.followup.measured_fragment_pose`).
    """

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    day: StrictInt = Field(
        ge=0,
        le=36500,
        description="treatment day of the follow-up, counted from the first mounting, after "
        "that day's sessions (0 = as mounted); within the previous prescription (for a "
        "follow-up of a follow-up: from that follow-up's day to the continued last day)",
    )
    strut_readings_mm: Annotated[list[Reading], Field(min_length=6, max_length=6)] = Field(
        description="the six strut readings as read on the struts, strut 1 to 6, mm"
    )
    measured_pose: PoseSpec = Field(
        description="the moving fragment's pose on the follow-up radiographs, relative to the "
        "reference, in the case's pose terms (position of the reference point, mm; ZYX deg)"
    )
    options: dict[str, Any] | None = Field(
        None,
        description="plan options (PlanOptions names) replacing the previous plan's; default: "
        "the previous plan's options (a fixator schedule)",
    )


class FollowUpAccepted(BaseModel):
    id: str = Field(description="the follow-up's id (also the id of its plan)")
    url: str
    plan_url: str
    case_version: int
    job: JobState


class FollowUpPublic(BaseModel):
    """A follow-up: its correction, and once planned the continued prescription."""

    model_config = ConfigDict(extra="allow")

    id: str
    url: str
    kind: Literal["follow-up"] = "follow-up"
    plan_url: str = Field(description="the re-plan (GET /plans/{id}: every plan key)")
    case_id: str
    case_version: int = Field(description="the new case version the follow-up stored")
    previous_plan: dict[str, Any] = Field(description="id, url and case_version of the old plan")
    day: int
    job: JobState
    ok: bool | None
    verdict: str | None = None
    verdict_reason: str | None = None
    correction: dict[str, Any] = Field(
        description="readings, expected readings, the ring's pose P = FK(readings), the "
        "measured and predicted fragment, the residual, the mounting M = P^-1 A, the ring's "
        "corrected goal A_goal M^-1 and its strut lengths"
    )
    prescription: dict[str, Any] | None = Field(
        None,
        description="once done and usable: the old rows up to the follow-up day (history), "
        "the follow-up row, then the new rows numbered on from the follow-up day",
    )


class FollowUpList(BaseModel):
    count: int
    items: list[FollowUpPublic]
