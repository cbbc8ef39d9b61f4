"""``GET /api/v1/scene``: where this server's viser 3D scene is (for the page's iframe).

200 ``{"url": "http://<viser host>:<port>/", "port": <port>}``; 503 when the scene
is disabled or not running, with ``detail`` (the cross-helper contract) and the
API's usual ``error`` / ``problems``.
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from app.schemas.api_common import error_responses

router = APIRouter(tags=["scene"])


class ScenePublic(BaseModel):
    url: str = Field(description="address of the 3D scene, to open or embed in an iframe")
    port: int = Field(description="its port (the one actually bound)")


@router.get(
    "/scene",
    summary="Where the 3D scene (viser) is; 503 when it is disabled",
    response_model=ScenePublic,
    responses=error_responses(503),
)
def scene(request: Request) -> ScenePublic | JSONResponse:
    server = getattr(request.app.state, "scene", None)
    if server is None:
        why = (
            "the 3D scene is disabled on this server (HEXAPLAN_VISER_ENABLED=false)"
            if not request.app.state.settings.viser_enabled
            else "the 3D scene is not running"
        )
        return JSONResponse(status_code=503, content={"detail": why, "error": why, "problems": []})
    return ScenePublic(url=server.url, port=server.port)
