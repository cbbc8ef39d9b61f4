"""Planning as the CLI and the REST API see it: case in, plan JSON out.

:func:`plan_json` is the one JSON shape of a plan result. Later stages (smoothing,
trajectory, certificate, schedule) add their own top-level keys to the dict it
returns; nothing here depends on them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.schemas.case import CaseSpec
from app.services.cases import problem_from_case
from planning.planners import PathSummary, PlanResult, PostprocessConfig, plan
from planning.units import EULER_CONVENTION

FIGURES_NOTE = (
    "path_length_mm, rotation_deg and waypoints describe the returned path (post-processed "
    "when postprocessed is true); path_nodes, total_nodes and node_utilization_pct are the "
    "planner's own (raw) figures, as in the paper's Table 2; raw holds the raw path."
)


def _r(x: Any, nd: int = 6) -> Any:
    return np.round(np.asarray(x, dtype=float), nd).tolist()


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


def plan_case(
    case: CaseSpec,
    planner: str = "improved-rrt-star",
    seed: int = 0,
    postprocessing: PostprocessConfig | None = None,
) -> PlanResult:
    """Plan a validated case (post-processing on unless ``postprocessing`` says otherwise)."""
    post = PostprocessConfig() if postprocessing is None else postprocessing
    return plan(problem_from_case(case), planner, seed, postprocessing=post)
