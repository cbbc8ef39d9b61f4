"""Planning as the CLI and the REST API see it: case in, plan JSON out.

:func:`plan_json` is the one JSON shape of a plan result; :func:`plan_case_json`
runs the whole pipeline (plan with the execution buffer, then smoothing, timed
trajectory, certificate and schedule from :mod:`app.services.motion`) and says
whether the result is usable. Front ends only translate around it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from app.reports import rounded as _r
from app.schemas.options import PlanOptions
from app.services.motion import MotionOptions, motion_json, motion_ok
from planning.errors import PlanningError
from planning.planners import PathSummary, PlanResult, PostprocessConfig, plan
from planning.scene import PlanningProblem, inflated_problem
from planning.units import EULER_CONVENTION

FIGURES_NOTE = (
    "path_length_mm, rotation_deg and waypoints describe the returned path (post-processed "
    "when postprocessed is true); path_nodes, total_nodes and node_utilization_pct are the "
    "planner's own (raw) figures, as in the paper's Table 2; raw holds the raw path."
)


def waypoints_json(path: PathSummary | None) -> dict[str, Any]:
    """``position_mm`` (N x 3) and ``euler_deg`` (N x 3, ZYX) of a path's waypoints."""
    if path is None:
        return {"position_mm": [], "euler_deg": [], "euler_convention": EULER_CONVENTION}
    from planning.pose import euler_deg_from_matrix

    return {
        "position_mm": _r(path.positions_mm),
        "euler_deg": _r(euler_deg_from_matrix(path.rotations)),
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


def plan_case_json(
    problem: PlanningProblem,
    planner: str = "improved-rrt-star",
    seed: int = 0,
    postprocessing: PostprocessConfig | None = None,
    motion: MotionOptions | None = None,
    include_edges: bool = False,
    orientation: str = "interpolate",
) -> PlanOutcome:
    """Plan, and with ``motion`` smooth, time, certify and schedule: the whole pipeline.

    With a motion the path is planned in the scene grown by the execution buffer
    (:attr:`MotionOptions.buffer_mm`) and the motion is certified in the real
    scene. ``ok`` is true only for an exact path and, with a motion, a certified
    one with a usable schedule; otherwise the JSON says why. ``orientation``:
    "interpolate" (the paper's mode) or "plan" (6-DOF), see :func:`planning.planners.plan`.
    """
    post = PostprocessConfig() if postprocessing is None else postprocessing
    buffer_mm = motion.buffer_mm if motion is not None else 0.0
    result = plan(
        inflated_problem(problem, buffer_mm),
        planner,
        seed,
        postprocessing=post,
        orientation=orientation,
    )
    data = plan_json(result, include_edges=include_edges)
    data["clearance_buffer_mm"] = buffer_mm
    ok = result.solved
    if motion is None:
        return PlanOutcome(data, ok)
    if result.solved and result.path is not None:
        try:
            m = motion_json(problem, result.path.positions_mm, result.path.rotations, motion)
        except PlanningError as err:  # e.g. start == goal: nothing to smooth or time
            m = failed_motion_json(f"no motion could be made: {err}")
    else:
        m = failed_motion_json(f"no path was planned ({data['status']}: {data['reason']})")
    data.update(m)
    return PlanOutcome(data, ok and motion_ok(m))


def plan_with_options(problem: PlanningProblem, options: PlanOptions) -> PlanOutcome:
    """:func:`plan_case_json` driven by the one options model (CLI and REST alike)."""
    return plan_case_json(
        problem,
        options.planner,
        options.seed,
        options.postprocessing(),
        options.motion_options(),
        include_edges=options.edges,
        orientation=options.orientation,
    )
