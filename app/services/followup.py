"""Follow-up (residual correction) as the CLI and the REST API see it.

A follow-up turns a finished fixator plan, the day, the six strut readings and the
fragment measured on new radiographs into a new case version (start = the measured
fragment, the mounting correction in ``follow_up``) and the options to re-plan it
with; once planned, the old prescription is continued with the new one. The
numerics are :mod:`planning.residual`; this module only translates and checks.

Nothing here changes the previous plan or its case version.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import ValidationError

from app.schemas.case import (
    CaseSpec,
    CaseValidationError,
    FieldProblem,
    FollowUpRecord,
    validate_case,
)
from app.schemas.followup_api import FollowUpRequest
from app.schemas.options import PlanOptions
from planning.errors import InvalidInputError
from planning.pose import Pose
from planning.residual import (
    FollowUpInputError,
    ResidualCorrection,
    continue_prescription,
    pose_error,
    readings_on_day,
    residual_correction,
)


class FollowUpRefused(Exception):
    """A follow-up that cannot be made: HTTP-like status (409 or 422), error, problems."""

    def __init__(self, status: int, error: str, problems: list[FieldProblem] | None = None):
        super().__init__(error)
        self.status, self.error, self.problems = status, error, problems or []


@dataclass(frozen=True)
class FollowUpDraft:
    """What a follow-up stores and plans: the new case version and the plan options."""

    case: CaseSpec
    options: PlanOptions
    correction: ResidualCorrection
    record: FollowUpRecord


def measured_fragment_pose(request: FollowUpRequest) -> Pose:
    """The fragment's measured pose from the follow-up entry (the one conversion seam).

    Today the entry is a pose in the case's terms. The residual deformity in clinical
    parameters (the deformity remaining on the follow-up radiographs) is to be converted
    here, and only here, once ``planning.deformity`` is merged: ``A =
    poses_from_deformity(residual, mounting, side=..., reference=..., goal=A_goal)[0]``
    with the mounting, side and reference of the case's clinical entry.
    """
    return request.measured_pose.to_pose()


def pose_spec(pose: Pose) -> dict[str, list[float]]:
    """A pose as the case schema writes it (full precision)."""
    return {
        "position_mm": [float(x) for x in pose.position_mm],
        "euler_deg": [float(x) for x in pose.euler_deg],
    }


def previous_prescription(result: dict[str, Any] | None, plan_id: str) -> dict[str, Any]:
    """The usable fixator prescription of a finished plan, else :class:`FollowUpRefused` (409)."""
    if result is None:
        raise FollowUpRefused(409, f"plan {plan_id} is not finished; follow up a finished plan")
    sched = result.get("schedule")
    if not sched or sched.get("kind") != "fixator":
        raise FollowUpRefused(
            409, f"plan {plan_id} has no fixator prescription to follow up (option schedule)"
        )
    if not sched.get("usable") or not sched.get("rows"):
        raise FollowUpRefused(
            409, f"plan {plan_id}'s prescription is not usable: {sched.get('reason')}"
        )
    return dict(sched)


def _expected_pose(schedule: dict[str, Any], day: int, case: CaseSpec) -> Pose:
    """The fragment pose the prescription expected by the end of ``day`` (FK start guess)."""
    rows = [r for r in schedule["rows"] if int(r["day"]) <= day]
    row = rows[-1] if rows else {}
    if "position_mm" in row and "euler_deg" in row:
        return Pose.from_euler_deg(row["position_mm"], row["euler_deg"])
    return case.start.to_pose()


def _options(previous: dict[str, Any], override: dict[str, Any] | None) -> PlanOptions:
    merged = {**previous, **(override or {})}
    try:
        options = PlanOptions.model_validate(merged)
    except ValidationError as err:
        problems = [
            FieldProblem(
                field="options." + ".".join(str(p) for p in e["loc"]),
                message=str(e["msg"]),
                value=e.get("input") if isinstance(e.get("input"), int | float | str) else None,
                limit=None,
            )
            for e in err.errors(include_url=False)
        ]
        raise FollowUpRefused(422, "invalid request", problems) from None
    if options.schedule != "fixator":
        raise FollowUpRefused(
            422,
            "invalid request",
            [
                FieldProblem(
                    field="options.schedule",
                    message="a follow-up continues a fixator prescription: schedule must be "
                    "'fixator'",
                    value=options.schedule,
                    limit="fixator",
                )
            ],
        )
    return options


def _renamed(problem: FieldProblem) -> FieldProblem:
    """A problem of the new case version, named by the follow-up's own fields."""
    field = problem.field
    if field == "start" or field.startswith("start."):
        field = "measured_pose" + field[len("start") :]
    else:
        field = "case." + field
    return problem.model_copy(update={"field": field})


