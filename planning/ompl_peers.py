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

Planned orientation (``orientation="plan"``, the 6-DOF mode): the peers plan in a
6-D ``RealVectorStateSpace`` with the chart ``x = [p_mm, r * rotvec(R_start^T R)]``
(``r`` = ``rotation_weight_mm_per_rad``, the metric weight: one radian of rotation
counts as ``r`` mm; default the fragment radius, else
:data:`planning.pose.ROTATION_WEIGHT_MM_PER_RAD`), so ``R = R_start exp(x[3:] / r)``
and the start is ``[p_start, 0]``. The rotation coordinates are bounded by
``r * pi`` (every rotation has a rotation vector of norm <= pi). A motion is the
straight line in the chart, checked by
:meth:`~planning.validity.MotionValidator.check_sampled` with the rotation at each
sample from the chart; its rotation bound is ``|dx[3:]| / r``, which bounds the
angle travelled (the exponential map's differential has norm <= 1). The objective
is OMPL's path length in the chart. Post-processing is OMPL's own
``PathSimplifier.simplifyMax`` (hexaplan's post-processing works on coupled-rotation
paths); the reported ``path_length_mm`` stays translational, with ``rotation_deg``
beside it.
"""

from __future__ import annotations

import atexit
import importlib.util
import os
import time
from typing import Any

import numpy as np

from planning.planners.base import (
    CommonConfig,
    Context,
    PathSummary,
    PlanResult,
    Status,
    finish,
    trivial_result,
)
from planning.planners.postprocess import PostprocessConfig, postprocess
from planning.pose import ROTATION_WEIGHT_MM_PER_RAD
from planning.scene import PlanningProblem
from planning.units import FloatArray

ORIENTATIONS: tuple[str, ...] = ("interpolate", "plan")
"""``interpolate``: rotation coupled to progress (the paper's mode); ``plan``: 6-D."""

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


def default_rotation_weight_mm_per_rad(problem: PlanningProblem) -> float:
    """The 6-D chart's weight ``r``: the fragment radius, else the pose metric's default."""
    frag = problem.scene.fragment
    return float(frag.radius_mm) if frag is not None else ROTATION_WEIGHT_MM_PER_RAD


def matrices_from_rotvecs(v_rad: FloatArray) -> FloatArray:
    """``(N, 3, 3)`` rotation matrices of rotation vectors ``(N, 3)`` (rad), Rodrigues."""
    v = np.asarray(v_rad, dtype=float).reshape(-1, 3)
    th = np.linalg.norm(v, axis=1)
    safe = np.where(th > 1e-12, th, 1.0)
    k = v / safe[:, None]
    kx = np.zeros((v.shape[0], 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx[:, 1, 0], kx[:, 2, 0], kx[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s = np.where(th > 1e-12, np.sin(th), 0.0)[:, None, None]
    c = np.where(th > 1e-12, 1.0 - np.cos(th), 0.0)[:, None, None]
    return np.asarray(np.eye(3)[None] + s * kx + c * (kx @ kx), dtype=float)


def rotvec_from_matrix(r: FloatArray) -> FloatArray:
    """``(3,)`` rotation vector (rad, norm <= pi) of one rotation matrix."""
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_matrix(np.asarray(r, dtype=float)).as_rotvec(), dtype=float)


def plan_ompl(
    problem: PlanningProblem,
    planner: str,
    seed: int | None = 0,
    time_budget_s: float = 0.1,
    postprocessing: PostprocessConfig | None = None,
    common: CommonConfig | None = None,
    orientation: str = "interpolate",
    rotation_weight_mm_per_rad: float | None = None,
) -> PlanResult:
    """Run OMPL planner ``planner`` (one of :data:`OMPL_PLANNERS`) on ``problem``.

    Parameters
    ----------
    orientation : {"interpolate", "plan"}
        ``interpolate``: 3-D, rotation coupled to progress; ``plan``: 6-D chart (see the
        module docstring).
    rotation_weight_mm_per_rad : float, optional
        The 6-D chart's ``r`` (default :func:`default_rotation_weight_mm_per_rad`).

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
    if orientation not in ORIENTATIONS:
        raise ValueError(f"orientation {orientation!r} must be one of {ORIENTATIONS}")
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
    if orientation == "plan":
        weight = (
            default_rotation_weight_mm_per_rad(problem)
            if rotation_weight_mm_per_rad is None
            else float(rotation_weight_mm_per_rad)
        )
        if not (np.isfinite(weight) and weight > 0.0):
            raise ValueError(f"rotation_weight_mm_per_rad must be > 0, got {weight}")
        return _plan_ompl_6d(ctx, planner, name, seed, time_budget_s, postprocessing, weight)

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


def _plan_ompl_6d(
    ctx: Context,
    planner: str,
    name: str,
    seed: int | None,
    time_budget_s: float,
    postprocessing: PostprocessConfig | None,
    weight: float,
) -> PlanResult:
    """The 6-D (planned orientation) run of :func:`plan_ompl`."""
    import dataclasses

    from ompl import base as ob
    from ompl import geometric as og

    r_start = np.array(ctx.problem.start.rotation, dtype=float)
    r_goal = np.array(ctx.problem.goal.rotation, dtype=float)
    mv = ctx.validator

    def rotations(x: FloatArray) -> FloatArray:
        """``(N, 3, 3)`` rotations of chart points ``(N, 6)``."""
        return np.asarray(r_start[None] @ matrices_from_rotvecs(x[:, 3:] / weight), dtype=float)

    space = ob.RealVectorStateSpace(6)
    bounds = ob.RealVectorBounds(6)
    for i in range(3):
        bounds.setLow(i, float(ctx.low[i]))
        bounds.setHigh(i, float(ctx.high[i]))
        bounds.setLow(3 + i, -weight * np.pi)
        bounds.setHigh(3 + i, weight * np.pi)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    def vec(s: Any) -> FloatArray:
        return np.array([s[i] for i in range(6)], dtype=float)

    def state_valid(s: Any) -> bool:
        x = vec(s)[None]
        return bool(mv.states.valid_mask(x[:, :3], rotations(x))[0])

    class _Motion(ob.MotionValidator):  # type: ignore[misc]
        def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:
            a, b = vec(s1)[None], vec(s2)[None]

            def rotations_at(sub: np.ndarray, owner: np.ndarray, frac: FloatArray) -> FloatArray:
                return rotations(a + frac[:, None] * (b - a))

            angle = np.linalg.norm(b[:, 3:] - a[:, 3:], axis=1) / weight
            return bool(mv.check_sampled(a[:, :3], b[:, :3], angle, rotations_at)[0])

    ss.setStateValidityChecker(state_valid)
    motion = _Motion(si)
    si.setMotionValidator(motion)
    start, goal = space.allocState(), space.allocState()
    x_start = np.concatenate([ctx.start_mm, np.zeros(3)])
    x_goal = np.concatenate([ctx.goal_mm, weight * rotvec_from_matrix(r_start.T @ r_goal)])
    for i in range(6):
        start[i] = float(x_start[i])
        goal[i] = float(x_goal[i])
    ss.setStartAndGoalStates(start, goal, 1e-9)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, planner)(si))
    t0 = time.perf_counter()
    ss.solve(float(time_budget_s))
    elapsed = time.perf_counter() - t0
    exact = bool(ss.haveExactSolutionPath())

    def summary(path: Any) -> PathSummary:
        x = np.array([vec(path.getState(k)) for k in range(path.getStateCount())])
        x[0] = x_start
        if exact:
            x[-1] = x_goal
        rots = rotations(x)
        rots[0] = r_start
        if exact:
            rots[-1] = r_goal
        return PathSummary.of(x[:, :3], rots)

    if ss.haveSolutionPath():
        path = ss.getSolutionPath()
        raw = summary(path)
    else:
        path = None
        raw = PathSummary.of(ctx.start_mm[None], r_start[None])
    data = ob.PlannerData(si)
    ss.getPlannerData(data)
    total = int(data.numVertices())
    status = Status.EXACT if exact else Status.TIMEOUT
    reason = f"OMPL {planner} (6-D chart, r {weight:g} mm/rad), {time_budget_s:g} s budget, "
    reason += f"{elapsed:.3f} s used"
    result = finish(
        ctx,
        name,
        seed,
        status,
        reason,
        raw,
        total_nodes=total,
        iterations=0,
        edges_mm=np.zeros((0, 2, 3)),
    )
    if postprocessing is not None and postprocessing.enabled and exact and path is not None:
        t1 = time.perf_counter()
        og.PathSimplifier(si).simplifyMax(path)
        post = summary(path)
        t_post = time.perf_counter() - t1
        result = dataclasses.replace(
            result,
            path=post,
            postprocessed=True,
            postprocess_time_s=t_post,
            time_s=result.plan_time_s + t_post,
            states_checked=mv.states_checked,
            motions_checked=mv.motions_checked,
        )
    del motion, ss
    return result
