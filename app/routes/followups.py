"""Follow-ups (residual correction): a new case version and a plan job, and the continued
prescription.

``POST /plans/{id}/follow-ups`` checks the entry, stores the new case version (the old
one and the old plan stay as they are) and queues its plan; ``GET /follow-ups/{id}``
answers the correction and, once the plan is done, the continued prescription.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Depends, FastAPI, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, PlainTextResponse, Response
from sqlalchemy.exc import IntegrityError

from app import repositories as repo
from app.deps import DispatcherDep, SessionDep, SettingsDep, require_token
from app.errors import ApiError
from app.models import Job
from app.routes.cases import live_case
from app.routes.plans import _store_job, enqueue, get_plan
from app.schemas.api_common import error_responses
from app.schemas.case import CaseSpec, FollowUpRecord
from app.schemas.followup_api import (
    FollowUpAccepted,
    FollowUpList,
    FollowUpPublic,
    FollowUpRequest,
)
from app.services.followup import (
    FollowUpRefused,
    continued_prescription,
    correction_json,
    draft_follow_up,
    prescription_csv,
    previous_prescription,
)
from app.services.records import API, job_state, job_url

router = APIRouter(tags=["follow-ups"])

EXAMPLE = {
    "day": 100,
    "strut_readings_mm": [639.5, 671.0, 672.0, 702.5, 691.5, 670.0],
    "measured_pose": {"position_mm": [14.347, 7.0, 579.143], "euler_deg": [7.615, 8.057, 6.181]},
}


def _url(job: Job) -> str:
    return f"{API}/follow-ups/{job.id}"


def _record(session: SessionDep, job: Job) -> tuple[int, FollowUpRecord] | None:
    version = repo.get_version_by_pk(session, version_id=job.case_version_id)
    if version is None or not version.data.get("follow_up"):
        return None
    return version.version, FollowUpRecord.model_validate(version.data["follow_up"])


MAX_CHAIN = 1000
"""Most follow-ups of follow-ups a continued prescription is rebuilt through."""


def prescription_of(session: SessionDep, job: Job, depth: int = 0) -> dict[str, Any]:
    """A plan's prescription in treatment days: its own, or for a follow-up's plan the
    continued one (the previous prescription up to the follow-up day, then its own).

    Raises
    ------
    FollowUpRefused
        409: not finished, or no usable fixator prescription (here or up the chain).
    """
    found = _record(session, job)
    if found is None or depth >= MAX_CHAIN:
        return previous_prescription(job.result if job.state == "done" else None, job.id)
    _version, record = found
    previous = repo.get_job(session, job_id=record.previous_plan_id, kinds=("plan", "smoothing"))
    if previous is None:
        raise FollowUpRefused(409, f"plan {record.previous_plan_id} is gone")
    rx, why = continued_prescription(
        prescription_of(session, previous, depth + 1),
        job.result if job.state == "done" else None,
        record,
    )
    if rx is None:
        raise FollowUpRefused(409, f"plan {job.id}: {why}")
    return rx


def follow_up_public(session: SessionDep, job: Job) -> dict[str, Any]:
    found = _record(session, job)
    if found is None:
        raise ApiError(404, f"follow-up {job.id} not found")
    version, record = found
    previous = repo.get_job(session, job_id=record.previous_plan_id, kinds=("plan", "smoothing"))
    result = job.result if job.state == "done" else None
    prescription, why = None, f"the re-plan is {job.state}"
    if previous is not None and result is not None:
        try:
            before = prescription_of(session, previous)
        except FollowUpRefused as err:
            why = err.error
        else:
            prescription, why = continued_prescription(before, result, record)
    return {
        "id": job.id,
        "url": _url(job),
        "kind": "follow-up",
        "plan_url": job_url(job),
        "case_id": job.case_id,
        "case_version": version,
        "previous_plan": {
            "id": record.previous_plan_id,
            "url": f"{API}/plans/{record.previous_plan_id}",
            "case_version": record.previous_case_version,
        },
        "day": record.day,
        "job": job_state(job),
        "ok": job.ok,
        "verdict": None if result is None else result.get("verdict"),
        "verdict_reason": None if result is None else result.get("verdict_reason"),
        "correction": correction_json(record),
        "prescription": prescription,
        "prescription_reason": why,
    }


@router.post(
    "/plans/{plan_id}/follow-ups",
    status_code=202,
    response_model=FollowUpAccepted,
    summary="Follow up a fixator plan: readings and measured fragment -> corrected re-plan",
    responses=error_responses(401, 404, 409, 422, 503),
)
async def create_follow_up(
    plan_id: str,
    session: SessionDep,
    settings: SettingsDep,
    dispatcher: DispatcherDep,
    body: Annotated[FollowUpRequest, Body(openapi_examples={"day 100": {"value": EXAMPLE}})],
) -> Any:
    job, version = await run_in_threadpool(_new_follow_up, session, settings, plan_id, body)
    await enqueue(dispatcher, session, job)
    out = {
        "id": job.id,
        "url": _url(job),
        "plan_url": job_url(job),
        "case_version": version,
        "job": job_state(job),
    }
    return JSONResponse(out, 202, headers={"Location": _url(job)})


def _new_follow_up(
    session: SessionDep, settings: SettingsDep, plan_id: str, body: FollowUpRequest
) -> tuple[Job, int]:
    previous = get_plan(session, plan_id)
    case = live_case(session, previous.case_id)
    old = repo.get_version_by_pk(session, version_id=previous.case_version_id)
    assert old is not None
    try:
        draft = draft_follow_up(
            CaseSpec.model_validate(old.data),
            prescription_of(session, previous),
            dict(previous.options),
            previous.id,
            old.version,
            body,
        )
    except FollowUpRefused as err:
        raise ApiError(err.status, err.error, err.problems) from None
    try:
        version = repo.add_version(session, case=case, data=draft.case.model_dump(mode="json"))
        session.flush()
    except IntegrityError:
        session.rollback()
        raise ApiError(409, f"case {case.id} was edited concurrently; retry") from None
    options = draft.options
    try:
        job = _store_job(session, settings, "plan", version, options, options.seed, previous.id)
    except ApiError as err:  # the plan's own checks, named as this body names the options
        if err.status == 422:
            err.problems = [
                p.model_copy(update={"field": f"options.{p.field}"}) for p in err.problems
            ]
        raise
    return job, version.version


@router.get(
    "/follow-ups/{follow_up_id}",
    response_model=FollowUpPublic,
    summary="A follow-up: its correction and, once planned, the continued prescription",
    responses=error_responses(401, 404, 422),
)
def read_follow_up(follow_up_id: str, session: SessionDep) -> Any:
    job = repo.get_job(session, job_id=follow_up_id, kinds=("plan",))
    if job is None:
        raise ApiError(404, f"follow-up {follow_up_id} not found")
    return follow_up_public(session, job)


@router.get(
    "/follow-ups/{follow_up_id}/prescription",
    summary="The continued prescription, JSON or CSV (history, follow-up day, correction)",
    responses={
        200: {
            "description": "the continued prescription",
            "content": {"application/json": {}, "text/csv": {"schema": {"type": "string"}}},
        },
        **error_responses(401, 404, 409, 422),
    },
)
def read_prescription(
    follow_up_id: str,
    session: SessionDep,
    format: Annotated[Literal["json", "csv"], Query()] = "json",
) -> Response:
    job = repo.get_job(session, job_id=follow_up_id, kinds=("plan",))
    if job is None:
        raise ApiError(404, f"follow-up {follow_up_id} not found")
    body = follow_up_public(session, job)
    rx = body["prescription"]
    if rx is None:
        raise ApiError(
            409, f"follow-up {follow_up_id} has no prescription: {body['prescription_reason']}"
        )
    if format == "json":
        return JSONResponse(rx)
    return PlainTextResponse(
        prescription_csv(rx),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="prescription-{job.id}.csv"'},
    )


@router.get(
    "/plans/{plan_id}/follow-ups",
    response_model=FollowUpList,
    summary="The follow-ups made from a plan",
    responses=error_responses(401, 404, 422),
)
def list_follow_ups(
    plan_id: str,
    session: SessionDep,
    settings: SettingsDep,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    limit: Annotated[int, Query(ge=1, le=1000)] = 50,
) -> Any:
    plan = get_plan(session, plan_id)
    _count, jobs = repo.list_jobs(
        session, kinds=("plan",), case_id=plan.case_id, offset=0, limit=10**6
    )
    mine = [j for j in jobs if j.parent_id == plan.id and _record(session, j) is not None]
    page = mine[offset : offset + min(limit, settings.page_max)]
    return {"count": len(mine), "items": [follow_up_public(session, j) for j in page]}


def include(app: FastAPI) -> None:
    """Mount this router under ``/api/v1`` with the API's bearer-token rule."""
    app.include_router(
        router,
        prefix=API,
        dependencies=[Depends(require_token)],
        responses=error_responses(401),
    )
