"""Plans as jobs: create, read, list, retry, re-smooth, schedule."""

from __future__ import annotations

import logging
from typing import Annotated, Any, Literal, cast

from fastapi import APIRouter, Body, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, PlainTextResponse, Response
from pydantic import BaseModel

from app import repositories as repo
from app.deps import DispatcherDep, SessionDep, SettingsDep
from app.errors import ApiError
from app.jobs import schedule_csv, software_version
from app.models import CaseVersion, Job
from app.routes.cases import live_case
from app.schemas.api_common import error_responses
from app.schemas.case import CaseSpec
from app.schemas.options import PlanOptions
from app.schemas.plans_api import JobAccepted, PlanList, PlanPublic, SmoothingRequest
from app.services.meshes import with_meshes
from app.services.records import job_state, job_url, plan_public, sample_problems

router = APIRouter(tags=["plans"])
log = logging.getLogger("hexaplan.api")
PLAN_KINDS = ("plan", "smoothing")
RETRY_AFTER_S = 10

PLAN_EXAMPLE = {"planner": "improved-rrt-star", "seed": 0, "schedule": "robot"}


def check_queue(session: SessionDep, settings: SettingsDep) -> None:
    pending = repo.count_pending(session)
    if pending >= settings.queue_max:
        raise ApiError(
            503,
            f"job queue full: {pending} jobs queued or running, limit {settings.queue_max}",
            headers={"Retry-After": str(RETRY_AFTER_S)},
        )


async def enqueue(dispatcher: DispatcherDep, session: SessionDep, job: Job) -> None:
    """Hand the stored job to the runner; if that fails, the job fails (retryable) and 503."""
    try:
        await dispatcher.submit(job.id)
    except Exception as err:
        log.error("job %s could not be queued: %s", job.id, type(err).__name__)
        repo.fail_job(session, job_id=job.id, error=f"the job could not be queued: {err}")
        session.commit()
        raise ApiError(
            503,
            f"the job could not be queued ({type(err).__name__}); it is stored as failed, "
            "retry it later",
            headers={"Retry-After": str(RETRY_AFTER_S)},
        ) from None


def accepted(job: Job) -> JSONResponse:
    body = {"id": job.id, "url": job_url(job), "job": job_state(job)}
    return JSONResponse(body, 202, headers={"Location": job_url(job)})


def get_plan(session: SessionDep, plan_id: str) -> Job:
    job = repo.get_job(session, job_id=plan_id, kinds=PLAN_KINDS)
    if job is None:
        raise ApiError(404, f"plan {plan_id} not found")
    return job


def _version_number(session: SessionDep, job: Job) -> int:
    v = repo.get_version_by_pk(session, version_id=job.case_version_id)
    return 0 if v is None else v.version


@router.post(
    "/cases/{case_id}/plans",
    status_code=202,
    response_model=JobAccepted,
    summary="Plan the case's current version as a job (body: the options of hexaplan plan)",
    responses=error_responses(401, 404, 422, 503),
)
async def create_plan(
    case_id: str,
    session: SessionDep,
    settings: SettingsDep,
    dispatcher: DispatcherDep,
    options: Annotated[PlanOptions, Body(openapi_examples={"paper": {"value": PLAN_EXAMPLE}})],
) -> Any:
    job = await run_in_threadpool(_new_plan, session, settings, case_id, options)
    await enqueue(dispatcher, session, job)
    return accepted(job)


def _new_plan(
    session: SessionDep, settings: SettingsDep, case_id: str, options: PlanOptions
) -> Job:
    """Check and store a plan job (database work off the event loop)."""
    case = live_case(session, case_id)
    version = repo.get_version(session, case_id=case_id, version=case.current_version)
    assert version is not None
    return _store_job(session, settings, "plan", version, options, options.seed)


def _store_job(
    session: SessionDep,
    settings: SettingsDep,
    kind: str,
    version: CaseVersion,
    options: PlanOptions,
    seed: int | None,
    parent_id: str | None = None,
) -> Job:
    """Size-check a plan or smoothing request, check the queue, store its job (committed)."""
    case = with_meshes(session, CaseSpec.model_validate(version.data))
    problems = sample_problems(case, options, settings.max_samples)
    if problems:
        raise ApiError(422, "invalid request", problems)
    check_queue(session, settings)
    job = repo.create_job(
        session,
        kind=kind,
        version=version,
        options=options.model_dump(mode="json"),
        seed=seed,
        software_version=software_version(),
        parent_id=parent_id,
    )
    session.commit()
    return job


@router.get(
    "/plans/{plan_id}",
    response_model=PlanPublic,
    response_model_exclude_unset=True,  # plan keys only once done, as the CLI prints them
    summary="A plan: job state, and once done the keys of `hexaplan plan --json`",
    responses=error_responses(401, 404, 422),
)
def read_plan(plan_id: str, session: SessionDep) -> Any:
    job = get_plan(session, plan_id)
    return plan_public(job, _version_number(session, job))


