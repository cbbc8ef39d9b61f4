"""Planning as the CLI and the REST API see it: case in, plan JSON out.

The pipeline itself (plan with the execution buffer, smoothing, timed trajectory,
certificate, schedule, recovery) is :func:`planning.pipeline.run_pipeline`; this
module only translates: options -> :class:`~planning.pipeline.PipelineSettings`,
typed :class:`~planning.pipeline.PipelineResult` -> JSON. :func:`plan_json` is the
one JSON shape of a plan result, :func:`pipeline_json` adds the motion keys
(``smoothed``, ``trajectory``, ``certificate``, ``schedule``), ``attempts``,
``verdict`` and ``verdict_reason``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.reports import rounded as _r
from app.schemas.case import CaseSpec
from app.schemas.options import PlanOptions
from app.services.motion import MotionOptions, full_precision, motion_result_json
from planning.pipeline import (
    DEFAULT_RECOVERY,
    PipelineResult,
    PipelineSettings,
    run_pipeline,
)
from planning.planners import PathSummary, PlanResult, PostprocessConfig
from planning.scene import PlanningProblem
from planning.units import EULER_CONVENTION

FIGURES_NOTE = (
    "path_length_mm, rotation_deg and waypoints describe the returned path (post-processed "
    "when postprocessed is true); path_nodes, total_nodes and node_utilization_pct are the "
    "planner's own (raw) figures, as in the paper's Table 2; raw holds the raw path."
)


def waypoints_json(path: PathSummary | None) -> dict[str, Any]:
    """``position_mm`` (N x 3) and ``euler_deg`` (N x 3, ZYX) of a path's waypoints.

    At full precision: the written waypoints are the checked ones (rounding would
    make a path that touches an obstacle read as penetrating).
    """
    if path is None:
        return {"position_mm": [], "euler_deg": [], "euler_convention": EULER_CONVENTION}
    from planning.pose import euler_deg_from_matrix

    return {
        "position_mm": full_precision(path.positions_mm),
        "euler_deg": full_precision(euler_deg_from_matrix(path.rotations)),
        "euler_convention": EULER_CONVENTION,
    }


def _finite(x: float, nd: int = 6) -> float | None:
    return round(float(x), nd) if np.isfinite(x) else None


def plan_json(result: PlanResult, include_edges: bool = False) -> dict[str, Any]:
    """The plan result as plain JSON (mm, degrees, seconds).

    Parameters
    ----------
    include_edges : bool
        Add ``edges_mm`` (E x 2 x 3), the tree or roadmap for a 3D view.
    """
    out: dict[str, Any] = {
        "planner": result.planner,
        "seed": result.seed,
        "status": result.status.value,
        "reason": result.reason,
        "path_length_mm": _finite(result.path_length_mm),
        "rotation_deg": _finite(result.rotation_deg),
        "path_nodes": result.path_nodes,
        "total_nodes": result.total_nodes,
        "node_utilization_pct": round(100.0 * result.node_utilization, 4),
        "time_s": round(result.time_s, 6),
        "plan_time_s": round(result.plan_time_s, 6),
        "postprocess_time_s": round(result.postprocess_time_s, 6),
        "postprocessed": result.postprocessed,
        "iterations": result.iterations,
        "states_checked": result.states_checked,
        "motions_checked": result.motions_checked,
        "resolution": {
            "translation_mm": result.resolution.translation_mm,
            "rotation_deg": round(result.resolution.rotation_deg, 9),
            "note": "point model (spheres, bone cylinder, box) checked exactly along every "
            "edge; kinematics, rod interference and the solid model certified by Lipschitz "
            "bounds from the edge ends, else sampled at this resolution",
        },
        "waypoints": waypoints_json(result.path),
        "raw": {
            "path_length_mm": _finite(result.raw.path_length_mm) if result.raw else None,
            "rotation_deg": _finite(result.raw.rotation_deg) if result.raw else None,
            "path_nodes": result.path_nodes,
            "waypoints": waypoints_json(result.raw),
        },
        "figures_note": FIGURES_NOTE,
    }
    if include_edges:
        out["edges_mm"] = _r(result.edges_mm, 4)
    return out


@dataclass(frozen=True)
class PlanOutcome:
    """A plan (and, when asked for, its motion) as JSON, and whether it is usable."""

    data: dict[str, Any]
    ok: bool


def failed_motion_json(why: str) -> dict[str, Any]:
    """The motion keys when no motion can be made: an error result that says why."""
    return {
        "smoothed": None,
        "trajectory": None,
        "certificate": {"passed": False, "failed": ["motion"], "reason": why},
        "schedule": None,
    }


def stopped_plan_json(planner: str, seed: int, reason: str) -> dict[str, Any]:
    """The plan keys when the pipeline was stopped before the first plan."""
    return {
        "planner": planner,
        "seed": seed,
        "status": "stopped",
        "reason": reason,
        "path_length_mm": None,
        "rotation_deg": None,
        "waypoints": waypoints_json(None),
        "raw": None,
        "figures_note": FIGURES_NOTE,
    }


def pipeline_json(
    problem: PlanningProblem, result: PipelineResult, include_edges: bool = False
) -> dict[str, Any]:
    """The pipeline's typed result as the plan JSON (the keys of ``hexaplan plan --json``)."""
    s = result.settings
    if result.plan is None:
        data = stopped_plan_json(s.planner, result.seed, result.reason)
    else:
        data = plan_json(result.plan, include_edges=include_edges)
    data["clearance_buffer_mm"] = result.buffer_mm
    if s.motion is not None:
        if result.motion is not None:
            data.update(motion_result_json(problem, result.motion, result.motion.settings))
        else:
            why = result.motion_error or result.reason
            data.update(failed_motion_json(why))
    data["requested_seed"] = result.requested_seed
    data["attempts"] = [a.as_dict() for a in result.attempts]
    data["verdict"] = result.verdict.value
    data["verdict_reason"] = result.reason
    return data


