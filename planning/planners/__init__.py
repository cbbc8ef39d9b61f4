"""Sampling-based planners on one validated core (see :mod:`planning.planners.base`).

``plan(problem, planner, seed)`` runs one of :data:`PLANNER_NAMES`:
``rrt-star``, ``improved-rrt-star``, ``prm``, ``lazy-prm``, ``rrt-connect``, ``lazy-rrt``.
"""

from planning.planners.base import CommonConfig, PathSummary, PlanResult, Status
from planning.planners.improved_rrt_star import ImprovedRRTStarConfig
from planning.planners.lazy_prm import LazyPRMConfig
from planning.planners.lazy_rrt import LazyRRTConfig
from planning.planners.postprocess import PostprocessConfig
from planning.planners.prm import PRMConfig
from planning.planners.registry import PLANNER_NAMES, PLANNERS, PlannerSpec, get_planner, plan
from planning.planners.rrt_connect import RRTConnectConfig
from planning.planners.rrt_star import RRTStarConfig

__all__ = [
    "PLANNERS",
    "PLANNER_NAMES",
    "CommonConfig",
    "ImprovedRRTStarConfig",
    "LazyPRMConfig",
    "LazyRRTConfig",
    "PRMConfig",
    "PathSummary",
    "PlanResult",
    "PlannerSpec",
    "PostprocessConfig",
    "RRTConnectConfig",
    "RRTStarConfig",
    "Status",
    "get_planner",
    "plan",
]
