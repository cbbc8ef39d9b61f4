"""What every planner shares: the problem context, sampling, nearest neighbours,
steering, validity, path extraction, metrics and the typed result.

States, orientation and metric
------------------------------
A planner state is a full platform pose. The planners here plan the position
of the fragment reference point and *couple the rotation to progress*: a state
at position ``p`` has progress ``lam(p) = clip((p - p_start) . (p_goal - p_start)
/ |p_goal - p_start|^2, 0, 1)`` and rotation ``R(lam) = R_start exp(lam log(R_start^T
R_goal))`` -- the point at ``lam`` on the geodesic (slerp) from the start to the goal
rotation. ``R(0)`` and ``R(1)`` are the start and goal rotations, so paths begin
and end exactly at the start and goal poses. An edge interpolates position
linearly and rotation by slerp between its end rotations; as both ends lie on
the one geodesic, the slerp is ``R`` at the linearly interpolated progress, which
is how edges are sampled. The rotation of an edge is ``Theta |lam_b - lam_a|``
(``Theta`` the start-goal angle), so a path that never moves backwards along the
start-goal axis rotates exactly ``Theta`` in total, monotonically.

Edge cost and nearest-neighbour metric: the pose metric of :mod:`planning.pose`,
``|p_b - p_a| + w Theta |lam_b - lam_a|`` with ``w`` =
``CommonConfig.rotation_weight_mm_per_rad``. Its default here is 0 mm/rad: the
paper optimises translational length, and with the rotation slaved to progress
every monotone path carries the same rotation (``Theta``), so ``w > 0`` (e.g.
:data:`planning.pose.ROTATION_WEIGHT_MM_PER_RAD`, 100 mm/rad) only penalises
moving back along the axis. The reported ``path_length_mm`` is the translational
length (the paper's metric), with ``rotation_deg`` beside it. Every tree or
roadmap edge a planner keeps has passed the
:class:`~planning.validity.MotionValidator` (lazy planners check lazily but
return only checked edges on the path).

Pure position/rotation problems: when the start and goal *positions* coincide
(a pure rotation), progress is undefined; the direct motion is then the only
candidate and is reported as EXACT when valid, otherwise APPROXIMATE at the start.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np

from planning.errors import InvalidInputError
from planning.pose import Pose, rotation_angle_rad
from planning.scene import PlanningProblem
from planning.units import FloatArray
from planning.validity import MotionValidator, Resolution, make_validators


class Status(StrEnum):
    """Outcome of a planning run. Running out of time is an outcome, not an exception."""

    EXACT = "exact"
    """A valid path from the start pose exactly to the goal pose."""
    APPROXIMATE = "approximate"
    """No path to the goal within the attempt budget; the path ends at the closest node."""
    TIMEOUT = "timeout"
    """The time limit was reached first; the path (if any) is as for APPROXIMATE."""
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"


@dataclass(frozen=True)
class CommonConfig:
    """Settings every planner has.

    Attributes
    ----------
    time_limit_s : float in (0, 600]
        Wall-clock budget; on expiry the status is TIMEOUT.
    rotation_weight_mm_per_rad : float in [0, 10^4]
        Weight of rotation in the edge cost and the nearest-neighbour metric
        (default 0: translational length, the paper's metric; see the module docstring).
    translation_resolution_mm : float in (0, 0.5]
    rotation_resolution_deg : float in (0, 0.5]
        Motion-check sampling resolution (see :mod:`planning.validity`).
    """

    time_limit_s: float = 10.0
    rotation_weight_mm_per_rad: float = 0.0
    translation_resolution_mm: float = 0.5
    rotation_resolution_deg: float = 0.5

    def __post_init__(self) -> None:
        _bounded("time_limit_s", self.time_limit_s, 0.0, 600.0, low_open=True)
        _bounded("rotation_weight_mm_per_rad", self.rotation_weight_mm_per_rad, 0.0, 1e4)
        _bounded("translation_resolution_mm", self.translation_resolution_mm, 0.0, 0.5, True)
        _bounded("rotation_resolution_deg", self.rotation_resolution_deg, 0.0, 0.5, True)

    @property
    def resolution(self) -> Resolution:
        return Resolution(
            self.translation_resolution_mm, float(np.deg2rad(self.rotation_resolution_deg))
        )


def _bounded(name: str, value: float, lo: float, hi: float, low_open: bool = False) -> None:
    ok = np.isfinite(value) and (value > lo if low_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if low_open else "["
        raise InvalidInputError(f"{name} = {value} must be in {bracket}{lo:g}, {hi:g}]")


def bounded(name: str, value: float, lo: float, hi: float, low_open: bool = False) -> None:
    """Raise :class:`InvalidInputError` unless ``value`` is finite and within the bounds."""
    _bounded(name, value, lo, hi, low_open)


@dataclass(frozen=True)
class PathSummary:
    """A path and its figures.

    Attributes
    ----------
    positions_mm : (N, 3) float
        Waypoints of the reference point, base frame.
    rotations : (N, 3, 3) float
        ``base_R_platform`` at each waypoint.
    path_length_mm : float
        Translational length (the paper's metric).
    rotation_deg : float
        Sum of the geodesic rotation angles of the edges.
    nodes : int
        Waypoints, start and goal included ("workable nodes").
    """

    positions_mm: FloatArray
    rotations: FloatArray
    path_length_mm: float
    rotation_deg: float
    nodes: int

    @classmethod
    def of(cls, positions_mm: FloatArray, rotations: FloatArray) -> PathSummary:
        p = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
        r = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
        length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0
        angle = float(rotation_angle_rad(r[:-1], r[1:]).sum()) if len(r) > 1 else 0.0
        return cls(p, r, length, float(np.rad2deg(angle)), int(p.shape[0]))

    @property
    def waypoints(self) -> list[Pose]:
        return [Pose(p, r) for p, r in zip(self.positions_mm, self.rotations, strict=True)]


@dataclass(frozen=True)
class PlanResult:
    """Typed outcome of one planning run.

    Attributes
    ----------
    planner : str
    status : Status
    reason : str
        Why the status is what it is (which obstacle, rod or hinge for invalid ends).
    seed : int or None
    path : PathSummary or None
        The returned path (post-processed when post-processing ran). ``None`` for
        invalid start or goal.
    raw : PathSummary or None
        The planner's own path before post-processing.
    total_nodes : int
        Tree or roadmap vertices created (start and goal included).
    states_checked, motions_checked : int
        Validator counters (post-processing included).
    time_s : float
        Wall time, post-processing included; ``plan_time_s`` is without it.
    plan_time_s, postprocess_time_s : float
    iterations : int
        Sampling iterations (attempts) used.
    edges_mm : (E, 2, 3) float
        Tree or roadmap edges (for the 3D view), base frame.
    resolution : Resolution
        Motion-check resolution used.
    """

    planner: str
    status: Status
    reason: str
    seed: int | None
    path: PathSummary | None
    raw: PathSummary | None
    total_nodes: int
    states_checked: int
    motions_checked: int
    time_s: float
    plan_time_s: float
    postprocess_time_s: float
    iterations: int
    edges_mm: FloatArray
    resolution: Resolution
    postprocessed: bool = False

    @property
    def solved(self) -> bool:
        return self.status is Status.EXACT

    @property
    def path_length_mm(self) -> float:
        return self.path.path_length_mm if self.path is not None else float("nan")

    @property
    def rotation_deg(self) -> float:
        return self.path.rotation_deg if self.path is not None else float("nan")

    @property
    def path_nodes(self) -> int:
        """Nodes of the planner's own (raw) path: the paper's "workable nodes"."""
        return self.raw.nodes if self.raw is not None else 0

    @property
    def node_utilization(self) -> float:
        """Raw path nodes / total nodes (fraction; the paper reports it in %)."""
        return self.path_nodes / self.total_nodes if self.total_nodes else 0.0


class Planner(Protocol):
    """A planner: ``plan(problem, rng) -> PlanResult`` with its frozen config bound."""

    def __call__(self, problem: PlanningProblem, rng: np.random.Generator) -> PlanResult: ...


# ---------------------------------------------------------------------- context


def _skew(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass
class Context:
    """Per-run machinery shared by the planners (not thread-safe; one per run).

    Attributes
    ----------
    problem : PlanningProblem
    validator : MotionValidator
    weight : float
        ``rotation_weight_mm_per_rad``.
    """

    problem: PlanningProblem
    config: CommonConfig
    validator: MotionValidator = field(init=False)
    t0: float = field(default_factory=time.perf_counter)

    def __post_init__(self) -> None:
        self.validator = make_validators(self.problem.scene, self.config.resolution)
        s, g = self.problem.start, self.problem.goal
        self.start_mm = np.array(s.position_mm, dtype=float)
        self.goal_mm = np.array(g.position_mm, dtype=float)
        self.delta_mm = self.goal_mm - self.start_mm
        self.span2 = float(self.delta_mm @ self.delta_mm)
        self.axis = self.delta_mm / np.sqrt(self.span2) if self.span2 > 0 else np.zeros(3)
        # geodesic R(lam) = R_s (I + sin(lam Th) K + (1 - cos(lam Th)) K^2)
        rel = s.rotation.T @ g.rotation
        self.theta = float(rotation_angle_rad(s.rotation, g.rotation))
        if self.theta > 1e-12:
            w = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
            if np.linalg.norm(w) < 1e-9:  # theta ~ pi: axis from the symmetric part
                sym = (rel + np.eye(3)) / 2.0
                col = int(np.argmax(np.diag(sym)))
                w = sym[:, col]
            k = _skew(w / np.linalg.norm(w))
        else:
            k = np.zeros((3, 3))
        self._rk = s.rotation @ k
        self._rk2 = s.rotation @ k @ k
        self._r0 = np.array(s.rotation, dtype=float)
        self.weight = self.config.rotation_weight_mm_per_rad
        ws = self.problem.scene.workspace
        self.low = np.array(ws.low_mm, dtype=float)
        self.high = np.array(ws.high_mm, dtype=float)
        self.deadline = self.t0 + self.config.time_limit_s

    # ---- states
    def goal_tolerance_mm(self, configured_mm: float | None) -> float:
        """The stop radius u: a planner's configured value, else the scene's."""
        return self.problem.scene.goal_tolerance_mm if configured_mm is None else configured_mm

    def progress(self, p: FloatArray) -> FloatArray:
        """``(N,)`` progress ``lam`` of positions ``(N, 3)``."""
        if self.span2 <= 0.0:
            return np.zeros(p.shape[0])
        lam = ((p - self.start_mm) @ self.delta_mm) / self.span2
        return np.asarray(np.minimum(np.maximum(lam, 0.0), 1.0), dtype=float)

    def rotations(self, lam: FloatArray) -> FloatArray:
        """``(N, 3, 3)`` rotations at progress ``lam`` (exact start/goal rotation at 0/1)."""
        phi = np.asarray(lam, dtype=float) * self.theta
        out = (
            self._r0[None]
            + np.sin(phi)[:, None, None] * self._rk[None]
            + (1.0 - np.cos(phi))[:, None, None] * self._rk2[None]
        )
        out[lam <= 0.0] = self.problem.start.rotation
        out[lam >= 1.0] = self.problem.goal.rotation
        return np.asarray(out, dtype=float)

    def metric(
        self, p: FloatArray, lam: FloatArray | float, q: FloatArray, lq: FloatArray | float
    ) -> FloatArray:
        """Pose-metric distances between states (broadcasting), mm."""
        d = np.sqrt(((p - q) ** 2).sum(axis=-1))
        return np.asarray(d + (self.weight * self.theta) * np.abs(lam - lq), dtype=float)

    def states_valid(self, p: FloatArray) -> np.ndarray:
        """``(N,)`` bool validity of positions (with their coupled rotations)."""
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        return self.validator.states.valid_mask(p, self.rotations(self.progress(p)))

    def motions_valid(
        self,
        p0: FloatArray,
        lam0: FloatArray | float,
        p1: FloatArray,
        lam1: FloatArray | float,
    ) -> np.ndarray:
        """``(M,)`` bool validity of motions between states (continuous check)."""
        p0 = np.asarray(p0, dtype=float).reshape(-1, 3)
        p1 = np.asarray(p1, dtype=float).reshape(-1, 3)
        l0 = np.broadcast_to(np.asarray(lam0, dtype=float).reshape(-1), (p0.shape[0],))
        l1 = np.broadcast_to(np.asarray(lam1, dtype=float).reshape(-1), (p0.shape[0],))
        if p1.shape[0] != p0.shape[0]:
            p1 = np.broadcast_to(p1, p0.shape)
        if p0.shape[0] == 0:
            return np.zeros(0, dtype=bool)

        def rotations_at(sub: np.ndarray, owner: np.ndarray, frac: FloatArray) -> FloatArray:
            a = l0[sub][owner]
            return self.rotations(a + frac * (l1[sub][owner] - a))

        return self.validator.check_sampled(
            np.ascontiguousarray(p0),
            np.ascontiguousarray(p1),
            self.theta * np.abs(l1 - l0),
            rotations_at,
        )

    def sample_uniform(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, 3)`` positions uniform in the workspace box."""
        return np.asarray(rng.uniform(self.low, self.high, size=(n, 3)), dtype=float)

    def timed_out(self) -> bool:
        return time.perf_counter() > self.deadline

    # ---- ends
    def end_problems(self) -> tuple[Status, str] | None:
        """INVALID_START / INVALID_GOAL with the reason, or ``None`` when both are valid."""
        sv = self.validator.states
        for status, pose, where in (
            (Status.INVALID_START, self.problem.start, "the start pose"),
            (Status.INVALID_GOAL, self.problem.goal, "the goal pose"),
        ):
            why = sv.reasons(pose, where)
            if why:
                return status, "; ".join(why)
        return None

    def summary(self, positions_mm: FloatArray) -> PathSummary:
        """Path figures of positions with their coupled rotations (ends pinned exactly)."""
        p = np.array(positions_mm, dtype=float).reshape(-1, 3)
        r = self.rotations(self.progress(p))
        if p.shape[0]:
            if np.array_equal(p[0], self.start_mm):
                r[0] = self.problem.start.rotation
            if np.array_equal(p[-1], self.goal_mm):
                r[-1] = self.problem.goal.rotation
        return PathSummary.of(p, r)


def extract_path(parent: np.ndarray, leaf: int) -> list[int]:
    """Node indices from the root (parent ``-1``) to ``leaf``."""
    out = [leaf]
    while parent[out[-1]] >= 0:
        out.append(int(parent[out[-1]]))
        if len(out) > parent.shape[0]:  # pragma: no cover - a cycle is a bug
            raise RuntimeError("cycle in the tree")
    return out[::-1]


def tree_edges(positions: FloatArray, parent: np.ndarray, n: int) -> FloatArray:
    """``(E, 2, 3)`` parent-child segments of the first ``n`` tree nodes."""
    idx = np.flatnonzero(parent[:n] >= 0)
    return np.stack([positions[parent[idx]], positions[idx]], axis=1).reshape(-1, 2, 3)


def trivial_result(
    ctx: Context, name: str, seed: int | None, status: Status, reason: str
) -> PlanResult:
    """A result without a path (invalid start or goal)."""
    t = time.perf_counter() - ctx.t0
    return PlanResult(
        planner=name,
        status=status,
        reason=reason,
        seed=seed,
        path=None,
        raw=None,
        total_nodes=0,
        states_checked=ctx.validator.states_checked,
        motions_checked=ctx.validator.motions_checked,
        time_s=t,
        plan_time_s=t,
        postprocess_time_s=0.0,
        iterations=0,
        edges_mm=np.zeros((0, 2, 3)),
        resolution=ctx.validator.resolution,
    )


def pure_rotation_result(ctx: Context, name: str, seed: int | None) -> PlanResult:
    """Start and goal positions coincide: the direct motion or nothing."""
    s, g = ctx.problem.start, ctx.problem.goal
    ok = bool(ctx.validator.check_motion(s, g))
    pts = np.stack([ctx.start_mm, ctx.goal_mm]) if ok else ctx.start_mm[None]
    rots = np.stack([s.rotation, g.rotation]) if ok else s.rotation[None]
    summary = PathSummary.of(pts, rots)
    return finish(
        ctx,
        name,
        seed,
        Status.EXACT if ok else Status.APPROXIMATE,
        "pure rotation: direct motion" if ok else "pure rotation: the direct motion is invalid",
        summary,
        total_nodes=2 if ok else 1,
        iterations=1,
        edges_mm=pts[None] if ok else np.zeros((0, 2, 3)),
    )


def finish(
    ctx: Context,
    name: str,
    seed: int | None,
    status: Status,
    reason: str,
    raw: PathSummary,
    total_nodes: int,
    iterations: int,
    edges_mm: FloatArray,
) -> PlanResult:
    """Assemble the result of a run that produced a path."""
    t = time.perf_counter() - ctx.t0
    return PlanResult(
        planner=name,
        status=status,
        reason=reason,
        seed=seed,
        path=raw,
        raw=raw,
        total_nodes=total_nodes,
        states_checked=ctx.validator.states_checked,
        motions_checked=ctx.validator.motions_checked,
        time_s=t,
        plan_time_s=t,
        postprocess_time_s=0.0,
        iterations=iterations,
        edges_mm=np.asarray(edges_mm, dtype=float).reshape(-1, 2, 3),
        resolution=ctx.validator.resolution,
    )


# ------------------------------------------------------------------------- tree


class Tree:
    """Growable tree of states (positions, progress, parent, cost) in preallocated arrays.

    Nearest-neighbour and radius queries are vectorised numpy over the live nodes
    (a few thousand at most here), never a Python loop over nodes.
    """

    def __init__(self, ctx: Context, root: FloatArray, capacity: int = 1024) -> None:
        self.ctx = ctx
        self.pos = np.empty((capacity, 3))
        self.lam = np.empty(capacity)
        self.parent = np.full(capacity, -1, dtype=int)
        self.cost = np.zeros(capacity)
        self.children: list[list[int]] = []
        self.n = 0
        self.add(root, float(ctx.progress(root[None])[0]), -1, 0.0)

    def _grow(self) -> None:
        cap = self.pos.shape[0] * 2
        for name in ("pos", "lam", "cost"):
            old = getattr(self, name)
            new = np.empty((cap, *old.shape[1:]))
            new[: self.n] = old[: self.n]
            setattr(self, name, new)
        par = np.full(cap, -1, dtype=int)
        par[: self.n] = self.parent[: self.n]
        self.parent = par

    def add(self, p: FloatArray, lam: float, parent: int, cost: float) -> int:
        if self.n == self.pos.shape[0]:
            self._grow()
        i = self.n
        self.pos[i] = p
        self.lam[i] = lam
        self.parent[i] = parent
        self.cost[i] = cost
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(i)
        self.n += 1
        return i

    def distances(self, p: FloatArray, lam: float) -> FloatArray:
        return self.ctx.metric(self.pos[: self.n], self.lam[: self.n], p, lam)

    def nearest(self, p: FloatArray, lam: float) -> int:
        return int(np.argmin(self.distances(p, lam)))

    def reparent(self, i: int, new_parent: int, new_cost: float) -> None:
        old = int(self.parent[i])
        if old >= 0:
            self.children[old].remove(i)
        self.parent[i] = new_parent
        self.children[new_parent].append(i)
        delta = new_cost - self.cost[i]
        stack = [i]
        while stack:
            j = stack.pop()
            self.cost[j] += delta
            stack.extend(self.children[j])

    def path_to(self, leaf: int) -> FloatArray:
        return np.asarray(self.pos[extract_path(self.parent, leaf)], dtype=float)

    def edges(self) -> FloatArray:
        return tree_edges(self.pos, self.parent, self.n)