def plan_case_json(
    problem: PlanningProblem,
    planner: str = "improved-rrt-star",
    seed: int = 0,
    postprocessing: PostprocessConfig | None = None,
    motion: MotionOptions | None = None,
    include_edges: bool = False,
    orientation: str = "interpolate",
    *,
    recovery: bool = True,
    time_budget_s: float | None = None,
    contact_auto: bool = False,
    progress: Callable[[float], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PlanOutcome:
    """Plan, and with ``motion`` smooth, time, certify and schedule: the whole pipeline.

    ``contact_auto`` (with the contact optimisation on in ``postprocessing``): the
    pipeline's auto choice (:attr:`PipelineSettings.contact` ``None``).

    With a motion the path is planned in the scene grown by the execution buffer
    (:attr:`MotionOptions.buffer_mm`) and the motion is certified in the real
    scene; when it is refused, the recovery ladder runs (``recovery=False``: not).
    ``ok`` is true only for an exact path and, with a motion, a certified one with
    a usable schedule; otherwise the JSON says why (``verdict_reason``, ``attempts``).
    ``orientation``: "interpolate" (the paper's mode) or "plan" (6-DOF), see
    :func:`planning.planners.plan`; the recovery ladder may plan the orientation
    when the interpolated one is refused.

    Raises
    ------
    planning.errors.InvalidInputError
        E.g. a schedule or trajectory that would exceed its stated size limit.
    """
    post = PostprocessConfig() if postprocessing is None else postprocessing
    settings = PipelineSettings(
        planner=planner,
        postprocess=post.enabled,
        contact=None if contact_auto and post.contact else post.contact,
        motion=motion,
        recovery=DEFAULT_RECOVERY if recovery else (),
        orientation=orientation,
    )
    if time_budget_s is not None:
        settings = dataclasses.replace(settings, time_budget_s=time_budget_s)
    result = run_pipeline(problem, settings, seed, progress=progress, should_stop=should_stop)
    return PlanOutcome(pipeline_json(problem, result, include_edges=include_edges), result.ok)


def plan_with_options(
    problem: PlanningProblem,
    options: PlanOptions,
    case: CaseSpec | None = None,
    *,
    progress: Callable[[float], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PlanOutcome:
    """:func:`plan_case_json` driven by the one options model (CLI and REST alike).

    ``time_budget_s`` and ``recovery`` are taken from the model when it declares
    them (else the pipeline's defaults: 60 s, recovery on). With the ``case`` and a
    clinical entry in it, the plan also carries the ``clinical`` and
    ``deformity_track`` blocks (:mod:`app.services.clinical`).
    """
    outcome = plan_case_json(
        problem,
        options.planner,
        options.seed,
        options.postprocessing(),
        options.motion_options(),
        include_edges=options.edges,
        orientation=options.orientation,
        recovery=bool(getattr(options, "recovery", True)),
        time_budget_s=getattr(options, "time_budget_s", None),
        contact_auto=options.contact_optimisation is None,
        progress=progress,
        should_stop=should_stop,
    )
    from app.services.clinical import clinical_blocks

    outcome.data.update(clinical_blocks(case, outcome.data))
    return outcome