@router.get(
    "/cases/{case_id}/plans",
    response_model=PlanList,
    response_model_exclude_unset=True,
    summary="The plans of a case",
    responses=error_responses(401, 404, 422),
)
def list_plans(
    case_id: str,
    session: SessionDep,
    settings: SettingsDep,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    limit: Annotated[int, Query(ge=1, le=1000)] = 50,
) -> Any:
    live_case(session, case_id)
    count, jobs = repo.list_jobs(
        session,
        kinds=PLAN_KINDS,
        case_id=case_id,
        offset=offset,
        limit=min(limit, settings.page_max),
    )
    return {"count": count, "items": [plan_public(j, _version_number(session, j)) for j in jobs]}


@router.post(
    "/plans/{plan_id}/retry",
    status_code=202,
    response_model=JobAccepted,
    summary="Run a failed plan again (same record, same inputs)",
    responses=error_responses(401, 404, 409, 422, 503),
)
async def retry_plan(
    plan_id: str, session: SessionDep, settings: SettingsDep, dispatcher: DispatcherDep
) -> Any:
    job = get_plan(session, plan_id)
    if job.state != "failed":
        raise ApiError(409, f"plan {plan_id} is {job.state}; only a failed plan can be retried")
    check_queue(session, settings)
    if not repo.requeue_job(session, job=job):
        raise ApiError(409, f"plan {plan_id} changed state; read it again")
    session.commit()
    session.refresh(job)
    await enqueue(dispatcher, session, job)
    return accepted(job)


@router.post(
    "/plans/{plan_id}/smoothing",
    status_code=202,
    response_model=JobAccepted,
    summary="Re-smooth and re-time a finished plan (no re-planning): a new derived record",
    responses=error_responses(401, 404, 409, 422, 503),
)
async def resmooth(
    plan_id: str,
    session: SessionDep,
    settings: SettingsDep,
    dispatcher: DispatcherDep,
    options: Annotated[
        SmoothingRequest,  # type: ignore[valid-type]
        Body(openapi_examples={"robot": {"value": {"schedule": "robot", "v_max_mm_s": 1.0}}}),
    ],
) -> Any:
    parent = get_plan(session, plan_id)
    if parent.state != "done" or parent.result is None:
        raise ApiError(409, f"plan {plan_id} is {parent.state}; only a finished plan is smoothed")
    if parent.result.get("status") != "exact":
        raise ApiError(409, f"plan {plan_id} has no exact path ({parent.result.get('status')})")
    version = repo.get_version_by_pk(session, version_id=parent.case_version_id)
    assert version is not None
    body = cast(BaseModel, options).model_dump(mode="json")
    merged = {**parent.options, **body, "smooth": True}
    full = PlanOptions.model_validate(merged)
    job = _store_job(session, settings, "smoothing", version, full, parent.seed, parent.id)
    await enqueue(dispatcher, session, job)
    return accepted(job)


@router.get(
    "/plans/{plan_id}/schedule",
    summary="The plan's schedule (robot time series or fixator prescription), JSON or CSV",
    responses={
        200: {
            "description": "the schedule",
            "content": {"application/json": {}, "text/csv": {"schema": {"type": "string"}}},
        },
        **error_responses(401, 404, 409, 422),
    },
)
def read_schedule(
    plan_id: str,
    session: SessionDep,
    kind: Annotated[Literal["robot", "fixator"] | None, Query()] = None,
    format: Annotated[Literal["json", "csv"], Query()] = "json",
) -> Response:
    job = get_plan(session, plan_id)
    if job.state == "failed":
        raise ApiError(409, f"plan {plan_id} failed, it has no schedule: {job.error}")
    if job.state != "done" or job.result is None:
        raise ApiError(409, f"plan {plan_id} is {job.state}; no schedule yet")
    sched = job.result.get("schedule")
    if not sched:
        if not job.options.get("schedule"):
            raise ApiError(404, f"plan {plan_id} was made without a schedule (option schedule)")
        why = job.result.get("verdict_reason") or job.result.get("status")
        raise ApiError(409, f"plan {plan_id} has no usable schedule: {why}")
    if kind is not None and sched.get("kind") != kind:
        raise ApiError(
            404, f"plan {plan_id} has a {sched.get('kind')} schedule, not a {kind} schedule"
        )
    if not sched.get("usable"):
        raise ApiError(409, f"plan {plan_id}'s schedule is not usable: {sched.get('reason')}")
    if format == "json":
        return JSONResponse(sched)
    text = schedule_csv(job.result)
    if text is None:  # pragma: no cover - usable schedules always have rows
        raise ApiError(409, f"plan {plan_id}'s schedule has no rows")
    return PlainTextResponse(
        text,
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="schedule-{plan_id}.csv"'},
    )
