"""Where the scene reads cases and finished plans: the database, through the repositories.

The scene only reads: a plan is made by the REST API's job runner, never inside a
viser callback. :class:`PlanSource` is the narrow protocol a session needs;
:class:`DatabasePlanSource` implements it on the app's session factory and
:class:`MemoryPlanSource` on plain dicts (tests, the benchmark).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from sqlalchemy.orm import Session, sessionmaker

from app import repositories as repo

PLAN_KINDS = ("plan", "smoothing")
LIST_LIMIT = 200
"""Entries a dropdown lists (newest first)."""


@dataclass(frozen=True)
class Entry:
    """One dropdown entry: an id, its case, and the label shown."""

    id: str
    case_id: str
    label: str


@dataclass(frozen=True)
class StoredPlan:
    """A finished plan and the exact case version it was made from (both JSON)."""

    id: str
    case_id: str
    case_data: dict[str, Any]
    result: dict[str, Any]


class PlanSource(Protocol):
    def cases(self) -> list[Entry]:
        """Live cases that have at least one finished plan, newest plan first."""
        ...

    def plans(self, case_id: str) -> list[Entry]:
        """Finished plans of a case, newest first."""
        ...

    def newest_plan(self) -> Entry | None:
        """The newest finished plan of any case."""
        ...

    def load(self, plan_id: str) -> StoredPlan | None:
        """The plan's result and its case version, or ``None`` if it is gone."""
        ...


def plan_label(plan_id: str, result: dict[str, Any], when: str) -> str:
    """``when · planner · verdict · id`` (what a clinician tells plans apart by)."""
    verdict = result.get("verdict") or result.get("status") or "?"
    return f"{when} · {result.get('planner', '?')} · {verdict} · {plan_id[:8]}"


class DatabasePlanSource:
    """:class:`PlanSource` on the app's database (``app.state.sessions``)."""

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.sessions = sessions

    def _entry(self, job: Any) -> Entry:
        when = job.finished_at.strftime("%Y-%m-%d %H:%M:%S") if job.finished_at else "?"
        return Entry(job.id, job.case_id, plan_label(job.id, job.result or {}, when))

    def cases(self) -> list[Entry]:
        with self.sessions() as s:
            jobs = repo.latest_done_jobs(s, kinds=PLAN_KINDS, case_id=None, limit=LIST_LIMIT)
            out: dict[str, Entry] = {}
            for job in jobs:
                if job.case_id in out or repo.get_case(s, case_id=job.case_id) is None:
                    continue
                version = repo.get_version_by_pk(s, version_id=job.case_version_id)
                name = (version.data.get("name") if version else None) or "case"
                out[job.case_id] = Entry(job.case_id, job.case_id, f"{name} · {job.case_id[:8]}")
            return list(out.values())

    def plans(self, case_id: str) -> list[Entry]:
        with self.sessions() as s:
            jobs = repo.latest_done_jobs(s, kinds=PLAN_KINDS, case_id=case_id, limit=LIST_LIMIT)
            return [self._entry(j) for j in jobs]

    def newest_plan(self) -> Entry | None:
        with self.sessions() as s:
            for job in repo.latest_done_jobs(s, kinds=PLAN_KINDS, case_id=None, limit=LIST_LIMIT):
                if repo.get_case(s, case_id=job.case_id) is not None:
                    return self._entry(job)
        return None

    def load(self, plan_id: str) -> StoredPlan | None:
        with self.sessions() as s:
            job = repo.get_job(s, job_id=plan_id, kinds=PLAN_KINDS)
            if job is None or job.state != "done" or job.result is None:
                return None
            version = repo.get_version_by_pk(s, version_id=job.case_version_id)
            if version is None:
                return None
            return StoredPlan(job.id, job.case_id, dict(version.data), dict(job.result))


class MemoryPlanSource:
    """:class:`PlanSource` on plans held in memory, newest last added."""

    def __init__(self) -> None:
        self._plans: list[StoredPlan] = []

    def add(self, plan: StoredPlan) -> None:
        self._plans.append(plan)

    def cases(self) -> list[Entry]:
        out: dict[str, Entry] = {}
        for p in reversed(self._plans):
            name = p.case_data.get("name") or "case"
            out.setdefault(p.case_id, Entry(p.case_id, p.case_id, f"{name} · {p.case_id[:8]}"))
        return list(out.values())

    def plans(self, case_id: str) -> list[Entry]:
        return [
            Entry(p.id, p.case_id, plan_label(p.id, p.result, f"#{i}"))
            for i, p in reversed(list(enumerate(self._plans)))
            if p.case_id == case_id
        ]

    def newest_plan(self) -> Entry | None:
        if not self._plans:
            return None
        p = self._plans[-1]
        return Entry(p.id, p.case_id, plan_label(p.id, p.result, f"#{len(self._plans) - 1}"))

    def load(self, plan_id: str) -> StoredPlan | None:
        return next((p for p in self._plans if p.id == plan_id), None)
