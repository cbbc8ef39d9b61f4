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

Configuration space (``orientation``)
-------------------------------------
Every planner and the post-processing work on *configurations* ``x``, vectors of
dimension ``Context.dim``; :meth:`Context.poses` maps them to poses.

* ``"interpolate"`` (the paper's mode, the default): ``x = position_mm`` (dim 3),
  the rotation is the progress slerp above. Results are bit-identical to the
  position-only planners this replaced.
* ``"plan"`` (full 6-DOF): ``x = [position_mm, r * rotvec(R_start^T R)]`` (dim 6),
  ``rotvec`` the rotation vector (axis times angle, rad) of the rotation relative to
  the start, ``r`` = ``Context.rotation_metric_mm_per_rad``: the fragment radius when
  the scene has a solid fragment, else ``CommonConfig.rotation_metric_mm_per_rad``
  or :data:`DEFAULT_ROTATION_METRIC_MM_PER_RAD` (10 mm/rad, a typical diaphyseal
  radius). So 1 deg of rotation weighs as ``r pi / 180`` mm, about as far as a
  point of the fragment's surface moves. Motions are straight lines in ``x``:
  position linear, rotation ``R(t) = R_start exp(v0 + t (v1 - v0))`` along the
  rotation-vector chart. The angular velocity of that curve is ``J(v) dv/dt`` with
  ``J`` the Jacobian of the SO(3) exponential, whose operator norm is <= 1 (its
  singular values are 1 along ``v`` and ``|sin(|v|/2) / (|v|/2)| <= 1`` across), so
  the angle swept along a motion is at most ``|v1 - v0|``: the validator's
  Lipschitz certificate and its sampling density, given that figure as the
  motion's angle, stay sound. The chart is used only inside ``|v| < pi``: rotation
  parts are sampled in the box spanned by ``0`` and ``v_goal`` grown by
  ``CommonConfig.rotation_margin_deg`` per component (checked to stay inside the
  ball of radius pi), and steering and post-processing stay in convex hulls of
  such points.

The distance is the Euclidean norm in ``x`` (``sqrt(|dp|^2 + r^2 |dv|^2)`` mm in
"plan"; in "interpolate" ``|dp| + w Theta |dlam|`` as above, Euclidean for the
default ``w = 0``): a metric, straight lines are its geodesics, and it is the
edge cost of RRT* and PRM. In "plan" the RRT* rewiring radius and the PRM
connection radius shrink as ``gamma (log n / n)^(1/d)`` with the ``d``-ball volume
(:meth:`Context.ball_radius`), capped by the configured radius; in "interpolate"
they are the configured constants (the paper's setting).

Docking in "plan": goal-biased steps turn first and then translate
(:meth:`Context.steer_to_goal`), and at a goal in bone contact the post-processing
keeps a pure-translation final approach along the contact normal
(:func:`planning.planners.postprocess.with_docking_tail`): a straight 6-D line into
contact turns the fragment while it touches, which neither the validator's
Lipschitz cone nor the certificate can prove clear.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Literal, Protocol

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.special import gamma as gamma_fn

from planning.collision import fibonacci_directions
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
    rotation_metric_mm_per_rad : float in (0, 10^4] or None
        Orientation "plan": the weight ``r`` of the rotation part of a configuration
        (see the module docstring). ``None``: the fragment radius when the scene has a
        fragment, else :data:`DEFAULT_ROTATION_METRIC_MM_PER_RAD`.
    rotation_margin_deg : float in [0, 60]
        Orientation "plan": the rotation-vector sampling box is the box spanned by the
        start (0) and the goal rotation vector, grown by this much per component.
    """

    time_limit_s: float = 10.0
    rotation_weight_mm_per_rad: float = 0.0
    translation_resolution_mm: float = 0.5
    rotation_resolution_deg: float = 0.5
    rotation_metric_mm_per_rad: float | None = None
    rotation_margin_deg: float = 15.0

    def __post_init__(self) -> None:
        _bounded("time_limit_s", self.time_limit_s, 0.0, 600.0, low_open=True)
        _bounded("rotation_weight_mm_per_rad", self.rotation_weight_mm_per_rad, 0.0, 1e4)
        _bounded("translation_resolution_mm", self.translation_resolution_mm, 0.0, 0.5, True)
        _bounded("rotation_resolution_deg", self.rotation_resolution_deg, 0.0, 0.5, True)
        if self.rotation_metric_mm_per_rad is not None:
            _bounded("rotation_metric_mm_per_rad", self.rotation_metric_mm_per_rad, 0.0, 1e4, True)
        _bounded("rotation_margin_deg", self.rotation_margin_deg, 0.0, 60.0)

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
    configurations : (N, dim) float or None
        The planner's configurations of the waypoints (:class:`Context`), when the
        path came from a planning context: positions in orientation "interpolate",
        position and weighted rotation vector in "plan".
    """

    positions_mm: FloatArray
    rotations: FloatArray
    path_length_mm: float
    rotation_deg: float
    nodes: int
    configurations: FloatArray | None = field(default=None, compare=False)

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


Orientation = Literal["interpolate", "plan"]
ORIENTATIONS: tuple[str, ...] = ("interpolate", "plan")
DEFAULT_ORIENTATION = "interpolate"
"""The default: the paper's mode (see the module docstring, and the comparison on
the paper case in :mod:`planning.planners.registry`)."""
DEFAULT_ROTATION_METRIC_MM_PER_RAD = 10.0
"""Rotation weight ``r`` in orientation "plan" without a fragment (mm per rad)."""
BLOCKED_SPHERE_MM = 0.1
"""Radius of the spheres about the start and the goal of :meth:`Context.blocked_end` (mm;
below every planner's step and goal tolerance)."""
BLOCKED_DIRECTIONS = 400
"""Positions checked on each sphere of :meth:`Context.blocked_end` (~10 deg apart)."""
BLOCKED_DENSE = 2000
"""Lattice points of :meth:`Context.blocked_end`'s last round, before an end is reported
blocked (~4.5 deg apart), besides its rings (:data:`BLOCKED_RING_ELEVATIONS_DEG`)."""
BLOCKED_RING_ELEVATIONS_DEG = (0.25, 1.0, 3.0, -0.25, -1.0, -3.0)
"""Elevations (deg) from the plane through the end normal to the start-goal axis of the
last round's rings of 360 directions. Beyond an end its rotation is held, so a thin valid
wedge can begin at that plane (e.g. a docking approach just steeper than the bone margin's
taper); the plane itself is left out: a fragment in contact with a face in the end's
rotation slides in it (contact counts as clear), a set without volume that no sampling
planner's step lands in (``docking_6dof_case`` and ``sixdof_tilt``: valid in the plane at
0.1-1 mm, invalid 0.1 deg above or below it)."""
_BLOCKED_SPHERE = fibonacci_directions(BLOCKED_DIRECTIONS)
_BLOCKED_COARSE = fibonacci_directions(BLOCKED_DIRECTIONS // 8)
_BLOCKED_DENSE = fibonacci_directions(BLOCKED_DENSE)


def unit_ball_volume(d: int) -> float:
    """Volume of the unit ball in ``d`` dimensions, ``pi^(d/2) / Gamma(d/2 + 1)``."""
    return float(np.pi ** (d / 2.0) / gamma_fn(d / 2.0 + 1.0))


@dataclass
class Context:
    """Per-run machinery shared by the planners (not thread-safe; one per run).

    Works on configurations ``x`` of dimension ``dim`` (see the module docstring).

    Attributes
    ----------
    problem : PlanningProblem
    config : CommonConfig
    orientation : {"interpolate", "plan"}
    validator : MotionValidator
    weight : float
        ``rotation_weight_mm_per_rad`` (orientation "interpolate").
    dim : int
        3 ("interpolate") or 6 ("plan").
    start_x, goal_x : (dim,) float
        Start and goal configurations.
    low_x, high_x : (dim,) float
        Sampling box of configurations (position part: the workspace box).
    rotation_metric_mm_per_rad : float
        ``r`` of orientation "plan" (``nan`` in "interpolate").
    """

    problem: PlanningProblem
    config: CommonConfig
    orientation: str = DEFAULT_ORIENTATION
    validator: MotionValidator = field(init=False)
    t0: float = field(default_factory=time.perf_counter)

    def __post_init__(self) -> None:
        if self.orientation not in ORIENTATIONS:
            raise InvalidInputError(
                f"orientation {self.orientation!r}: expected one of {', '.join(ORIENTATIONS)}"
            )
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
            w = np.zeros(3)
        self._rk = s.rotation @ k
        self._rk2 = s.rotation @ k @ k
        # the fragment's axis (platform z) turns at sin(beta) of the rotation rate along
        # the geodesic, beta the angle between its (body-frame) axis k and platform z
        self.axis_turn = float(np.hypot(k[2, 1], k[0, 2])) if self.theta > 1e-12 else 0.0
        self._r0 = np.array(s.rotation, dtype=float)
        # the platform z axis along the interpolated rotation (the shared-end screen)
        self._z_terms = tuple(
            tuple(float(v) for v in m[:, 2]) for m in (self._r0, self._rk, self._rk2)
        )
        self._z_start = tuple(float(v) for v in s.rotation[:, 2])
        self._z_goal = tuple(float(v) for v in g.rotation[:, 2])
        self.weight = self.config.rotation_weight_mm_per_rad
        ws = self.problem.scene.workspace
        self.low = np.array(ws.low_mm, dtype=float)
        self.high = np.array(ws.high_mm, dtype=float)
        self.deadline = self.t0 + self.config.time_limit_s
        self.planned = self.orientation == "plan"
        if not self.planned:
            self.dim = 3
            self.rotation_metric_mm_per_rad = float("nan")
            self.start_x = self.start_mm.copy()
            self.goal_x = self.goal_mm.copy()
            self.low_x, self.high_x = self.low.copy(), self.high.copy()
            return
        self.dim = 6
        frag = self.problem.scene.fragment
        r = self.config.rotation_metric_mm_per_rad
        if r is None:
            r = frag.radius_mm if frag is not None else DEFAULT_ROTATION_METRIC_MM_PER_RAD
        self.rotation_metric_mm_per_rad = float(r)
        v_goal = np.asarray(Rotation.from_matrix(rel).as_rotvec(), dtype=float)
        margin = float(np.deg2rad(self.config.rotation_margin_deg))
        v_lo = np.minimum(v_goal, 0.0) - margin
        v_hi = np.maximum(v_goal, 0.0) + margin
        corner = np.maximum(np.abs(v_lo), np.abs(v_hi))
        if float(np.linalg.norm(corner)) >= np.pi - 1e-6:
            raise InvalidInputError(
                f"orientation 'plan': the rotation sampling box (start-goal angle "
                f"{np.rad2deg(self.theta):.1f} deg, margin {self.config.rotation_margin_deg:g} "
                f"deg) reaches {np.rad2deg(np.linalg.norm(corner)):.1f} deg from the start "
                f"rotation; the rotation-vector chart needs < 180 deg (lower "
                f"rotation_margin_deg)"
            )
        self.start_x = np.concatenate([self.start_mm, np.zeros(3)])
        self.goal_x = np.concatenate([self.goal_mm, r * v_goal])
        self.low_x = np.concatenate([self.low, r * v_lo])
        self.high_x = np.concatenate([self.high, r * v_hi])

    # ---- configurations
    def positions(self, x: FloatArray) -> FloatArray:
        """``(..., 3)`` position part of configurations ``(..., dim)``."""
        return np.asarray(np.asarray(x, dtype=float)[..., :3], dtype=float)

    def configurations(self, positions_mm: FloatArray) -> FloatArray:
        """``(N, dim)`` configurations at positions ``(N, 3)`` on the interpolated
        (progress-slerp) orientation: ``x = p`` in "interpolate", and in "plan" ``p``
        with the rotation vector of the coupled rotation (e.g. to seed a 6-D plan
        with a 3-D path)."""
        p = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
        if not self.planned:
            return p.copy()
        rel = np.swapaxes(self._r0, -1, -2)[None] @ self.rotations(self.progress(p))
        v = Rotation.from_matrix(rel).as_rotvec().reshape(-1, 3)
        return np.concatenate([p, self.rotation_metric_mm_per_rad * v], axis=1)

    def _chart_rotations(self, xr: FloatArray) -> FloatArray:
        v = np.asarray(xr, dtype=float).reshape(-1, 3) / self.rotation_metric_mm_per_rad
        rel = Rotation.from_rotvec(v).as_matrix().reshape(-1, 3, 3)
        return np.asarray(self._r0[None] @ rel, dtype=float)

    def poses(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Poses of configurations.

        Parameters
        ----------
        x : (N, dim) float

        Returns
        -------
        positions_mm : (N, 3) float
            Base frame.
        rotations : (N, 3, 3) float
            ``base_R_platform``; exactly the start (goal) rotation at the start (goal)
            configuration.
        """
        x = np.asarray(x, dtype=float).reshape(-1, self.dim)
        p = np.array(x[:, :3], dtype=float)
        if not self.planned:
            return p, self.rotations(self.progress(p))
        r = self._chart_rotations(x[:, 3:])
        r[np.all(x == self.start_x, axis=1)] = self.problem.start.rotation
        r[np.all(x == self.goal_x, axis=1)] = self.problem.goal.rotation
        return p, r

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

    def metric(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """Distances between configurations ``(..., dim)`` (broadcasting), mm.

        Euclidean in ``x``; in "interpolate" with ``w Theta > 0`` the translational
        distance plus ``w Theta |dlam|`` (see the module docstring).
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        d = np.sqrt(((x - y) ** 2).sum(axis=-1))
        wt = self.weight * self.theta
        if self.planned or wt == 0.0:
            return np.asarray(d, dtype=float)
        lx = self._lam_any(x)
        ly = self._lam_any(y)
        return np.asarray(d + wt * np.abs(lx - ly), dtype=float)

    def _lam_any(self, p: FloatArray) -> FloatArray:
        shape = p.shape[:-1]
        return self.progress(p.reshape(-1, 3)).reshape(shape)

    def states_valid(self, x: FloatArray) -> np.ndarray:
        """``(N,)`` bool validity of configurations ``(N, dim)``."""
        return self.validator.states.valid_mask(*self.poses(x))

    def motions_valid(self, x0: FloatArray, x1: FloatArray, *legacy: FloatArray) -> np.ndarray:
        """``(M,)`` bool validity of the straight motions ``x0 -> x1`` (continuous check).

        Parameters
        ----------
        x0, x1 : (M, dim) or (dim,) float
            Motion ends (either may broadcast).
        legacy :
            The former call ``motions_valid(p0, lam0, p1, lam1)`` (orientation
            "interpolate" only, ``lam`` being the progress of ``p``) is still accepted:
            pass ``(p0, lam0, p1, lam1)`` and the progress values are recomputed.
        """
        if legacy:
            if self.planned or len(legacy) != 2:
                raise TypeError("motions_valid(x0, x1) takes two configuration arrays")
            x1 = legacy[0]
        a = np.asarray(x0, dtype=float).reshape(-1, self.dim)
        b = np.asarray(x1, dtype=float).reshape(-1, self.dim)
        if self.shared_end_invalid(a, b):
            return np.zeros(max(a.shape[0], b.shape[0]), dtype=bool)
        if a.shape[0] != b.shape[0]:
            if a.shape[0] == 1:
                a = np.broadcast_to(a, b.shape)
            else:
                b = np.broadcast_to(b, a.shape)
        if a.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        p0 = np.ascontiguousarray(a[:, :3])
        p1 = np.ascontiguousarray(b[:, :3])
        if not self.planned:
            l0 = self.progress(p0)
            l1 = self.progress(p1)

            def rotations_at(sub: np.ndarray, owner: np.ndarray, frac: FloatArray) -> FloatArray:
                s = l0[sub][owner]
                return self.rotations(s + frac * (l1[sub][owner] - s))

            return self._check_sampled(
                p0, p1, self.theta * np.abs(l1 - l0), rotations_at, self.axis_turn
            )
        v0 = np.ascontiguousarray(a[:, 3:])
        v1 = np.ascontiguousarray(b[:, 3:])
        # the angle swept is at most |dv| / r (module docstring): the validator's bound
        angles = np.sqrt(((v1 - v0) ** 2).sum(axis=1)) / self.rotation_metric_mm_per_rad

        def chart_at(sub: np.ndarray, owner: np.ndarray, frac: FloatArray) -> FloatArray:
            s = v0[sub][owner]
            return self._chart_rotations(s + frac[:, None] * (v1[sub][owner] - s))

        return self._check_sampled(p0, p1, angles, chart_at)

    def _check_sampled(
        self,
        p0: FloatArray,
        p1: FloatArray,
        angles: FloatArray,
        rotations_at: Callable[[np.ndarray, np.ndarray, FloatArray], FloatArray],
        axis_turn: float | None = None,
    ) -> np.ndarray:
        """The validator's motion check; its first margins call (the motions' ends,
        mostly states seen before) may look rows up
        (:meth:`~planning.validity.StateValidator.recall_next`). ``axis_turn``: see
        :meth:`~planning.validity.MotionValidator.check_sampled` (the geodesic's, in
        orientation "interpolate")."""
        sv = self.validator.states
        sv.recall_next()
        try:
            return self.validator.check_sampled(p0, p1, angles, rotations_at, axis_turn)
        finally:
            sv.recall_next(False)

    def shared_end_invalid(self, a: FloatArray, b: FloatArray) -> bool:
        """Whether the end all motions ``a -> b`` share (one side a single row, as a
        tree planner's new node) is proven invalid by the validator's cheap screen
        (:meth:`~planning.validity.StateValidator.screen_invalid`): then every motion
        is invalid, as the full check would find, without it (counted as checked)."""
        if a.shape[0] == b.shape[0] and a.shape[0] != 1:
            return False
        m = max(a.shape[0], b.shape[0])
        if m == 0:
            return False
        shared = b if b.shape[0] == 1 else a
        sv = self.validator.states
        if not self.planned:
            # the pose of one configuration in plain floats (as :meth:`rotations`)
            x = shared[0]
            lam = 0.0
            if self.span2 > 0.0:
                lam = float((x - self.start_mm) @ self.delta_mm) / self.span2
            if lam <= 0.0:
                z = self._z_start
            elif lam >= 1.0:
                z = self._z_goal
            else:
                phi = lam * self.theta
                sin, vers = math.sin(phi), 1.0 - math.cos(phi)
                z = tuple(
                    a0 + sin * a1 + vers * a2 for a0, a1, a2 in zip(*self._z_terms, strict=True)
                )
            if not sv.screen_invalid_pose((float(x[0]), float(x[1]), float(x[2])), z):
                return False
        else:
            p, r = self.poses(shared)
            if not sv.screen_invalid(p, r)[0]:
                return False
        self.validator.motions_checked += m
        return True

    def steer_to_goal(
        self, x_from: FloatArray, step_mm: float, goal: FloatArray | None = None
    ) -> FloatArray:
        """A goal-biased step of at most ``step_mm`` from ``x_from``.

        ``goal`` (``(dim,)``, default the goal configuration) is where it steers to
        (e.g. a docking approach pose).

        "interpolate": straight towards the goal. "plan": rotation first -- while the
        rotation part differs from the goal's, a pure rotation step (ending exactly on
        the goal rotation), then straight translation. This is the clinician's order
        (correct rotation and angulation where the fragment is clear, then dock): a
        final approach into bone contact is then a pure translation, whose clearance
        shrinks no faster than the motion, which the validator can certify, whereas a
        straight 6-D line into contact turns the fragment while touching.
        """
        x_from = np.asarray(x_from, dtype=float)
        g = self.goal_x if goal is None else np.asarray(goal, dtype=float)
        d = g - x_from
        if self.planned:
            dr = d[3:]
            nr = float(np.sqrt(dr @ dr))
            if nr > 1e-12:
                out = np.array(x_from, dtype=float)
                if nr <= step_mm:
                    out[3:] = g[3:]
                else:
                    out[3:] = x_from[3:] + (step_mm / nr) * dr
                return out
        dist = float(np.sqrt(d @ d))
        if dist <= step_mm:
            return np.array(g, dtype=float)
        return np.asarray(x_from + (step_mm / dist) * d, dtype=float)

    def sample_uniform(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, dim)`` configurations uniform in the sampling box."""
        return np.asarray(rng.uniform(self.low_x, self.high_x, size=(n, self.dim)), dtype=float)

    def sample_rotation_part(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``(n, dim - 3)`` rotation parts uniform in their box (``(n, 0)`` in "interpolate")."""
        if not self.planned:
            return np.zeros((n, 0))
        return np.asarray(rng.uniform(self.low_x[3:], self.high_x[3:], size=(n, 3)), dtype=float)

    def ball_radius(self, n: int, cap_mm: float) -> float:
        """RRT*/PRM* connection radius for ``n`` vertices, mm.

        "plan": ``min(cap, gamma (log n / n)^(1/d))`` with ``gamma = 2 (1 + 1/d)^(1/d)
        (mu / zeta_d)^(1/d)``, ``mu`` the volume of the sampling box (an upper bound
        of the free volume) and ``zeta_d`` the unit ``d``-ball volume (Karaman &
        Frazzoli 2011). "interpolate": ``cap`` (the paper's fixed radius).
        """
        if not self.planned or n < 2:
            return float(cap_mm)
        d = self.dim
        mu = float(np.prod(self.high_x - self.low_x))
        gam = 2.0 * (1.0 + 1.0 / d) ** (1.0 / d) * (mu / unit_ball_volume(d)) ** (1.0 / d)
        return float(min(cap_mm, gam * (np.log(n) / n) ** (1.0 / d)))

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

    def blocked_end(self) -> str | None:
        """Orientation "interpolate": why the start or the goal cannot be left or reached, or
        ``None``.

        Every path from the start to the goal leaves the start's and enters the goal's
        sphere of radius :data:`BLOCKED_SPHERE_MM` through a valid state (the ends are
        more than twice that apart). Here the rotation is a function of the position
        (slerped by progress, held beyond the ends), so those spheres are sets of
        positions, checked in three rounds that stop at the first valid one: a coarse
        lattice about both ends, :data:`BLOCKED_DIRECTIONS` lattice points
        (:func:`~planning.collision.fibonacci_directions`, ~10 deg apart), then before an
        end is reported blocked :data:`BLOCKED_DENSE` lattice points (~4.5 deg) and rings
        just off the plane normal to the start-goal axis
        (:data:`BLOCKED_RING_ELEVATIONS_DEG`, where a thin valid wedge beyond the end, its
        rotation held, would begin); and the direct motion, when valid, is never blocked.
        ``examples/docking_6dof_case.json``: the rotation that comes with the last
        millimetres of the approach lifts the fragment's rim into the bone at every point
        (but in the face's plane, where it slides in contact: left out, see
        :data:`BLOCKED_RING_ELEVATIONS_DEG`), where the planners searched for 4-9 s before
        answering "approximate". A sampled test, not a proof (a valid region narrower than
        the samples' spacing is missed, and a planner would have to find it). ``None`` in
        orientation "plan" (its rotation is free) and for ends closer than twice the radius."""
        if self.planned or self.span2 <= (2.0 * BLOCKED_SPHERE_MM) ** 2:
            return None
        ends = (("start", self.start_mm), ("goal", self.goal_mm))
        # a coarse sphere about both ends in one call (mostly enough to find a valid
        # state), then finer ones about an end without
        coarse = np.concatenate([c[None, :] + BLOCKED_SPHERE_MM * _BLOCKED_COARSE for _, c in ends])
        valid = np.asarray(self.states_valid(self.configurations(coarse)), dtype=bool)
        half = valid.size // 2
        found = [bool(valid[:half].any()), bool(valid[half:].any())]
        for (where, centre), seen in zip(ends, found, strict=True):
            if seen:
                continue
            blocked = True
            for dirs in (_BLOCKED_SPHERE, self._blocked_dense()):
                x = self.configurations(centre[None, :] + BLOCKED_SPHERE_MM * dirs)
                if bool(self.states_valid(x).any()):
                    blocked = False
                    break
            if not blocked:
                continue
            if bool(self.motions_valid(self.start_x, self.goal_x)[0]):
                return None
            p, r = self.poses(self.configurations(centre[None, :] + BLOCKED_SPHERE_MM * dirs[:1]))
            why = self.validator.states.reasons(Pose(p[0], r[0]))
            return (
                f"the {where} is blocked in orientation 'interpolate': none of "
                f"{len(_BLOCKED_COARSE) + BLOCKED_DIRECTIONS + len(dirs)} positions "
                f"{BLOCKED_SPHERE_MM:g} mm from it, "
                f"each with its interpolated rotation, is valid (e.g. {'; '.join(why)}); "
                f"orientation 'plan' or a docking approach can reach it"
            )
        return None

    def _blocked_dense(self) -> FloatArray:
        """The last round of :meth:`blocked_end`: :data:`BLOCKED_DENSE` lattice directions and
        rings of 360 (1 deg apart) at :data:`BLOCKED_RING_ELEVATIONS_DEG` from the plane normal
        to the start-goal axis."""
        axis = (self.goal_mm - self.start_mm) / math.sqrt(self.span2)
        helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = np.cross(axis, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        t = np.deg2rad(np.arange(360.0))
        ring = np.cos(t)[:, None] * e1[None, :] + np.sin(t)[:, None] * e2[None, :]
        rings = [
            math.cos(math.radians(el)) * ring + math.sin(math.radians(el)) * axis[None, :]
            for el in BLOCKED_RING_ELEVATIONS_DEG
        ]
        return np.asarray(np.concatenate([_BLOCKED_DENSE, *rings]), dtype=float)

    def summary(self, x: FloatArray) -> PathSummary:
        """Path figures of configurations ``(N, dim)`` (ends pinned exactly)."""
        x = np.asarray(x, dtype=float).reshape(-1, self.dim)
        p, r = self.poses(x)
        if p.shape[0]:
            if np.array_equal(p[0], self.start_mm) and np.array_equal(x[0, 3:], self.start_x[3:]):
                r[0] = self.problem.start.rotation
            if np.array_equal(p[-1], self.goal_mm) and np.array_equal(x[-1, 3:], self.goal_x[3:]):
                r[-1] = self.problem.goal.rotation
        return replace(PathSummary.of(p, r), configurations=np.array(x, dtype=float))


def extract_path(parent: np.ndarray, leaf: int) -> list[int]:
    """Node indices from the root (parent ``-1``) to ``leaf``."""
    out = [leaf]
    while parent[out[-1]] >= 0:
        out.append(int(parent[out[-1]]))
        if len(out) > parent.shape[0]:  # pragma: no cover - a cycle is a bug
            raise RuntimeError("cycle in the tree")
    return out[::-1]


def tree_edges(configurations: FloatArray, parent: np.ndarray, n: int) -> FloatArray:
    """``(E, 2, 3)`` parent-child segments (positions) of the first ``n`` tree nodes."""
    idx = np.flatnonzero(parent[:n] >= 0)
    p = configurations[:, :3]
    return np.stack([p[parent[idx]], p[idx]], axis=1).reshape(-1, 2, 3)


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


def blocked_result(ctx: Context, name: str, seed: int | None, reason: str) -> PlanResult:
    """APPROXIMATE at once, the path the start alone: an end is blocked
    (:meth:`Context.blocked_end`, whose reason this is)."""
    return finish(
        ctx,
        name,
        seed,
        Status.APPROXIMATE,
        reason,
        ctx.summary(ctx.start_x[None]),
        total_nodes=1,
        iterations=0,
        edges_mm=np.zeros((0, 2, 3)),
    )


def pure_rotation_result(ctx: Context, name: str, seed: int | None) -> PlanResult:
    """Start and goal positions coincide: the direct motion or nothing."""
    s, g = ctx.problem.start, ctx.problem.goal
    ok = bool(ctx.validator.check_motion(s, g))
    pts = np.stack([ctx.start_mm, ctx.goal_mm]) if ok else ctx.start_mm[None]
    # the direct motion is the slerp, which in "plan" is the straight chart line too
    summary = ctx.summary(np.stack([ctx.start_x, ctx.goal_x]) if ok else ctx.start_x[None])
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
    """Growable tree of configurations (``(n, dim)``, parent, cost) in preallocated arrays.

    Nearest-neighbour and radius queries are exact, vectorised numpy over the live
    nodes, never a Python loop over nodes. Not a KD-tree: a tree grows by one node
    per iteration and RRT* needs every node's distance for choose-parent and rewire
    anyway; the trees here stay at tens to hundreds of nodes (paper case: 44-220),
    where one vectorised pass costs less than keeping a ``cKDTree`` current
    (measured on the shared 2-core machine at 5000 6-D nodes: 1.5 ms per brute-force
    query, 0.18 ms per ``cKDTree`` query, 12 ms per rebuild).
    """

    def __init__(self, ctx: Context, root: FloatArray, capacity: int = 1024) -> None:
        self.ctx = ctx
        self.pos = np.empty((capacity, ctx.dim))
        self.parent = np.full(capacity, -1, dtype=int)
        self.cost = np.zeros(capacity)
        self.children: list[list[int]] = []
        self.n = 0
        self.add(root, -1, 0.0)

    def _grow(self) -> None:
        cap = self.pos.shape[0] * 2
        for name in ("pos", "cost"):
            old = getattr(self, name)
            new = np.empty((cap, *old.shape[1:]))
            new[: self.n] = old[: self.n]
            setattr(self, name, new)
        par = np.full(cap, -1, dtype=int)
        par[: self.n] = self.parent[: self.n]
        self.parent = par

    def add(self, x: FloatArray, parent: int, cost: float) -> int:
        if self.n == self.pos.shape[0]:
            self._grow()
        i = self.n
        self.pos[i] = x
        self.parent[i] = parent
        self.cost[i] = cost
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(i)
        self.n += 1
        return i

    def distances(self, x: FloatArray) -> FloatArray:
        return self.ctx.metric(self.pos[: self.n], x)

    def nearest(self, x: FloatArray) -> int:
        return int(np.argmin(self.distances(x)))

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
        """``(N, dim)`` configurations from the root to ``leaf``."""
        return np.asarray(self.pos[extract_path(self.parent, leaf)], dtype=float)

    def edges(self) -> FloatArray:
        return tree_edges(self.pos, self.parent, self.n)
