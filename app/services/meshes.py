"""Uploaded meshes: check, store, describe, and resolve a case's ``mesh_id`` references."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import PurePath
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app import repositories as repo
from app.errors import ApiError
from app.models import Mesh
from app.schemas.case import CaseSpec, FieldProblem, MeshSource, attach_meshes
from planning.mesh import MESH_FORMATS, MeshError, TriangleMesh, load_mesh

API = "/api/v1"


def mesh_format(filename: str | None) -> str:
    """The declared format: the upload's file name suffix (``.stl``, ``.ply``, ``.obj``)."""
    suffix = PurePath(filename or "").suffix.lower().lstrip(".")
    if suffix not in MESH_FORMATS:
        raise ApiError(
            422,
            "invalid mesh",
            [
                FieldProblem(
                    field="file",
                    message=f"unsupported mesh format {suffix or '(none)'!r} of file "
                    f"{filename!r}: the file name must end in one of "
                    f"{', '.join('.' + f for f in MESH_FORMATS)}",
                    value=filename,
                    limit=list(MESH_FORMATS),
                )
            ],
        )
    return suffix


def check_mesh(data: bytes, fmt: str, name: str) -> TriangleMesh:
    """The mesh, or a 422 naming the field, the value and the limit."""
    try:
        return load_mesh(data, fmt, name=name, field_name="file")
    except MeshError as err:
        problem = FieldProblem(
            field=err.field, message=err.message, value=err.value, limit=err.limit
        )
        raise ApiError(422, "invalid mesh", [problem]) from None


def store_mesh(session: Session, *, data: bytes, filename: str | None, name: str | None) -> Mesh:
    """Check the upload, then store it in one transaction (nothing is stored on error)."""
    fmt = mesh_format(filename)
    label = (name or PurePath(filename or "mesh").name)[:255]
    mesh = check_mesh(data, fmt, label)
    b = mesh.bounds_mm
    row = repo.create_mesh(
        session,
        name=label,
        format=fmt,
        data=data,
        sha256=hashlib.sha256(data).hexdigest(),
        triangles=mesh.triangles,
        bounds={"low_mm": [float(x) for x in b[0]], "high_mm": [float(x) for x in b[1]]},
        volume_mm3=float(mesh.volume_mm3),
    )
    session.commit()
    return row


def mesh_public(row: Mesh) -> dict[str, Any]:
    return {
        "id": row.id,
        "name": row.name,
        "format": row.format,
        "url": f"{API}/meshes/{row.id}",
        "triangles": row.triangles,
        "bounds_mm": [row.bounds["low_mm"], row.bounds["high_mm"]],
        "watertight": True,  # only watertight meshes are stored
        "volume_mm3": row.volume_mm3,
        "sha256": row.sha256,
        "units": "mm",
        "created_at": row.created_at.isoformat() + "Z",
    }


def blobs_source(blobs: dict[str, tuple[bytes, str, str]]) -> MeshSource:
    """A :data:`MeshSource` over stored bytes ``{id: (data, format, name)}``."""

    def source(field: str, kind: str, ref: str) -> TriangleMesh:
        if kind != "mesh_id":
            raise MeshError(field, f"{field} {ref!r}: the API names meshes by mesh_id", ref)
        if ref not in blobs:
            raise LookupError(ref)
        data, fmt, name = blobs[ref]
        return load_mesh(data, fmt, name=name, field_name=field)

    return source


def mesh_refs(data: dict[str, Any]) -> list[str]:
    """The ``mesh_id`` values of a case document (fragment and bone)."""
    out = []
    for part in ("fragment", "bone_cylinder"):
        spec = data.get(part)
        if isinstance(spec, dict) and isinstance(spec.get("mesh_id"), str):
            out.append(spec["mesh_id"])
    return out


def load_blobs(session: Session, data: dict[str, Any]) -> dict[str, tuple[bytes, str, str]]:
    """The stored bytes of every mesh a case document refers to."""
    rows = repo.get_meshes(session, mesh_ids=mesh_refs(data))
    return {r.id: (bytes(r.data), r.format, r.name) for r in rows}


def db_mesh_source(session: Session) -> MeshSource:
    """A :data:`MeshSource` reading ``mesh_id`` references from the database."""

    def source(field: str, kind: str, ref: str) -> TriangleMesh:
        if kind != "mesh_id":
            raise MeshError(
                field,
                f"{field} {ref!r}: the API names meshes by mesh_id (upload the file with "
                "POST /api/v1/meshes); mesh_file is for case files on the command line",
                ref,
            )
        row = repo.get_mesh(session, mesh_id=ref)
        if row is None:
            raise LookupError(ref)
        return load_mesh(bytes(row.data), row.format, name=row.name, field_name=field)

    return source


def with_meshes(session: Session, case: CaseSpec) -> CaseSpec:
    """``case`` with its referenced meshes loaded (a 422 when one cannot be)."""
    problems = attach_meshes(case, db_mesh_source(session))
    if problems:
        from app.schemas.case import CaseValidationError

        raise CaseValidationError(problems)
    return case


def scene_mesh_loader(sessions: sessionmaker[Session]) -> Callable[[dict[str, Any]], Any]:
    """The 3D scene's mesh loader: a case part's JSON -> its uploaded mesh as a trimesh.

    ``None`` for a part without ``mesh_id`` (drawn as its cylinder) or whose mesh is gone.
    The mesh is in mm, in the part's own frame (fragment: platform, bone: base).
    """
    import trimesh

    def load(part: dict[str, Any]) -> Any:
        ref = part.get("mesh_id")
        if not isinstance(ref, str):
            return None
        with sessions() as session:
            row = repo.get_mesh(session, mesh_id=ref)
            if row is None:
                return None
            mesh = load_mesh(bytes(row.data), row.format, name=row.name, field_name="mesh_id")
        return trimesh.Trimesh(vertices=mesh.vertices_mm, faces=mesh.faces, process=False)

    return load
