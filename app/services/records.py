"""Database rows -> API bodies, and the checks a request passes before a job is queued."""

from __future__ import annotations

from datetime import datetime
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ValidationError

from app.models import CaseVersion, Job
from app.schemas.case import (
    CaseSpec,
    CaseValidationError,
    FieldProblem,
    MeshSource,
    attach_meshes,
    reachability_problems,
)
from app.schemas.options import PlanOptions

API = "/api/v1"


def iso(t: datetime | None) -> str | None:
    return None if t is None else t.isoformat() + "Z"


M = TypeVar("M", bound=BaseModel)


def parse_json_body(model: type[M], body: bytes) -> M:
    """Strict JSON parse (types exactly as the schema says) or 422 listing every problem.

    The 422 says ``invalid case`` for a case body, ``invalid request`` for any other.
    """
    from app.errors import ApiError, problems_from_errors

    try:
        return model.model_validate_json(body, strict=True)
    except ValidationError as err:
        problems = problems_from_errors(err.errors(include_url=False))
        if model is CaseSpec:
            raise CaseValidationError(problems) from None
        raise ApiError(422, "invalid request", problems) from None


def parse_case(body: bytes, max_obstacles: int, meshes: MeshSource | None = None) -> CaseSpec:
    """Strictly parse and validate a case body (JSON types as the schema says, reachable).

    ``meshes`` resolves the case's ``mesh_id`` references (loaded into the case).
    """
    case = parse_json_body(CaseSpec, body)
    mesh_problems = attach_meshes(case, meshes)
    if mesh_problems:
        raise CaseValidationError(mesh_problems)
    if len(case.obstacles) > max_obstacles:
        raise CaseValidationError(
            [
                FieldProblem(
                    field="obstacles",
                    message=f"{len(case.obstacles)} obstacles exceed this server's limit "
                    f"of {max_obstacles}",
                    value=len(case.obstacles),
                    limit=max_obstacles,
                )
            ]
        )
    problems = reachability_problems(case)
    if problems:
        raise CaseValidationError(problems)
    return case


def case_public(version: CaseVersion, warnings: list[str] | None = None) -> dict[str, Any]:
    return {
        "id": version.case_id,
        "version": version.version,
        "url": f"{API}/cases/{version.case_id}",
        "created_at": iso(version.created_at),
        "case": version.data,
        "warnings": warnings or [],
    }


def job_state(job: Job) -> dict[str, Any]:
    return {
        "state": job.state,
        "progress": float(job.progress),
        "error": job.error,
        "attempts": job.attempts,
        "worker": job.worker,
        "created_at": iso(job.created_at),
        "started_at": iso(job.started_at),
        "finished_at": iso(job.finished_at),
    }


def job_url(job: Job) -> str:
    return f"{API}/{'benchmarks' if job.kind == 'benchmark' else 'plans'}/{job.id}"


def plan_public(job: Job, version: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if job.state == "done" and job.result is not None:
        out.update(job.result)
    out.update(
        {
            "id": job.id,
            "url": job_url(job),
            "kind": job.kind,
            "case_id": job.case_id,
            "case_version": version,
            "derived_from": job.parent_id,
            "options": job.options,
            "seed": job.seed,
            "software_version": job.software_version,
            "job": job_state(job),
            "ok": job.ok,
        }
    )
    return out


def benchmark_public(job: Job, version: int) -> dict[str, Any]:
    return {
        "id": job.id,
        "url": job_url(job),
        "case_id": job.case_id,
        "case_version": version,
        "options": job.options,
        "software_version": job.software_version,
        "job": job_state(job),
        "tables": job.result if job.state == "done" else None,
    }


def sample_problems(case: CaseSpec, options: PlanOptions, max_samples: int) -> list[FieldProblem]:
    """The problems of a plan request known before planning (empty list: none).

    First :meth:`PlanOptions.size_problems` (the CLI's own checks: sizes against
    the core's limits, condition number, execution buffer), then this server's
    ``max_samples`` limit, reported only for a field the shared checks did not
    already name (one problem per cause, not two wordings of it).

    Refuse a plan whose schedule would need more than ``max_samples`` rows.

    Lower bounds, known before planning: a robot moves each rod at most
    ``v_max_mm_s``, so it needs at least ``max |dL| / v_max`` seconds, sampled at
    ``sample_rate_hz``; a fixator moves the reference point at most
    ``rate_mm_per_day`` a day, ``adjustments_per_day`` rows a day.
    """
    if not options.motion_requested:
        return []
    problems = [FieldProblem.model_validate(p) for p in options.size_problems(case)]
    named = {p.field for p in problems}
    geometry = case.robot.to_geometry()
    from planning.robot import rod_lengths_mm

    a, b = case.start.to_pose(), case.goal.to_pose()
    dl = np.abs(
        rod_lengths_mm(geometry, b.position_mm, b.rotation)
        - rod_lengths_mm(geometry, a.position_mm, a.rotation)
    )
    duration_s = float(np.max(dl)) / options.v_max_mm_s
    n_robot = duration_s * options.sample_rate_hz
    if n_robot > max_samples and "v_max_mm_s" not in named:
        problems.append(
            FieldProblem(
                field="v_max_mm_s",
                message=f"the trajectory lasts at least {duration_s:.4g} s at v_max_mm_s = "
                f"{options.v_max_mm_s:g} and sample_rate_hz = {options.sample_rate_hz:g}: at "
                f"least {n_robot:.4g} samples, above this server's limit of {max_samples}",
                value=options.v_max_mm_s,
                limit=max_samples,
            )
        )
    if options.schedule == "fixator":
        d_mm = float(np.linalg.norm(b.position_mm - a.position_mm))
        rows = d_mm / options.rate_mm_per_day * options.adjustments_per_day
        if rows > max_samples and "rate_mm_per_day" not in named:
            problems.append(
                FieldProblem(
                    field="rate_mm_per_day",
                    message=f"a {d_mm:.4g} mm correction at {options.rate_mm_per_day:g} mm/day "
                    f"needs at least {rows:.4g} prescription rows, above this server's limit "
                    f"of {max_samples}",
                    value=options.rate_mm_per_day,
                    limit=max_samples,
                )
            )
    return problems
