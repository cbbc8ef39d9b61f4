"""Benchmarks as jobs: every planner on one case, the paper's Tables 1-2."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query
from fastapi.responses import JSONResponse, PlainTextResponse, Response

from app import repositories as repo
from app.deps import DispatcherDep, SessionDep, SettingsDep
from app.errors import ApiError
from app.jobs import software_version
from app.routes.cases import live_case
from app.routes.plans import accepted, check_queue, enqueue
from app.schemas.api_common import error_responses
from app.schemas.case import FieldProblem
from app.schemas.plans_api import BenchmarkPublic, BenchmarkRequest, JobAccepted
from app.services.records import benchmark_public
from planning.planners import PLANNER_NAMES

router = APIRouter(tags=["benchmarks"])


@router.post(
    "/cases/{case_id}/benchmarks",
    status_code=202,
    response_model=JobAccepted,
    summary="Benchmark every planner on the case's current version (a job)",
    responses=error_responses(401, 404, 422, 503),
)
async def create_benchmark(
    case_id: str,
    session: SessionDep,
    settings: SettingsDep,
    dispatcher: DispatcherDep,
    request: Annotated[
        BenchmarkRequest, Body(openapi_examples={"small": {"value": {"repetitions": 5}}})
    ],
) -> Any:
    case = live_case(session, case_id)
    if request.repetitions > settings.max_repetitions:
        raise ApiError(
            422,
            "invalid request",
            [
                FieldProblem(
                    field="repetitions",
                    message=f"{request.repetitions} repetitions exceed this server's limit "
                    f"of {settings.max_repetitions}",
                    value=request.repetitions,
                    limit=settings.max_repetitions,
                )
            ],
        )
    version = repo.get_version(session, case_id=case_id, version=case.current_version)
    assert version is not None
    check_queue(session, settings)
    options = request.model_dump(mode="json")
    options["planners"] = options["planners"] or list(PLANNER_NAMES)
    job = repo.create_job(
        session,
        kind="benchmark",
        version=version,
        options=options,
        seed=request.seed0,
        software_version=software_version(),
    )
    session.commit()
    await enqueue(dispatcher, session, job)
    return accepted(job)


def _get(session: SessionDep, benchmark_id: str) -> Any:
    job = repo.get_job(session, job_id=benchmark_id, kinds=("benchmark",))
    if job is None:
        raise ApiError(404, f"benchmark {benchmark_id} not found")
    v = repo.get_version_by_pk(session, version_id=job.case_version_id)
    return job, (0 if v is None else v.version)


@router.get(
    "/benchmarks/{benchmark_id}",
    response_model=BenchmarkPublic,
    summary="A benchmark job; once done its tables (rows, runs, csv)",
    responses=error_responses(401, 404, 422),
)
def read_benchmark(benchmark_id: str, session: SessionDep) -> Any:
    job, version = _get(session, benchmark_id)
    return benchmark_public(job, version)


@router.get(
    "/benchmarks/{benchmark_id}/tables",
    summary="The benchmark's table rows, JSON or CSV",
    responses={
        200: {
            "description": "the rows",
            "content": {"application/json": {}, "text/csv": {"schema": {"type": "string"}}},
        },
        **error_responses(401, 404, 409, 422),
    },
)
def read_tables(
    benchmark_id: str,
    session: SessionDep,
    format: Annotated[Literal["json", "csv"], Query()] = "json",
) -> Response:
    job, _version = _get(session, benchmark_id)
    if job.state != "done" or job.result is None:
        raise ApiError(409, f"benchmark {benchmark_id} is {job.state}; no tables yet")
    if format == "csv":
        return PlainTextResponse(job.result["csv"], media_type="text/csv")
    return JSONResponse({"rows": job.result["rows"]})


@router.post(
    "/benchmarks/{benchmark_id}/retry",
    status_code=202,
    response_model=JobAccepted,
    summary="Run a failed benchmark again",
    responses=error_responses(401, 404, 409, 422, 503),
)
async def retry_benchmark(
    benchmark_id: str, session: SessionDep, settings: SettingsDep, dispatcher: DispatcherDep
) -> Any:
    job, _v = _get(session, benchmark_id)
    if job.state != "failed":
        raise ApiError(409, f"benchmark {benchmark_id} is {job.state}; only a failed one retries")
    check_queue(session, settings)
    if not repo.requeue_job(session, job=job):
        raise ApiError(409, f"benchmark {benchmark_id} changed state; read it again")
    session.commit()
    session.refresh(job)
    await enqueue(dispatcher, session, job)
    return accepted(job)
