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
from app.schemas.case import mesh_warnings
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
