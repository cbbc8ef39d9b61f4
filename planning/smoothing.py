"""Cubic B-spline smoothing of a planned pose polyline that keeps validity (paper 3.3).

Representation
--------------
A pose is a 6-vector ``[p_mm, w_rad]``: the position of the platform origin and
the rotation vector of ``R_start^T R`` (the rotation relative to the start, in
the platform frame), so ``R(u) = R_start exp([w(u)]x)``. The log map is smooth
and one-to-one for relative angles below pi; inputs whose rotation relative to
the start reaches 170 deg are rejected.

The smoothed path is a clamped cubic B-spline (``scipy.interpolate.BSpline``)
whose control polygon is the planner's waypoint polyline, as in the paper's
Fig. 6 (the circles are control points): it starts at the start pose and ends
at the goal pose (both are returned bit-exactly at ``u = 0`` and ``u = 1``),
is tangent to the first and last segment, and by the convex-hull property cuts
every corner by at most a fraction of the adjacent segments. Knots come from
chord-length parameters of the control points (6-D, rotation weighted by
``rotation_weight_mm_per_rad``) by de Boor's averaging.

Validity and repair
-------------------
The curve is sampled so that consecutive samples are at most ``resolution_mm``
apart in the pose metric (mm + weight * rad) and every sample is checked with a
:data:`planning.certify.StateMargins` callable (default: the certificate's own
state conditions). Where a sample fails, the corners of the control polygon
whose B-spline support covers it are *tightened*: a corner at level ``n``
gets extra control points on its two adjacent segments at 1/4, 1/8, ...,
``2^-(n+1)`` of their length, so the curve approaches the polyline there (it
stays within a triangle of size ``O(2^-n)`` of the corner) and is unchanged far
from it. This repeats until the curve passes or ``max_repair_rounds`` is reached.

Never less safe than the input: the input polyline (linear in position, slerp
in rotation, the motion a planner validates) is checked with the same callable
at the same resolution; a smoothed curve is accepted only if, for every
condition, its worst margin is at least ``min(0, input worst margin)``. If no
curve is accepted, the input polyline itself is returned with status
``FALLBACK_POLYLINE``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import BSpline
from scipy.spatial.transform import Rotation

from planning.certify import StateMargins
from planning.errors import InvalidInputError
from planning.pose import ROTATION_WEIGHT_MM_PER_RAD, Pose, rotation_angle_rad
from planning.units import FloatArray, deg_from_rad

MAX_RELATIVE_ANGLE_DEG = 170.0
DEFAULT_RESOLUTION_MM = 0.1
DEFAULT_MAX_REPAIR_ROUNDS = 16
_MAX_LEVEL = 24
_DEGREE = 3


class SmoothingStatus(StrEnum):
    SMOOTHED = "smoothed"
    """The plain B-spline of the waypoint polygon passed."""
    REPAIRED = "repaired"
    """It passed after local tightening."""
    FALLBACK_POLYLINE = "fallback_polyline"
    """No smooth curve passed; the input polyline itself is returned."""


@dataclass(frozen=True)
class SmoothingSettings:
    """Settings of :func:`smooth_path`.

    Attributes
    ----------
    resolution_mm : float
        Largest pose-metric step between checked samples (mm + weight * rad), (0, 5].
    rotation_weight_mm_per_rad : float
        Weight of rotation in the pose metric (knots, sampling), (0, 1e4].
    max_repair_rounds : int
        Rounds of local tightening before falling back, [0, 64].
    """

    resolution_mm: float = DEFAULT_RESOLUTION_MM
    rotation_weight_mm_per_rad: float = ROTATION_WEIGHT_MM_PER_RAD
    max_repair_rounds: int = DEFAULT_MAX_REPAIR_ROUNDS

    def __post_init__(self) -> None:
        if not (0.0 < self.resolution_mm <= 5.0):
            raise InvalidInputError(f"resolution_mm must be in (0, 5], got {self.resolution_mm}")
        if not (0.0 < self.rotation_weight_mm_per_rad <= 1e4):
            raise InvalidInputError(
                "rotation_weight_mm_per_rad must be in (0, 1e4], got "
                f"{self.rotation_weight_mm_per_rad}"
            )
        if not (0 <= self.max_repair_rounds <= 64):
            raise InvalidInputError(
                f"max_repair_rounds must be in [0, 64], got {self.max_repair_rounds}"
            )


@dataclass(frozen=True)
class DenseSamples:
    """A path sampled densely.

    Attributes
    ----------
    u : (D,) float
        Path parameter in [0, 1], increasing.
    positions_mm : (D, 3) float
    rotations : (D, 3, 3) float
    s_pose_mm : (D,) float
        Cumulative pose-metric arc length (mm + weight * rad), polyline approximation.
    s_position_mm : (D,) float
        Cumulative arc length of the reference point, mm.
    """

    u: FloatArray
    positions_mm: FloatArray
    rotations: FloatArray
    s_pose_mm: FloatArray
    s_position_mm: FloatArray


@dataclass(frozen=True)
class SmoothPath:
    """A path ``u in [0, 1] -> pose`` from the start pose to the goal pose.

    ``kind`` is ``"bspline"`` (cubic, 6-D control points ``[p_mm, w_rad]``) or
    ``"polyline"`` (the waypoints, linear position and slerp rotation per segment).
    """

    kind: str
    start: Pose
    goal: Pose
    rotation_weight_mm_per_rad: float
    spline: BSpline | None = field(default=None, repr=False)
    waypoint_positions_mm: FloatArray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    waypoint_rotations: FloatArray = field(default_factory=lambda: np.zeros((0, 3, 3)), repr=False)
    waypoint_u: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def n_control_points(self) -> int:
        if self.spline is not None:
            return int(self.spline.c.shape[0])
        return int(self.waypoint_positions_mm.shape[0])

    def evaluate(self, u: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Poses at ``u`` (clipped to [0, 1]); ``u = 0`` / ``1`` give start / goal exactly.

        Returns
        -------
        positions_mm : (N, 3) float
        rotations : (N, 3, 3) float
        """
        uu = np.clip(np.atleast_1d(np.asarray(u, dtype=float)), 0.0, 1.0)
        if self.spline is not None:
            vals = np.asarray(self.spline(uu), dtype=float)
            pos = vals[:, :3].copy()
            rot = Rotation.from_matrix(self.start.rotation) * Rotation.from_rotvec(vals[:, 3:])
            rots = np.asarray(rot.as_matrix(), dtype=float).reshape(-1, 3, 3)
        else:
            pos, rots = _polyline_eval(
                self.waypoint_u, self.waypoint_positions_mm, self.waypoint_rotations, uu
            )
        at0 = uu <= 0.0
        at1 = uu >= 1.0
        pos[at0], rots[at0] = self.start.position_mm, self.start.rotation
        pos[at1], rots[at1] = self.goal.position_mm, self.goal.rotation
        return pos, rots

    def position_derivatives(self, u: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``dp/du`` and ``d2p/du2`` (mm), ``(N, 3)`` each (``d2p/du2 = 0`` on a polyline)."""
        uu = np.clip(np.atleast_1d(np.asarray(u, dtype=float)), 0.0, 1.0)
        if self.spline is not None:
            d1 = np.asarray(self.spline(uu, 1), dtype=float)[:, :3]
            d2 = np.asarray(self.spline(uu, 2), dtype=float)[:, :3]
            return d1, d2
        k = np.clip(
            np.searchsorted(self.waypoint_u, uu, side="right") - 1, 0, len(self.waypoint_u) - 2
        )
        du = self.waypoint_u[k + 1] - self.waypoint_u[k]
        d1 = (self.waypoint_positions_mm[k + 1] - self.waypoint_positions_mm[k]) / du[:, None]
        return d1, np.zeros_like(d1)

    def dense(self, resolution_mm: float = DEFAULT_RESOLUTION_MM) -> DenseSamples:
        """Samples no more than ``resolution_mm`` apart in the pose metric (mm + weight * rad)."""
        if not resolution_mm > 0:
            raise InvalidInputError(f"resolution_mm must be > 0, got {resolution_mm}")
        if self.spline is not None:
            knots = np.unique(self.spline.t)
            u = np.unique(np.concatenate([knots, np.linspace(0.0, 1.0, 257)]))
        else:
            u = np.unique(np.concatenate([self.waypoint_u, np.linspace(0.0, 1.0, 65)]))
        w = self.rotation_weight_mm_per_rad
        for _ in range(40):
            pos, rot = self.evaluate(u)
            step = np.linalg.norm(np.diff(pos, axis=0), axis=1) + w * rotation_angle_rad(
                rot[:-1], rot[1:]
            )
            too_long = step > resolution_mm
            if not np.any(too_long):
                break
            # split each long interval into enough equal parts in one go
            parts = np.ceil(step[too_long] / resolution_mm * 1.05).astype(int)
            lo, hi = u[:-1][too_long], u[1:][too_long]
            extra = np.concatenate(
                [np.linspace(a, b, p + 1)[1:-1] for a, b, p in zip(lo, hi, parts, strict=True)]
            )
            u = np.unique(np.concatenate([u, extra]))
        else:  # pragma: no cover - a finite spline always converges
            raise InvalidInputError("could not sample the path to the requested resolution")
        dpos = np.linalg.norm(np.diff(pos, axis=0), axis=1)
        dang = rotation_angle_rad(rot[:-1], rot[1:])
        s_pos = np.concatenate([[0.0], np.cumsum(dpos)])
        s_pose = np.concatenate([[0.0], np.cumsum(dpos + w * dang)])
        return DenseSamples(u, pos, rot, s_pose, s_pos)

    def at_arc_length(
        self,
        fractions: ArrayLike,
        metric: str = "pose",
        resolution_mm: float = DEFAULT_RESOLUTION_MM,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Parameters and poses at fractions of the arc length (``"pose"`` or ``"position"``).

        Returns
        -------
        u : (N,) float
        positions_mm : (N, 3) float
        rotations : (N, 3, 3) float
        """
        d = self.dense(resolution_mm)
        s = d.s_pose_mm if metric == "pose" else d.s_position_mm
        if metric not in ("pose", "position"):
            raise InvalidInputError(f"metric must be 'pose' or 'position', got {metric!r}")
        f = np.clip(np.asarray(fractions, dtype=float), 0.0, 1.0)
        u = np.interp(f * s[-1], s, d.u)
        u[f <= 0.0] = 0.0
        u[f >= 1.0] = 1.0
        pos, rot = self.evaluate(u)
        return u, pos, rot


@dataclass(frozen=True)
class SmoothingResult:
    """Outcome of :func:`smooth_path`.

    Attributes
    ----------
    path : SmoothPath
    status : SmoothingStatus
    passed : bool
        The returned curve meets every condition (all worst margins >= 0).
    input_length_mm, length_mm : float
        Reference-point arc length of the input polyline and of the result.
    input_rotation_deg, rotation_deg : float
        Integrated rotation angle along the input and the result.
    max_curvature_per_mm : float
        Largest curvature of the reference-point curve (0 for a straight path).
    repair_rounds : int
    worst_margins, input_worst_margins : dict of float
        Per condition, over the dense check samples (unit of each condition).
    n_check_samples : int
    resolution_mm : float
    """

    path: SmoothPath
    status: SmoothingStatus
    passed: bool
    input_length_mm: float
    length_mm: float
    input_rotation_deg: float
    rotation_deg: float
    max_curvature_per_mm: float
    repair_rounds: int
    worst_margins: dict[str, float]
    input_worst_margins: dict[str, float]
    n_check_samples: int
    resolution_mm: float

    def as_dict(self) -> dict[str, object]:
        return {
            "status": self.status.value,
            "passed": self.passed,
            "input_length_mm": self.input_length_mm,
            "path_length_mm": self.length_mm,
            "input_rotation_deg": self.input_rotation_deg,
            "rotation_deg": self.rotation_deg,
            "max_curvature_per_mm": self.max_curvature_per_mm,
            "repair_rounds": self.repair_rounds,
            "control_points": self.path.n_control_points,
            "worst_margins": self.worst_margins,
            "input_worst_margins": self.input_worst_margins,
            "n_check_samples": self.n_check_samples,
            "resolution_mm": self.resolution_mm,
        }


def _polyline_eval(
    wu: FloatArray, wp: FloatArray, wr: FloatArray, u: FloatArray
) -> tuple[FloatArray, FloatArray]:
    k = np.clip(np.searchsorted(wu, u, side="right") - 1, 0, len(wu) - 2)
    f = (u - wu[k]) / (wu[k + 1] - wu[k])
    pos = wp[k] + f[:, None] * (wp[k + 1] - wp[k])
    ra = Rotation.from_matrix(wr[k])
    rel = (ra.inv() * Rotation.from_matrix(wr[k + 1])).as_rotvec()
    rot = (ra * Rotation.from_rotvec(f[:, None] * rel)).as_matrix()
    return np.asarray(pos, dtype=float), np.asarray(rot, dtype=float).reshape(-1, 3, 3)


def _clean_waypoints(
    positions_mm: ArrayLike, rotations: ArrayLike, start: Pose, goal: Pose, weight: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Validated waypoints without repeats, and their 6-D coordinates ``[p, w]``."""
    p = np.asarray(positions_mm, dtype=float)
    r = np.asarray(rotations, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or r.shape != (p.shape[0], 3, 3):
        raise InvalidInputError(
            f"waypoints must be (N, 3) positions and (N, 3, 3) rotations, got {p.shape} and "
            f"{r.shape}"
        )
    if p.shape[0] < 2:
        raise InvalidInputError(f"a path needs at least 2 waypoints, got {p.shape[0]}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(r))):
        raise InvalidInputError("waypoints must be finite")
    err_start = float(np.linalg.norm(p[0] - start.position_mm))
    err_goal = float(np.linalg.norm(p[-1] - goal.position_mm))
    ang_start = float(rotation_angle_rad(r[0], start.rotation))
    ang_goal = float(rotation_angle_rad(r[-1], goal.rotation))
    if max(err_start, err_goal) > 1e-6 or max(ang_start, ang_goal) > 1e-8:
        raise InvalidInputError(
            "the path must start exactly at the start pose and end exactly at the goal pose; "
            f"first waypoint is {err_start:.3g} mm / {np.rad2deg(ang_start):.3g} deg from the "
            f"start, last is {err_goal:.3g} mm / {np.rad2deg(ang_goal):.3g} deg from the goal"
        )
    p = p.copy()
    r = r.copy()
    p[0], r[0], p[-1], r[-1] = start.position_mm, start.rotation, goal.position_mm, goal.rotation
    ref = Rotation.from_matrix(start.rotation)
    w = (ref.inv() * Rotation.from_matrix(r)).as_rotvec()
    ang = np.linalg.norm(w, axis=1)
    if np.any(ang >= np.deg2rad(MAX_RELATIVE_ANGLE_DEG)):
        k = int(np.argmax(ang))
        raise InvalidInputError(
            f"waypoint {k} is rotated {np.rad2deg(ang[k]):.1f} deg from the start; "
            f"the smoother supports up to {MAX_RELATIVE_ANGLE_DEG:g} deg"
        )
    z = np.concatenate([p, weight * w], axis=1)
    keep = np.ones(len(z), dtype=bool)
    last = 0
    for i in range(1, len(z)):
        if np.linalg.norm(z[i] - z[last]) < 1e-9:
            keep[i] = False
        else:
            last = i
    if not keep[-1]:  # the goal repeats an earlier waypoint: keep the goal itself
        keep[last] = False
        keep[-1] = True
    if keep.sum() < 2:
        raise InvalidInputError("the path has zero length (start and goal coincide)")
    return p[keep], r[keep], np.concatenate([p[keep], w[keep]], axis=1)


def _control_polygon(z: FloatArray, levels: np.ndarray) -> tuple[FloatArray, np.ndarray]:
    """Control points (6-D) for corner tightening ``levels`` and each point's owning corner.

    Corner ``c`` at level ``n`` adds points at fractions 1/4, 1/8, ..., 2^-(n+1) of both
    adjacent segments, measured from the corner. Owner -1: an end point.
    """
    m = len(z)
    seg_len = np.linalg.norm(np.diff(z, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    pts: list[FloatArray] = []
    owner: list[int] = []
    key: list[float] = []
    for c in range(m):
        pts.append(z[c])
        owner.append(c if 1 <= c <= m - 2 else -1)
        key.append(float(cum[c]))
        if not 1 <= c <= m - 2:
            continue
        for lv in range(1, int(levels[c]) + 1):
            f = 2.0 ** -(lv + 1)
            for nb, sign, length in ((c - 1, -1.0, seg_len[c - 1]), (c + 1, 1.0, seg_len[c])):
                pts.append(z[c] + f * (z[nb] - z[c]))
                owner.append(c)
                key.append(float(cum[c] + sign * f * length))
    order = np.argsort(np.asarray(key), kind="stable")
    return np.asarray(pts, dtype=float)[order], np.asarray(owner, dtype=int)[order]


def _ensure_four(ctrl: FloatArray, own: np.ndarray) -> tuple[FloatArray, np.ndarray]:
    """Split the longest control-polygon edges until a cubic has enough control points."""
    while len(ctrl) < _DEGREE + 1:
        lengths = np.linalg.norm(np.diff(ctrl, axis=0), axis=1)
        k = int(np.argmax(lengths))
        mid = 0.5 * (ctrl[k] + ctrl[k + 1])
        ctrl = np.insert(ctrl, k + 1, mid, axis=0)
        own = np.insert(own, k + 1, -1)
    return ctrl, own


def _spline_from_control(ctrl: FloatArray, weight: float) -> BSpline:
    metric = np.concatenate([ctrl[:, :3], weight * ctrl[:, 3:]], axis=1)
    chord = np.linalg.norm(np.diff(metric, axis=0), axis=1)
    ubar = np.concatenate([[0.0], np.cumsum(chord)]) / np.sum(chord)
    n = len(ctrl)
    inner = [float(np.mean(ubar[j : j + _DEGREE])) for j in range(1, n - _DEGREE)]
    knots = np.concatenate([np.zeros(_DEGREE + 1), inner, np.ones(_DEGREE + 1)])
    return BSpline(knots, ctrl, _DEGREE, extrapolate=False)


def _worst(margins: dict[str, FloatArray]) -> dict[str, float]:
    return {k: float(np.min(v)) for k, v in margins.items()}


def _curvature_max(path: SmoothPath, u: FloatArray) -> float:
    d1, d2 = path.position_derivatives(u)
    speed = np.linalg.norm(d1, axis=1)
    ok = speed > 1e-9 * max(1.0, float(np.max(speed)))
    if not np.any(ok):
        return 0.0
    kappa = np.linalg.norm(np.cross(d1[ok], d2[ok]), axis=1) / speed[ok] ** 3
    return float(np.max(kappa))


def _rotation_deg(rot: FloatArray) -> float:
    return float(np.sum(deg_from_rad(rotation_angle_rad(rot[:-1], rot[1:]))))


def control_polygon_spline(
    start: Pose,
    goal: Pose,
    waypoint_positions_mm: ArrayLike,
    waypoint_rotations: ArrayLike,
    rotation_weight_mm_per_rad: float = ROTATION_WEIGHT_MM_PER_RAD,
) -> SmoothPath:
    """The plain cubic B-spline of the waypoint polygon (paper Fig. 6), *unchecked*.

    This is what :func:`smooth_path` starts from; use :func:`smooth_path` for a
    curve that is guaranteed to keep validity.
    """
    _, _, z = _clean_waypoints(
        waypoint_positions_mm, waypoint_rotations, start, goal, rotation_weight_mm_per_rad
    )
    ctrl, _ = _ensure_four(*_control_polygon(z, np.zeros(len(z), dtype=int)))
    return SmoothPath(
        kind="bspline",
        start=start,
        goal=goal,
        rotation_weight_mm_per_rad=rotation_weight_mm_per_rad,
        spline=_spline_from_control(ctrl, rotation_weight_mm_per_rad),
    )


def smooth_path(
    start: Pose,
    goal: Pose,
    waypoint_positions_mm: ArrayLike,
    waypoint_rotations: ArrayLike,
    state_margins: StateMargins,
    settings: SmoothingSettings | None = None,
) -> SmoothingResult:
    """Smooth a pose polyline with a cubic B-spline, repairing it locally until it is valid.

    Parameters
    ----------
    start, goal : Pose
        The first and last waypoint must equal these (to 1e-6 mm, 1e-8 rad); they are
        reproduced exactly at ``u = 0`` and ``u = 1``.
    waypoint_positions_mm : (N, 3) float
        Reference-point positions of the planner's polyline, base frame.
    waypoint_rotations : (N, 3, 3) float
        ``base_R_platform`` of each waypoint.
    state_margins : StateMargins
        Validity of a batch of poses, per condition (>= 0 valid); e.g.
        :func:`planning.certify.scene_state_margins`.
    settings : SmoothingSettings, optional

    Returns
    -------
    SmoothingResult
        Never less safe than the input polyline (see module docstring).
    """
    cfg = settings or SmoothingSettings()
    weight = cfg.rotation_weight_mm_per_rad
    wp, wr, z = _clean_waypoints(waypoint_positions_mm, waypoint_rotations, start, goal, weight)
    zm = np.concatenate([z[:, :3], weight * z[:, 3:]], axis=1)
    chord = np.linalg.norm(np.diff(zm, axis=0), axis=1)
    wu = np.concatenate([[0.0], np.cumsum(chord)]) / np.sum(chord)
    polyline = SmoothPath(
        kind="polyline",
        start=start,
        goal=goal,
        rotation_weight_mm_per_rad=weight,
        waypoint_positions_mm=wp,
        waypoint_rotations=wr,
        waypoint_u=wu,
    )
    poly_dense = polyline.dense(cfg.resolution_mm)
    input_worst = _worst(state_margins(poly_dense.positions_mm, poly_dense.rotations))
    required = {k: min(0.0, v) for k, v in input_worst.items()}

    levels = np.zeros(len(z), dtype=int)
    rounds = 0
    while True:
        ctrl, own = _ensure_four(*_control_polygon(z, levels))
        spline = _spline_from_control(ctrl, weight)
        path = SmoothPath(
            kind="bspline",
            start=start,
            goal=goal,
            rotation_weight_mm_per_rad=weight,
            spline=spline,
        )
        dense = path.dense(cfg.resolution_mm)
        margins = state_margins(dense.positions_mm, dense.rotations)
        failing = np.zeros(len(dense.u), dtype=bool)
        for k, m in margins.items():
            failing |= ~(m >= required[k])
        if not np.any(failing):
            worst = _worst(margins)
            return SmoothingResult(
                path=path,
                status=SmoothingStatus.SMOOTHED if rounds == 0 else SmoothingStatus.REPAIRED,
                passed=all(v >= 0.0 for v in worst.values()),
                input_length_mm=float(poly_dense.s_position_mm[-1]),
                length_mm=float(dense.s_position_mm[-1]),
                input_rotation_deg=_rotation_deg(poly_dense.rotations),
                rotation_deg=_rotation_deg(dense.rotations),
                max_curvature_per_mm=_curvature_max(path, dense.u),
                repair_rounds=rounds,
                worst_margins=worst,
                input_worst_margins=input_worst,
                n_check_samples=len(dense.u),
                resolution_mm=cfg.resolution_mm,
            )
        # corners whose support covers a failing sample
        t = spline.t
        span = np.clip(
            np.searchsorted(t, dense.u[failing], side="right") - 1, _DEGREE, len(ctrl) - 1
        )
        active = (span[:, None] - np.arange(_DEGREE + 1)[None, :]).ravel()
        corners = np.unique(own[active])
        corners = corners[(corners >= 1) & (corners <= len(z) - 2)]
        corners = corners[levels[corners] < _MAX_LEVEL]
        if corners.size == 0 or rounds >= cfg.max_repair_rounds:
            break
        levels[corners] += 1
        rounds += 1

    worst = input_worst
    return SmoothingResult(
        path=polyline,
        status=SmoothingStatus.FALLBACK_POLYLINE,
        passed=all(v >= 0.0 for v in worst.values()),
        input_length_mm=float(poly_dense.s_position_mm[-1]),
        length_mm=float(poly_dense.s_position_mm[-1]),
        input_rotation_deg=_rotation_deg(poly_dense.rotations),
        rotation_deg=_rotation_deg(poly_dense.rotations),
        max_curvature_per_mm=float("inf") if len(z) > 2 else 0.0,
        repair_rounds=rounds,
        worst_margins=worst,
        input_worst_margins=input_worst,
        n_check_samples=len(poly_dense.u),
        resolution_mm=cfg.resolution_mm,
    )
