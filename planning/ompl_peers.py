"""OMPL's planners as benchmark peers, on the same validity checker (optional).

Needs the ``ompl`` package (PyPI, the ``bench`` extra); :func:`ompl_available`
says whether it imports, and nothing here imports it at module load.

The peers plan the position of the reference point in the workspace box (an OMPL
``RealVectorStateSpace(3)``) with the rotation coupled to progress exactly as the
hexaplan planners do (:mod:`planning.planners.base`); OMPL's state validity
checker and motion validator are :meth:`Context.states_valid` and
:meth:`Context.motions_valid` (the exact point model plus the certified/sampled
kinematic check), and the objective is path length. Each peer gets a fixed wall
time budget (``time_budget_s``): the asymptotically optimal ones (RRTstar,
InformedRRTstar, BITstar) and PRM use all of it; RRTConnect stops at its first
solution. OMPL's random seed can be set once per process only, so peer runs are
not bit-reproducible per seed.
"""

from __future__ import annotations

import atexit
import importlib.util
import os
import time
from typing import Any

import numpy as np

from planning.planners.base import CommonConfig, Context, PlanResult, Status, finish, trivial_result
from planning.planners.postprocess import PostprocessConfig, postprocess
from planning.scene import PlanningProblem

OMPL_PLANNERS: tuple[str, ...] = ("RRTstar", "InformedRRTstar", "BITstar", "PRM", "RRTConnect")
"""OMPL geometric planners run as peers (names as in ``ompl.geometric``)."""

_seeded = False


def ompl_available() -> bool:
    """Whether the ``ompl`` Python package can be imported."""
    return importlib.util.find_spec("ompl") is not None


def _quiet_exit() -> None:  # pragma: no cover - runs at interpreter exit
    # nanobind reports the Python-subclassed motion validator as "leaked" at exit;
    # that noise is not an error of the run, so stderr is closed just before exit.
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
    except OSError:
        pass


def plan_ompl(
    problem: PlanningProblem,
    planner: str,
    seed: int | None = 0,
    time_budget_s: float = 0.1,
    postprocessing: PostprocessConfig | None = None,
    common: CommonConfig | None = None,
) -> PlanResult:
    """Run OMPL planner ``planner`` (one of :data:`OMPL_PLANNERS`) on ``problem``.

    Raises
    ------
    ImportError
        When ``ompl`` is not installed (check :func:`ompl_available` first).
    """
    global _seeded
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    if planner not in OMPL_PLANNERS:
        raise ValueError(f"unknown OMPL peer {planner!r}; expected one of {OMPL_PLANNERS}")
    ou.setLogLevel(ou.LOG_NONE)
    if not _seeded:
        ou.RNG.setSeed(int(seed or 0) + 1)
        _seeded = True
        atexit.register(_quiet_exit)
    ctx = Context(problem, common or CommonConfig())
    name = f"ompl-{planner}"
    bad = ctx.end_problems()
    if bad is not None:
        return trivial_result(ctx, name, seed, bad[0], bad[1])

    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(ctx.low[i]))
        bounds.setHigh(i, float(ctx.high[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    def xyz(s: Any) -> np.ndarray:
        return np.array([s[0], s[1], s[2]], dtype=float)

    def state_valid(s: Any) -> bool:
        return bool(ctx.states_valid(xyz(s)[None])[0])

    class _Motion(ob.MotionValidator):  # type: ignore[misc]
        def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:
            a, b = xyz(s1)[None], xyz(s2)[None]
            return bool(ctx.motions_valid(a, ctx.progress(a), b, ctx.progress(b))[0])

    ss.setStateValidityChecker(state_valid)
    motion = _Motion(si)
    si.setMotionValidator(motion)
    start = space.allocState()
    goal = space.allocState()
    for i in range(3):
        start[i] = float(ctx.start_mm[i])
        goal[i] = float(ctx.goal_mm[i])
    ss.setStartAndGoalStates(start, goal, 1e-9)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, planner)(si))
    t0 = time.perf_counter()
    ss.solve(float(time_budget_s))
    elapsed = time.perf_counter() - t0
    exact = bool(ss.haveExactSolutionPath())
    if ss.haveSolutionPath():
        path = ss.getSolutionPath()
        pts = np.array([xyz(path.getState(k)) for k in range(path.getStateCount())])
        pts[0] = ctx.start_mm
        if exact:
            pts[-1] = ctx.goal_mm
    else:
        pts = ctx.start_mm[None]
    data = ob.PlannerData(si)
    ss.getPlannerData(data)
    total = int(data.numVertices())
    edges = []
    for v in range(total):
        pv = xyz(data.getVertex(v).getState())
        for w in data.getEdges(v) if hasattr(data, "getEdges") else []:
            edges.append((pv, xyz(data.getVertex(int(w)).getState())))
    status = Status.EXACT if exact else Status.TIMEOUT
    reason = f"OMPL {planner}, {time_budget_s:g} s budget, {elapsed:.3f} s used"
    result = finish(
        ctx,
        name,
        seed,
        status,
        reason,
        ctx.summary(pts),
        total_nodes=total,
        iterations=0,
        edges_mm=np.asarray(edges, dtype=float).reshape(-1, 2, 3),
    )
    if postprocessing is not None and postprocessing.enabled and exact:
        import dataclasses

        t1 = time.perf_counter()
        post = postprocess(ctx, pts, postprocessing)
        t_post = time.perf_counter() - t1
        result = dataclasses.replace(
            result,
            path=ctx.summary(post),
            postprocessed=True,
            postprocess_time_s=t_post,
            time_s=result.plan_time_s + t_post,
            states_checked=ctx.validator.states_checked,
            motions_checked=ctx.validator.motions_checked,
        )
    del motion, ss
    return result
