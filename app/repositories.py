"""Every query of the service, as functions with keyword-only arguments.

Each write is one transaction (the caller's ``session.begin()``): a crash in the
middle leaves no half record. Job state moves only forward through guarded
updates (``queued -> running`` only from ``queued``), so two workers can never
both run one job.
"""

from __future__ import annotations

import os
import socket
import uuid
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from app.models import Case, CaseVersion, Job, Mesh

INTERRUPTED = (
    "the server or worker stopped while this job was {state}; nothing was stored. "
    "Retry it with POST /api/v1/{kind}s/{id}/retry"
)


def now() -> datetime:
    return datetime.now(UTC).replace(tzinfo=None)


def new_id() -> str:
    return uuid.uuid4().hex


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


# --- cases ---------------------------------------------------------------------------------


def create_case(session: Session, *, data: dict[str, Any]) -> tuple[Case, CaseVersion]:
    t = now()
    case = Case(id=new_id(), current_version=1, deleted=False, created_at=t, updated_at=t)
    version = CaseVersion(case_id=case.id, version=1, data=data, created_at=t)
    session.add(case)
    session.flush()
    session.add(version)
    session.flush()
    return case, version


def get_case(session: Session, *, case_id: str) -> Case | None:
    case = session.get(Case, case_id)
    return None if case is None or case.deleted else case


def get_version(session: Session, *, case_id: str, version: int) -> CaseVersion | None:
    return session.scalars(
        select(CaseVersion).where(CaseVersion.case_id == case_id, CaseVersion.version == version)
    ).one_or_none()


def get_version_by_pk(session: Session, *, version_id: int) -> CaseVersion | None:
    return session.get(CaseVersion, version_id)


def list_cases(session: Session, *, offset: int, limit: int) -> tuple[int, list[CaseVersion]]:
    """``(count, current versions)`` of the live cases, oldest first."""
    live = select(Case).where(Case.deleted.is_(False))
    count = session.scalar(select(func.count()).select_from(live.subquery())) or 0
    rows = session.scalars(
        select(CaseVersion)
        .join(
            Case, (Case.id == CaseVersion.case_id) & (Case.current_version == CaseVersion.version)
        )
        .where(Case.deleted.is_(False))
        .order_by(Case.created_at, Case.id)
        .offset(offset)
        .limit(limit)
    ).all()
    return int(count), list(rows)


def add_version(session: Session, *, case: Case, data: dict[str, Any]) -> CaseVersion:
    t = now()
    case.current_version += 1
    case.updated_at = t
    version = CaseVersion(case_id=case.id, version=case.current_version, data=data, created_at=t)
    session.add(version)
    session.flush()
    return version


def delete_case(session: Session, *, case: Case) -> None:
    """Hide the case; its versions and plans stay (a plan points at its exact version)."""
    case.deleted = True
    case.updated_at = now()


# --- jobs ----------------------------------------------------------------------------------


def create_job(
    session: Session,
    *,
    kind: str,
    version: CaseVersion,
    options: dict[str, Any],
    seed: int | None,
    software_version: str,
    parent_id: str | None = None,
) -> Job:
    job = Job(
        id=new_id(),
        kind=kind,
        case_id=version.case_id,
        case_version_id=version.id,
        parent_id=parent_id,
        options=options,
        seed=seed,
        software_version=software_version,
        state="queued",
        progress=0.0,
        attempts=0,
        created_at=now(),
    )
    session.add(job)
    session.flush()
    return job


def get_job(session: Session, *, job_id: str, kinds: tuple[str, ...]) -> Job | None:
    job = session.get(Job, job_id)
    return job if job is not None and job.kind in kinds else None


def list_jobs(
    session: Session, *, kinds: tuple[str, ...], case_id: str | None, offset: int, limit: int
) -> tuple[int, list[Job]]:
    q = select(Job).where(Job.kind.in_(kinds))
    if case_id is not None:
        q = q.where(Job.case_id == case_id)
    count = session.scalar(select(func.count()).select_from(q.subquery())) or 0
    rows = session.scalars(q.order_by(Job.created_at, Job.id).offset(offset).limit(limit)).all()
    return int(count), list(rows)


