"""Meshes: upload an STL/PLY/OBJ fragment or bone (mm), read its metadata and its bytes."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, File, Form, Response, UploadFile
from fastapi.concurrency import run_in_threadpool

from app import repositories as repo
from app.deps import SessionDep
from app.errors import ApiError
from app.schemas.api_common import error_responses
from app.services.meshes import mesh_public, store_mesh
from planning.mesh import MAX_MESH_BYTES, MAX_MESH_TRIANGLES

router = APIRouter(tags=["meshes"])

MEDIA = {"stl": "model/stl", "ply": "application/octet-stream", "obj": "model/obj"}


@router.post(
    "/meshes",
    status_code=201,
    summary="Upload a mesh (STL binary/ASCII, PLY, OBJ; coordinates in mm)",
    description=(
        "Multipart form: `file` (its name's suffix declares the format: .stl, .ply, .obj) and "
        "an optional `name`. Coordinates are millimetres: a fragment mesh in the platform "
        "frame (reference point at the origin), a bone mesh in the base frame. Refused with "
        f"422 (field, value, limit): unreadable, unsupported format, more than {MAX_MESH_BYTES} "
        f"bytes or {MAX_MESH_TRIANGLES} triangles, NaN coordinates, degenerate triangles, not "
        "watertight, no volume. A case uses it by `fragment.mesh_id` or `bone_cylinder.mesh_id`."
    ),
    responses=error_responses(401, 413, 422),
)
async def upload_mesh(
    session: SessionDep,
    file: Annotated[UploadFile, File(description="STL, PLY or OBJ bytes (mm)")],
    name: Annotated[str | None, Form(max_length=255)] = None,
) -> Any:
    data = await file.read(MAX_MESH_BYTES + 1)

    def work() -> dict[str, Any]:
        return mesh_public(store_mesh(session, data=data, filename=file.filename, name=name))

    return await run_in_threadpool(work)


@router.get("/meshes/{mesh_id}", summary="A mesh's metadata", responses=error_responses(401, 404))
def get_mesh(session: SessionDep, mesh_id: str) -> Any:
    row = repo.get_mesh(session, mesh_id=mesh_id)
    if row is None:
        raise ApiError(404, f"mesh {mesh_id} not found")
    return mesh_public(row)


@router.get(
    "/meshes/{mesh_id}/file",
    summary="A mesh's bytes, as uploaded",
    response_class=Response,
    responses=error_responses(401, 404),
)
def get_mesh_file(session: SessionDep, mesh_id: str) -> Response:
    row = repo.get_mesh(session, mesh_id=mesh_id)
    if row is None:
        raise ApiError(404, f"mesh {mesh_id} not found")
    return Response(
        content=bytes(row.data),
        media_type=MEDIA.get(row.format, "application/octet-stream"),
        headers={"Content-Disposition": f'attachment; filename="{row.id}.{row.format}"'},
    )