def draft_follow_up(
    case: CaseSpec,
    schedule: dict[str, Any],
    previous_options: dict[str, Any],
    previous_plan_id: str,
    previous_case_version: int,
    request: FollowUpRequest,
) -> FollowUpDraft:
    """Check a follow-up and derive its case version and plan options.

    Parameters
    ----------
    case : CaseSpec
        The case version the previous plan was made from.
    schedule : dict
        The previous plan's prescription (:func:`previous_prescription`), or, when the
        previous plan was itself a follow-up, its continued prescription
        (:func:`continued_prescription`): ``day`` counts from the first mounting.
    previous_options : dict
        Its options (PlanOptions names); the request's ``options`` replace them.

    Raises
    ------
    FollowUpRefused
        422, naming the
        field, the value and the limit: a day beyond the prescription, readings out of
        range or without a forward-kinematics solution, a measured pose the planner
        refuses (``measured_pose...``), a corrected goal out of reach (``case.goal...``),
        bad options.
    """
    options = _options(previous_options, request.options)
    measured = measured_fragment_pose(request)
    m0 = case.follow_up.mounting.to_pose() if case.follow_up is not None else None
    ring = case.robot.to_geometry()
    try:
        expected = readings_on_day(schedule, request.day)
        correction = residual_correction(
            ring,
            request.strut_readings_mm,
            measured,
            case.goal.to_pose(),
            previous_mounting=m0,
            guesses=[_expected_pose(schedule, request.day, case), case.start.to_pose()],
        )
    except FollowUpInputError as err:
        problem = FieldProblem(
            field=err.field, message=err.message, value=err.value, limit=err.limit
        )
        raise FollowUpRefused(422, "invalid request", [problem]) from None
    except InvalidInputError as err:
        problem = FieldProblem(field="case.robot", message=str(err))
        raise FollowUpRefused(422, "invalid request", [problem]) from None
    c = correction
    record = FollowUpRecord.model_validate(
        {
            "previous_plan_id": previous_plan_id,
            "previous_case_version": previous_case_version,
            "day": request.day,
            "strut_readings_mm": [float(x) for x in request.strut_readings_mm],
            "expected_readings_mm": [float(x) for x in expected],
            "measured_pose": request.measured_pose.model_dump(mode="json"),
            "predicted_pose": pose_spec(c.predicted_fragment),
            "mounting": pose_spec(c.mounting),
            "previous_mounting": pose_spec(c.previous_mounting),
            "platform_pose": pose_spec(c.platform_pose),
            "platform_goal": pose_spec(c.platform_goal),
        }
    )
    data = case.model_dump(mode="json")
    data["start"] = request.measured_pose.model_dump(mode="json")
    data["follow_up"] = record.model_dump(mode="json")
    try:
        new_case = validate_case(data)
    except CaseValidationError as err:
        raise FollowUpRefused(
            422,
            "invalid request",
            [_renamed(p) for p in err.problems],
        ) from None
    return FollowUpDraft(case=new_case, options=options, correction=c, record=record)


def correction_json(record: FollowUpRecord) -> dict[str, Any]:
    """The correction as the API and the CLI report it (mm, deg)."""
    measured = record.measured_pose.to_pose()
    predicted = record.predicted_pose.to_pose()
    res_mm, res_deg = pose_error(measured, predicted)
    m = record.mounting.to_pose()
    m0 = record.previous_mounting.to_pose()
    err_mm, err_deg = pose_error(m, m0)
    readings = np.asarray(record.strut_readings_mm, dtype=float)
    expected = np.asarray(record.expected_readings_mm, dtype=float)
    return {
        "strut_readings_mm": readings.tolist(),
        "expected_readings_mm": expected.tolist(),
        "reading_differences_mm": np.round(readings - expected, 6).tolist(),
        "platform_pose": record.platform_pose.model_dump(mode="json"),
        "measured_pose": record.measured_pose.model_dump(mode="json"),
        "predicted_pose": record.predicted_pose.model_dump(mode="json"),
        "residual_mm": res_mm,
        "residual_deg": res_deg,
        "mounting": record.mounting.model_dump(mode="json"),
        "previous_mounting": record.previous_mounting.model_dump(mode="json"),
        "mounting_change_mm": err_mm,
        "mounting_change_deg": err_deg,
        "platform_goal": record.platform_goal.model_dump(mode="json"),
        "model": "P = FK(readings) (ring); A = measured fragment; M = P^-1 A; "
        "P_goal = A_goal M^-1; re-planned from A to A_goal with the platform joints in the "
        "fragment frame (the struts move the ring from P to P_goal)",
    }


def continued_prescription(
    previous_schedule: dict[str, Any], new_result: dict[str, Any] | None, record: FollowUpRecord
) -> tuple[dict[str, Any] | None, str]:
    """The continued prescription once the re-plan's is usable, else ``None`` and why."""
    if new_result is None:
        return None, "the re-plan is not finished"
    sched = new_result.get("schedule")
    if not sched or not sched.get("usable"):
        why = (sched or {}).get("reason") or new_result.get("verdict_reason") or "no schedule"
        return None, f"the re-plan has no usable prescription: {why}"
    out = continue_prescription(previous_schedule, sched, record.day, record.strut_readings_mm)
    for key in (
        "graduation_mm",
        "rate_mm_per_day",
        "adjustments_per_day",
        "final_position_error_mm",
        "final_rotation_error_deg",
    ):
        out[key] = sched.get(key)
    out["usable"] = True
    return out, "usable"


def prescription_csv(prescription: dict[str, Any]) -> str:
    """The continued prescription as CSV: one row per session, day 0 and history included.

    Columns ``day, session, order, phase, prescription_day, strut1_mm .. strut6_mm``.
    """
    header = ["day", "session", "order", "phase", "prescription_day"]
    header += [f"strut{i}_mm" for i in range(1, 7)]
    lines = [",".join(header)]
    for row in prescription["rows"]:
        cells = [
            str(row["day"]),
            str(row.get("session", 0)),
            str(row.get("order", "")),
            str(row["phase"]),
            str(row.get("prescription_day", "")),
            *[f"{float(x):.4f}" for x in row["readings_mm"]],
        ]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"
