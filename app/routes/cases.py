"""Cases: create, list, read, edit (a new version), delete."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from sqlalchemy.exc import IntegrityError

from app import repositories as repo
from app.deps import SessionDep, SettingsDep
from app.errors import ApiError
from app.models import Case
from app.schemas.api_common import error_responses, json_body, paper_case
from app.schemas.case import FieldProblem, mesh_warnings
from app.schemas.cases_api import CaseList, CasePublic
from app.services.meshes import db_mesh_source
from app.services.records import case_public, parse_case

router = APIRouter(tags=["cases"])

CASE_BODY = json_body("CaseSpec", paper_case())
CaseId = Annotated[str, Query(max_length=64)]


async def _case_data(
    request: Request, settings: SettingsDep, session: SessionDep
) -> dict[str, Any]:
    case = parse_case(await request.body(), settings.max_obstacles, db_mesh_source(session))
    return case.model_dump(mode="json")


def check_follow_up(session: SessionDep, data: dict[str, Any], case_id: str | None) -> None:
    """A ``follow_up`` block is the record of ``POST /plans/{id}/follow-ups``: a new case
    cannot carry one, and an edited version keeps it only while it names a plan of this
    case made from that case version (422 naming the field, the value and what it must be).
    """
    block = data.get("follow_up")
    if block is None:
        return
    plan_id = block.get("previous_plan_id")
    if case_id is None:
        raise ApiError(
            422,
            "a new case cannot carry a follow_up block",
            [
                FieldProblem(
                    field="follow_up",
                    message="set by POST /plans/{id}/follow-ups on the plan's case; omit it "
                    "to store this case as a new one",
                    value=f"previous_plan_id {plan_id}",
                    limit="absent",
                )
            ],
        )
    job = repo.get_job(session, job_id=str(plan_id), kinds=("plan",))
    version = (
        None if job is None else repo.get_version_by_pk(session, version_id=job.case_version_id)
    )
    if job is None or job.case_id != case_id:
        raise ApiError(
            422,
            f"follow_up.previous_plan_id {plan_id} is not a plan of case {case_id}",
            [
                FieldProblem(
                    field="follow_up.previous_plan_id",
                    message="must name a stored plan of this case",
                    value=plan_id,
                    limit=f"a plan of case {case_id}",
                )
            ],
        )
    wanted = block.get("previous_case_version")
    if version is None or version.version != wanted:
        made_from = None if version is None else version.version
        raise ApiError(
            422,
            f"follow_up.previous_case_version {wanted} is not the version plan {plan_id} "
            f"was made from ({made_from})",
            [
                FieldProblem(
                    field="follow_up.previous_case_version",
                    message=f"must be the case version plan {plan_id} was made from",
                    value=wanted,
                    limit=made_from,
                )
            ],
        )


def live_case(session: SessionDep, case_id: str) -> Case:
    case = repo.get_case(session, case_id=case_id)
    if case is None:
        raise ApiError(404, f"case {case_id} not found")
    return case


@router.post(
    "/cases",
    status_code=201,
    response_model=CasePublic,
    summary="Create a case (validated: shapes, ranges, reachable start and goal)",
    openapi_extra=CASE_BODY,
    responses=error_responses(401, 413, 422),
)
async def create_case(request: Request, session: SessionDep, settings: SettingsDep) -> Any:
    body = await request.body()

    def work() -> dict[str, Any]:  # validation (kinematics) and the write, off the event loop
        case = parse_case(body, settings.max_obstacles, db_mesh_source(session))
        data = case.model_dump(mode="json")
        check_follow_up(session, data, None)
        _case, version = repo.create_case(session, data=data)
        session.commit()
        return case_public(version, mesh_warnings(case))

    return await run_in_threadpool(work)


@router.get(
    "/cases", response_model=CaseList, summary="List cases", responses=error_responses(401, 422)
)
def list_cases(
    session: SessionDep,
    settings: SettingsDep,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    limit: Annotated[int, Query(ge=1, le=1000)] = 50,
) -> Any:
    count, rows = repo.list_cases(session, offset=offset, limit=min(limit, settings.page_max))
    return {"count": count, "items": [case_public(v) for v in rows]}


@router.get(
    "/cases/{case_id}",
    response_model=CasePublic,
    summary="Read a case (its newest version, or ?version=N)",
    responses=error_responses(401, 404, 422),
)
def read_case(
    case_id: str,
    session: SessionDep,
    version: Annotated[int | None, Query(ge=1, le=10**9)] = None,
) -> Any:
    case = live_case(session, case_id)
    v = repo.get_version(session, case_id=case_id, version=version or case.current_version)
    if v is None:
        raise ApiError(404, f"case {case_id} has no version {version}")
    return case_public(v)


@router.put(
    "/cases/{case_id}",
    response_model=CasePublic,
    summary="Edit a case: stores a new version (plans keep pointing at theirs)",
    openapi_extra=CASE_BODY,
    responses=error_responses(401, 404, 409, 413, 422),
)
async def update_case(
    case_id: str, request: Request, session: SessionDep, settings: SettingsDep
) -> Any:
    case = live_case(session, case_id)
    data = await _case_data(request, settings, session)
    check_follow_up(session, data, case_id)
    try:
        version = repo.add_version(session, case=case, data=data)
        session.commit()
    except IntegrityError:
        session.rollback()
        raise ApiError(409, f"case {case_id} was edited concurrently; retry") from None
    return case_public(version)


@router.delete(
    "/cases/{case_id}",
    status_code=204,
    summary="Delete a case (its versions stay for the plans made from them)",
    responses=error_responses(401, 404, 422),
)
def delete_case(case_id: str, session: SessionDep) -> Response:
    repo.delete_case(session, case=live_case(session, case_id))
    session.commit()
    return Response(status_code=204)
