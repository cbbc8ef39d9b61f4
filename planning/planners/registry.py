"""The six planners by CLI name, each with its frozen config, and :func:`plan`.

Orientation default: "interpolate" (the paper's mode). Measured on the paper case
(improved RRT*, post-processed, seeds 0-19, shared 2-core machine): "interpolate"
45.143 mm mean / 45.182 max, rotation 20.877 deg, median 0.22 s; "plan" 45.159 mean
/ 45.258 max, 21.01 deg, median 0.36 s; both 20/20 exact. "plan" is not equal or
better there, so it is opt-in; it is the mode for cases the interpolated rotation
cannot do (e.g. ``examples/docking_6dof_case.json``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planning.errors import InvalidInputError
from planning.planners.base import (
    DEFAULT_ORIENTATION,
    Context,
    PlanResult,
    Status,
    blocked_result,
    pure_rotation_result,
    trivial_result,
)
from planning.planners.improved_rrt_star import ImprovedRRTStarConfig, improved_rrt_star
from planning.planners.lazy_prm import LazyPRMConfig, lazy_prm
from planning.planners.lazy_rrt import LazyRRTConfig, lazy_rrt
from planning.planners.postprocess import PostprocessConfig, postprocess
from planning.planners.prm import PRMConfig, prm
from planning.planners.rrt_connect import RRTConnectConfig, rrt_connect
from planning.planners.rrt_star import RRTStarConfig, rrt_star
from planning.scene import PlanningProblem

PlannerFn = Callable[[Context, np.random.Generator, Any, str, "int | None"], PlanResult]


@dataclass(frozen=True)
class PlannerSpec:
    """A registered planner.

    Attributes
    ----------
    name : str
        CLI name.
    label : str
        Name as in the paper's tables.
    config : frozen dataclass
        Default settings (each has a ``common`` :class:`~planning.planners.base.CommonConfig`).
    run : callable
        ``run(ctx, rng, config, name, seed) -> PlanResult``.
    """

    name: str
    label: str
    config: Any
    run: PlannerFn


PLANNERS: dict[str, PlannerSpec] = {
    s.name: s
    for s in (
        PlannerSpec("rrt-star", "RRT*", RRTStarConfig(), rrt_star),
        PlannerSpec(
            "improved-rrt-star", "improved RRT*", ImprovedRRTStarConfig(), improved_rrt_star
        ),
        PlannerSpec("prm", "PRM", PRMConfig(), prm),
        PlannerSpec("lazy-prm", "LazyPRM", LazyPRMConfig(), lazy_prm),
        PlannerSpec("rrt-connect", "RRT-Connect", RRTConnectConfig(), rrt_connect),
        PlannerSpec("lazy-rrt", "LazyRRT", LazyRRTConfig(), lazy_rrt),
    )
}
PLANNER_NAMES: tuple[str, ...] = tuple(PLANNERS)


def get_planner(name: str) -> PlannerSpec:
    try:
        return PLANNERS[name]
    except KeyError:
        raise InvalidInputError(
            f"unknown planner {name!r}; expected one of {', '.join(PLANNER_NAMES)}"
        ) from None


def plan(
    problem: PlanningProblem,
    planner: str = "improved-rrt-star",
    seed: int | None = 0,
    config: Any = None,
    postprocessing: PostprocessConfig | None = None,
    rng: np.random.Generator | None = None,
    orientation: str = DEFAULT_ORIENTATION,
) -> PlanResult:
    """Run one planner on ``problem``.

    Parameters
    ----------
    planner : str
        One of :data:`PLANNER_NAMES`.
    seed : int or None
        Seeds ``numpy.random.default_rng`` (ignored when ``rng`` is given): same
        seed, same result.
    config : the planner's config dataclass, optional
        Defaults to the registered one.
    postprocessing : PostprocessConfig, optional
        ``None`` or ``enabled=False``: raw planner output only.
    orientation : {"interpolate", "plan"}
        "interpolate" (the default, the paper's mode): plan the position, the
        rotation slerped by progress along the start-goal axis. "plan": plan
        position and rotation (6-DOF) in the configuration space of
        :mod:`planning.planners.base`. Start == goal position: the direct motion in
        either mode.
    """
    spec = get_planner(planner)
    cfg = spec.config if config is None else config
    if type(cfg) is not type(spec.config):
        raise InvalidInputError(
            f"planner {planner!r} takes a {type(spec.config).__name__}, got {type(cfg).__name__}"
        )
    gen = rng if rng is not None else np.random.default_rng(seed)
    ctx = Context(problem, cfg.common, orientation)
    bad = ctx.end_problems()
    if bad is not None:
        return trivial_result(ctx, planner, seed, bad[0], bad[1])
    blocked = ctx.blocked_end()
    if ctx.span2 <= 1e-18:
        result = pure_rotation_result(ctx, planner, seed)
    elif blocked is not None:
        result = blocked_result(ctx, planner, seed, blocked)
    else:
        result = spec.run(ctx, gen, cfg, planner, seed)
    if (
        postprocessing is None
        or not postprocessing.enabled
        or result.status is not Status.EXACT
        or result.raw is None
    ):
        return result
    t0 = time.perf_counter()
    raw_x = result.raw.configurations
    if raw_x is None:  # a path not built by ctx.summary (pure rotation): positions
        raw_x = ctx.configurations(result.raw.positions_mm)
    pts = postprocess(ctx, raw_x, postprocessing)
    t_post = time.perf_counter() - t0
    return dataclasses.replace(
        result,
        path=ctx.summary(pts),
        postprocessed=True,
        postprocess_time_s=t_post,
        time_s=result.plan_time_s + t_post,
        states_checked=ctx.validator.states_checked,
        motions_checked=ctx.validator.motions_checked,
    )
