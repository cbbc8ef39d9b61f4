"""Database tables (SQLAlchemy 2). Rows never leave the repositories as API bodies.

- ``cases`` / ``case_versions``: a case is a list of immutable versions; editing
  adds a version, deleting hides the case but keeps its versions (plans point at them).
- ``jobs``: plans, derived smoothing records and benchmarks. A job's inputs (case
  version, every option, seed, software version) are fixed at creation; its result
  is written once, in the same transaction that marks it done.
- ``meshes``: uploaded STL/PLY/OBJ meshes (bytes, sha256, triangles, bounds and the
  checked metadata); written whole in one transaction after every check passed.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    ForeignKey,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

JOB_STATES = ("queued", "running", "done", "failed")
JOB_KINDS = ("plan", "smoothing", "benchmark")


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON}  # noqa: RUF012 (SQLAlchemy's hook)


class Case(Base):
    __tablename__ = "cases"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    current_version: Mapped[int] = mapped_column(Integer)
    deleted: Mapped[bool] = mapped_column(default=False)
    created_at: Mapped[datetime]
    updated_at: Mapped[datetime]


class CaseVersion(Base):
    __tablename__ = "case_versions"
    __table_args__ = (UniqueConstraint("case_id", "version"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    case_id: Mapped[str] = mapped_column(ForeignKey("cases.id"), index=True)
    version: Mapped[int] = mapped_column(Integer)
    data: Mapped[dict[str, Any]]
    created_at: Mapped[datetime]


class Job(Base):
    __tablename__ = "jobs"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    kind: Mapped[str] = mapped_column(String(16), index=True)
    case_id: Mapped[str] = mapped_column(ForeignKey("cases.id"), index=True)
    case_version_id: Mapped[int] = mapped_column(ForeignKey("case_versions.id"))
    parent_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id"), default=None)
    options: Mapped[dict[str, Any]]
    seed: Mapped[int | None] = mapped_column(BigInteger, default=None)
    software_version: Mapped[str] = mapped_column(String(64))
    state: Mapped[str] = mapped_column(String(16), index=True)
    progress: Mapped[float] = mapped_column(default=0.0)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    worker: Mapped[str | None] = mapped_column(String(128), default=None)
    ok: Mapped[bool | None] = mapped_column(default=None)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, default=None)
    certificate: Mapped[dict[str, Any] | None] = mapped_column(JSON, default=None)
    created_at: Mapped[datetime]
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)


class Mesh(Base):
    """An uploaded triangle mesh (STL/PLY/OBJ, mm), immutable; cases refer to it by id."""

    __tablename__ = "meshes"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    name: Mapped[str] = mapped_column(String(255))
    format: Mapped[str] = mapped_column(String(8))
    data: Mapped[bytes] = mapped_column(LargeBinary)
    sha256: Mapped[str] = mapped_column(String(64), index=True)
    triangles: Mapped[int] = mapped_column(Integer)
    bounds: Mapped[dict[str, Any]]  # {"low_mm": [x, y, z], "high_mm": [x, y, z]}
    volume_mm3: Mapped[float]
    created_at: Mapped[datetime]
