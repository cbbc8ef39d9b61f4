"""One router per resource, assembled under ``/api/v1`` by :func:`api_router`."""

from __future__ import annotations

from fastapi import APIRouter, Depends

from app.deps import require_token
from app.routes import benchmarks, cases, health, kinematics, meshes, plans, scene
from app.schemas.api_common import error_responses


def api_router() -> APIRouter:
    router = APIRouter(prefix="/api/v1")
    router.include_router(health.router)
    secured = [Depends(require_token)]
    for module in (cases, plans, benchmarks, kinematics, meshes, scene):
        router.include_router(module.router, dependencies=secured, responses=error_responses(401))
    return router