def latest_done_jobs(
    session: Session, *, kinds: tuple[str, ...], case_id: str | None, limit: int
) -> list[Job]:
    """Finished (``done``) jobs, newest first (the 3D scene's plan lists)."""
    q = select(Job).where(Job.kind.in_(kinds), Job.state == "done")
    if case_id is not None:
        q = q.where(Job.case_id == case_id)
    return list(session.scalars(q.order_by(Job.finished_at.desc(), Job.id.desc()).limit(limit)))


def count_pending(session: Session) -> int:
    """Jobs queued or running (the queue the 503 limit applies to)."""
    q = select(func.count()).where(Job.state.in_(("queued", "running")))
    return int(session.scalar(q) or 0)


def claim_job(session: Session, *, job_id: str) -> bool:
    """``queued -> running`` for this worker; ``False`` if someone else has it (or it is over)."""
    res = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.state == "queued")
        .values(
            state="running",
            started_at=now(),
            attempts=Job.attempts + 1,
            worker=worker_name(),
            progress=0.0,
        )
    )
    return bool(res.rowcount)  # type: ignore[attr-defined]


def set_progress(session: Session, *, job_id: str, progress: float) -> None:
    session.execute(
        update(Job)
        .where(Job.id == job_id, Job.state == "running")
        .values(progress=min(max(progress, 0.0), 0.99))
    )


def finish_job(
    session: Session,
    *,
    job_id: str,
    result: dict[str, Any],
    certificate: dict[str, Any] | None,
    ok: bool,
) -> bool:
    res = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.state == "running")
        .values(
            state="done",
            progress=1.0,
            result=result,
            certificate=certificate,
            ok=ok,
            finished_at=now(),
            error=None,
        )
    )
    return bool(res.rowcount)  # type: ignore[attr-defined]


def fail_job(session: Session, *, job_id: str, error: str) -> None:
    session.execute(
        update(Job)
        .where(Job.id == job_id, Job.state.in_(("queued", "running")))
        .values(state="failed", error=error, finished_at=now())
    )


def requeue_job(session: Session, *, job: Job) -> bool:
    """A failed job back to ``queued`` (its inputs are unchanged; no result was stored)."""
    res = session.execute(
        update(Job)
        .where(Job.id == job.id, Job.state == "failed")
        .values(state="queued", error=None, progress=0.0, started_at=None, finished_at=None)
    )
    return bool(res.rowcount)  # type: ignore[attr-defined]


def fail_interrupted(session: Session, *, states: tuple[str, ...]) -> list[str]:
    """Mark jobs left in ``states`` by a dead server failed (and retryable); their ids."""
    jobs = session.scalars(select(Job).where(Job.state.in_(states))).all()
    for job in jobs:
        job.error = INTERRUPTED.format(state=job.state, kind=_route(job.kind), id=job.id)
        job.state = "failed"
        job.finished_at = now()
    return [j.id for j in jobs]


def queued_ids(session: Session) -> list[str]:
    return list(
        session.scalars(select(Job.id).where(Job.state == "queued").order_by(Job.created_at))
    )


def _route(kind: str) -> str:
    return "benchmark" if kind == "benchmark" else "plan"


# --- meshes --------------------------------------------------------------------------------


def create_mesh(
    session: Session,
    *,
    name: str,
    format: str,
    data: bytes,
    sha256: str,
    triangles: int,
    bounds: dict[str, Any],
    volume_mm3: float,
) -> Mesh:
    """Store a checked mesh (the caller validated it; one transaction, nothing half-written)."""
    mesh = Mesh(
        id=new_id(),
        name=name,
        format=format,
        data=data,
        sha256=sha256,
        triangles=triangles,
        bounds=bounds,
        volume_mm3=volume_mm3,
        created_at=now(),
    )
    session.add(mesh)
    session.flush()
    return mesh


def get_mesh(session: Session, *, mesh_id: str) -> Mesh | None:
    return session.get(Mesh, mesh_id)


def get_meshes(session: Session, *, mesh_ids: list[str]) -> list[Mesh]:
    """The stored meshes among ``mesh_ids`` (unknown ids are left out)."""
    if not mesh_ids:
        return []
    return list(session.scalars(select(Mesh).where(Mesh.id.in_(mesh_ids))))
