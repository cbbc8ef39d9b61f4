"""Liveness (no database) and readiness (touches the database)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from app.db import ping
from app.errors import ApiError
from app.jobs import software_version
from app.schemas.api_common import error_responses

router = APIRouter(tags=["health"])


@router.get("/health", summary="Liveness: the process answers (no database)")
async def health() -> dict[str, Any]:
    """On the event loop itself: no thread hop, no database."""
    return {"status": "ok", "version": software_version()}


@router.get("/ready", summary="Readiness: the database answers", responses=error_responses(503))
def ready(request: Request) -> dict[str, Any]:
    try:
        ping(request.app.state.engine)
    except Exception as err:
        raise ApiError(503, f"database not reachable ({type(err).__name__})") from None
    return {"status": "ready", "database": request.app.state.engine.dialect.name}
