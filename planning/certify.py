"""The independent dense check of a final timed trajectory (the certificate).

Nothing here calls the planner's collision or validity code: every clearance is
computed from first principles in this module, and the robot's motion is the one
the *fitted rod lengths* produce (forward kinematics), not the desired path.

Sign convention
---------------
Every condition is reported as a *margin* in its own unit: ``limit - value`` for
an upper limit, ``value - limit`` for a lower one, a signed distance for a
clearance. **A negative margin is a violation**; zero passes (limits inclusive).

State conditions (functions of one pose, :func:`state_margins`)
---------------------------------------------------------------
``rod_length`` (mm)
    ``min(l_i - l_min, l_max - l_i)`` over the six rods.
``hinge_angle`` (deg)
    ``hinge_max - angle`` over the twelve universal hinges.
``obstacle_clearance`` (mm)
    Fragment reference point (platform origin) to every keep-out sphere
    (``|p - c| - r_eff``) and, when a fragment cylinder is given, the solid
    fragment to every sphere (exact signed distance from the sphere centre to
    the capped cylinder minus the radius). Effective radii already contain the
    safety distances.
``bone_clearance`` (mm)
    The proximal bone (a reduction *ends* in contact with it): the reference
    point to the bone cylinder of paper eq. 1 (exact signed distance to the
    capped z-cylinder) and, when a fragment cylinder is given, a
    separating-axis lower bound of the signed clearance between the solid
    distal fragment and the bone (the largest ``min_B d.x - max_A d.x`` over a
    set of directions ``d``: both axes, their cross product, the closest-point
    direction of the axes and 64 fixed directions; any direction gives a valid
    lower bound, so it never overstates the clearance); plus the docking
    contact tolerance ``CONTACT_TOLERANCE_MM``.
``workspace`` (mm)
    Distance of the reference point inside the workspace box (inclusive).
``rod_rod_gap`` (mm)
    Rods as capsules (joint-centre segment, radius ``rod_diameter / 2``): the
    exact segment-segment distance of each of the 15 pairs minus the diameter.
``condition_number`` (dimensionless)
    ``bound - cond(J)`` of the dimensionless rod Jacobian: distance from a
    singularity.

Trajectory conditions (:func:`certify_trajectory`)
--------------------------------------------------
``rod_velocity`` (mm/s), ``rod_acceleration`` (mm/s^2), ``end_velocity`` (mm/s,
``|v|`` at t = 0 and t_f against ``rest_tolerance``), ``end_acceleration``,
``fk_convergence`` (mm residual of the Newton FK), ``fk_position_deviation``
(mm) and ``fk_rotation_deviation`` (deg) of the FK pose from the nearest
desired pose (path deviation, paper Fig. 9), and ``endpoint_position`` (mm) /
``endpoint_rotation`` (deg): FK at 0 and t_f against the start and goal.

Resolution and what holds between samples
-----------------------------------------
The trajectory is sampled uniformly in time (``dt_s``, at least
``min_samples``). Between samples ``k`` and ``k+1`` no point of the moving body
(platform joints, fragment, reference point) moves more than
``delta_k = |dp| + rho * dtheta`` (``rho`` = farthest body point from the
platform origin), so a margin ``m`` with rate bound ``L`` per mm of ``delta`` is
at least ``(m_k + m_{k+1} - L delta_k) / 2`` on the whole interval. The
certificate reports, per geometric condition, the worse of the sampled and of
this interval bound: rod length and clearances ``L = 1``; rod-rod gap ``L = 2``;
workspace ``L = 1`` on ``|dp|``; hinge angles ``delta_k / l_min + dtheta``
(radians). Exceptions, judged at the samples: the condition number (no useful
rate bound; it is a distance-from-singularity guard, not a collision), and the
bone clearance on intervals that touch the bone (docking contact) (margin at
most the contact tolerance). ``max_point_step_mm`` reports the largest
``delta_k``. Rod velocity and acceleration are checked at the samples *and*
against the trajectory's exact maxima when it provides them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from planning.errors import InvalidInputError
from planning.pose import rotation_angle_rad
from planning.robot import (
    condition_number,
    forward_kinematics_path,
    inverse_kinematics,
)
from planning.scene import PlanningProblem, Scene
from planning.units import FloatArray, deg_from_rad

DEFAULT_CONDITION_NUMBER_MAX = 10.0
"""Default bound on the dimensionless Jacobian condition number (paper workspace: <= ~4.1)."""
DEFAULT_FK_TOLERANCE_MM = 0.1
"""Default bound on the path deviation of the actual (FK) motion, mm."""
DEFAULT_FK_TOLERANCE_DEG = 0.1
"""Default bound on the rotation deviation of the actual (FK) motion, deg."""
DEFAULT_REST_TOLERANCE = 1e-9
"""|v| (mm/s) and |a| (mm/s^2) allowed at t = 0 and t = t_f ("at rest")."""
DEFAULT_DT_S = 0.01
DEFAULT_MIN_SAMPLES = 2001
MAX_SAMPLES = 400_000

STATE_CONDITIONS = (
    "rod_length",
    "hinge_angle",
    "obstacle_clearance",
    "bone_clearance",
    "workspace",
    "rod_rod_gap",
    "condition_number",
)
CONTACT_TOLERANCE_MM = 1e-6
"""Fragment-bone penetration accepted as docking contact (the planner's default too)."""
STATE_UNITS = {
    "rod_length": "mm",
    "hinge_angle": "deg",
    "obstacle_clearance": "mm",
    "bone_clearance": "mm",
    "workspace": "mm",
    "rod_rod_gap": "mm",
    "condition_number": "1",
}

StateMargins = Callable[[FloatArray, FloatArray], dict[str, FloatArray]]
"""``(positions (N, 3) mm, rotations (N, 3, 3)) -> {condition: (N,) margin}``; >= 0 is valid."""


# --------------------------------------------------------------------------------------
# geometric kernels (vectorised, first principles)
# --------------------------------------------------------------------------------------


def capped_cylinder_sdf_mm(
    local_points_mm: ArrayLike, radius_mm: float, z_min_mm: float, z_max_mm: float
) -> FloatArray:
    """Exact signed distance to a solid capped cylinder about the local z axis.

    Parameters
    ----------
    local_points_mm : (..., 3) float
        Points in the cylinder's frame (axis = local z through the origin).
    radius_mm, z_min_mm, z_max_mm : float
        The solid is ``x^2 + y^2 <= r^2, z_min <= z <= z_max``.

    Returns
    -------
    (...,) float
        Negative inside (minus the depth), zero on the surface, positive outside.
    """
    x = np.asarray(local_points_mm, dtype=float)
    radial = np.hypot(x[..., 0], x[..., 1]) - radius_mm
    axial = np.maximum(z_min_mm - x[..., 2], x[..., 2] - z_max_mm)
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    inside = np.minimum(np.maximum(radial, axial), 0.0)
    return np.asarray(outside + inside, dtype=float)


def segment_distance_mm(
    p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray
) -> FloatArray:
    """Exact distance between segments ``p1 q1`` and ``p2 q2``, batched over ``(..., 3)``.

    Closest points by clamped parameters (Ericson, *Real-Time Collision
    Detection*, 5.1.9); segments must have non-zero length (rods do).
    """
    return _closest_points(p1, q1, p2, q2)[2]


def _closest_points(
    p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Closest points of two segments and their distance (see :func:`segment_distance_mm`)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0, 1))
    t = (b * s + f) / e
    low = t < 0.0
    high = t > 1.0
    s = np.where(low, np.clip(-c / a, 0.0, 1.0), s)
    s = np.where(high, np.clip((b - c) / a, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return c1, c2, np.asarray(np.linalg.norm(c1 - c2, axis=-1), dtype=float)


_ROD_PAIRS = np.array([(i, j) for i in range(6) for j in range(i + 1, 6)])


def _fibonacci_sphere(n: int) -> FloatArray:
    k = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * k / n)
    azimuth = np.pi * (1.0 + np.sqrt(5.0)) * k
    return np.stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)], axis=-1
    )


_SAT_DIRECTIONS = _fibonacci_sphere(64)


def _cylinder_support(e0: FloatArray, e1: FloatArray, radius: float, d: FloatArray) -> FloatArray:
    """``max_{x in cylinder} d . x`` for unit ``d`` (..., 3); end-disc centres ``e0``, ``e1``."""
    axis = e1 - e0
    u = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    du = np.sum(d * u, axis=-1)
    perp = np.sqrt(np.maximum(1.0 - du**2, 0.0))
    return np.asarray(
        np.maximum(np.sum(d * e0, axis=-1), np.sum(d * e1, axis=-1)) + radius * perp, dtype=float
    )


def cylinders_clearance_lower_bound_mm(
    a0: FloatArray, a1: FloatArray, ra: float, b0: FloatArray, b1: FloatArray, rb: float
) -> FloatArray:
    """Separating-axis lower bound of the signed clearance of cylinder pairs ``(N,)``.

    ``a0``, ``a1`` (N, 3) and ``b0``, ``b1`` (N, 3) are end-disc centres. For every
    unit direction ``d``, ``min_B d.x - max_A d.x`` is at most the distance between
    the solids (and at most minus the depth when they overlap), so the maximum over
    any set of directions is a valid lower bound; the set here makes it tight in
    the configurations that matter (coaxial docking, crossing or parallel axes).
    """
    n = a0.shape[0]
    ua, ub = a1 - a0, b1 - b0
    ca, cb, _ = _closest_points(a0, a1, b0, b1)
    cands = [ub, -ub, ua, -ua, np.cross(ua, ub), -np.cross(ua, ub), cb - ca]
    d = np.concatenate(
        [np.stack(cands, axis=1), np.broadcast_to(_SAT_DIRECTIONS, (n, *_SAT_DIRECTIONS.shape))],
        axis=1,
    )
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    ok = norm[..., 0] > 1e-12
    d = d / np.where(norm > 1e-12, norm, 1.0)
    sep = -_cylinder_support(b0[:, None], b1[:, None], rb, -d) - _cylinder_support(
        a0[:, None], a1[:, None], ra, d
    )
    return np.asarray(np.max(np.where(ok, sep, -np.inf), axis=1), dtype=float)


def state_margins(
    scene: Scene,
    positions_mm: ArrayLike,
    rotations: ArrayLike,
    condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX,
) -> dict[str, FloatArray]:
    """Margin of every state condition at ``N`` poses (see module docstring).

    Parameters
    ----------
    positions_mm : (N, 3) float
        Platform origin (fragment reference point), base frame.
    rotations : (N, 3, 3) float
        ``base_R_platform``.

    Returns
    -------
    dict of (N,) float
        Keys :data:`STATE_CONDITIONS`; units :data:`STATE_UNITS`; ``< 0`` is a violation.
    """
    g = scene.geometry
    p = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
    r = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    n = p.shape[0]
    ik = inverse_kinematics(g, p, r)
    lengths = ik.rod_lengths_mm
    rod = np.minimum(lengths - g.rod_length_min_mm, g.rod_length_max_mm - lengths).min(axis=1)
    hinge_rad = np.maximum(ik.base_hinge_rad.max(axis=1), ik.platform_hinge_rad.max(axis=1))
    hinge = deg_from_rad(g.hinge_max_rad - hinge_rad)

    clearance = np.full(n, np.inf)
    if scene.spheres:
        centers = scene.sphere_centers_mm
        radii = scene.sphere_radii_mm
        d = np.linalg.norm(p[:, None, :] - centers[None, :, :], axis=-1) - radii[None, :]
        clearance = np.minimum(clearance, d.min(axis=1))
        if scene.fragment is not None:
            # sphere centres in the platform frame; fragment axis along platform -z
            local = np.einsum("nji,nkj->nki", r, centers[None, :, :] - p[:, None, :])
            frag = capped_cylinder_sdf_mm(
                local, scene.fragment.radius_mm, -scene.fragment.length_mm, 0.0
            )
            clearance = np.minimum(clearance, (frag - radii[None, :]).min(axis=1))
    bone_clearance = np.full(n, np.inf)
    if scene.bone is not None:
        b = scene.bone
        local_b = p - np.array([b.center_xy_mm[0], b.center_xy_mm[1], 0.0])
        bone_clearance = capped_cylinder_sdf_mm(local_b, b.radius_mm, b.z_min_mm, b.z_max_mm)
        if scene.fragment is not None:
            f = scene.fragment
            a0 = p  # fragment end face at the reference point, axis along platform -z
            a1 = p - f.length_mm * r[:, :, 2]
            xy = np.array([b.center_xy_mm[0], b.center_xy_mm[1]])
            b0 = np.broadcast_to(np.array([*xy, b.z_min_mm]), (n, 3))
            b1 = np.broadcast_to(np.array([*xy, b.z_max_mm]), (n, 3))
            lower = cylinders_clearance_lower_bound_mm(a0, a1, f.radius_mm, b0, b1, b.radius_mm)
            bone_clearance = np.minimum(bone_clearance, lower)
        bone_clearance = bone_clearance + CONTACT_TOLERANCE_MM
    box = np.minimum(p - scene.workspace.low_mm, scene.workspace.high_mm - p).min(axis=1)

    base = np.broadcast_to(g.base_joints_mm, (n, 6, 3))
    tips = base + ik.rod_unit * lengths[..., None]
    i, j = _ROD_PAIRS[:, 0], _ROD_PAIRS[:, 1]
    gaps = segment_distance_mm(base[:, i], tips[:, i], base[:, j], tips[:, j])
    rod_gap = gaps.min(axis=1) - g.rod_diameter_mm

    cond = condition_number_max - condition_number(g, p, r)
    return {
        "rod_length": np.asarray(rod, dtype=float),
        "hinge_angle": np.asarray(hinge, dtype=float),
        "obstacle_clearance": np.asarray(clearance, dtype=float),
        "bone_clearance": np.asarray(bone_clearance, dtype=float),
        "workspace": np.asarray(box, dtype=float),
        "rod_rod_gap": np.asarray(rod_gap, dtype=float),
        "condition_number": np.asarray(cond, dtype=float),
    }


def scene_state_margins(
    scene: Scene, condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX
) -> StateMargins:
    """:func:`state_margins` bound to a scene, as the smoother's validity callable."""

    def margins(positions_mm: FloatArray, rotations: FloatArray) -> dict[str, FloatArray]:
        return state_margins(scene, positions_mm, rotations, condition_number_max)

    # the scene travels with the callable (e.g. for the fixator's strut-by-strut checks)
    setattr(margins, "scene", scene)  # noqa: B010
    setattr(margins, "condition_number_max", condition_number_max)  # noqa: B010
    return margins


# --------------------------------------------------------------------------------------
# the certificate
# --------------------------------------------------------------------------------------


class TimedRodTrajectory(Protocol):
    """What the certificate needs of a trajectory: rod lengths and derivatives in time."""

    @property
    def duration_s(self) -> float: ...

    def evaluate(self, t_s: ArrayLike, derivative: int = 0) -> FloatArray:
        """``(N, 6)`` rod lengths (mm) or their ``derivative``-th time derivative."""
        ...


@dataclass(frozen=True)
class CertificateLimits:
    """Everything the certificate checks against (bounded, documented fields).

    Attributes
    ----------
    v_max_mm_s, a_max_mm_s2 : float
        Rod velocity and acceleration limits, per rod.
    fk_tolerance_mm, fk_tolerance_deg : float
        Largest allowed deviation of the actual (FK) motion from the desired path,
        and of the FK end poses from the start and goal.
    condition_number_max : float
        Upper bound on the dimensionless Jacobian condition number.
    rest_tolerance : float
        ``|v|`` (mm/s) and ``|a|`` (mm/s^2) allowed at both ends.
    dt_s : float
        Sampling step; at least ``min_samples`` samples are taken.
    """

    v_max_mm_s: float
    a_max_mm_s2: float
    fk_tolerance_mm: float = DEFAULT_FK_TOLERANCE_MM
    fk_tolerance_deg: float = DEFAULT_FK_TOLERANCE_DEG
    condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX
    rest_tolerance: float = DEFAULT_REST_TOLERANCE
    dt_s: float = DEFAULT_DT_S
    min_samples: int = DEFAULT_MIN_SAMPLES

    def __post_init__(self) -> None:
        for name in (
            "v_max_mm_s",
            "a_max_mm_s2",
            "fk_tolerance_mm",
            "fk_tolerance_deg",
            "condition_number_max",
            "rest_tolerance",
            "dt_s",
        ):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0):
                raise InvalidInputError(f"certificate limit {name} must be > 0, got {value}")
        if self.condition_number_max < 1.0:
            raise InvalidInputError(
                f"condition_number_max must be >= 1, got {self.condition_number_max}"
            )
        if not 2 <= self.min_samples <= MAX_SAMPLES:
            raise InvalidInputError(
                f"min_samples must be in [2, {MAX_SAMPLES}], got {self.min_samples}"
            )


@dataclass(frozen=True)
class ConditionResult:
    """Worst margin of one condition over the sampled trajectory (negative: violated)."""

    name: str
    passed: bool
    worst_margin: float
    unit: str
    at_t_s: float
    detail: str = ""

    def as_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "passed": self.passed,
            "worst_margin": self.worst_margin,
            "unit": self.unit,
            "at_t_s": self.at_t_s,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class Certificate:
    """Verdict of :func:`certify_trajectory`.

    ``passed`` is true only when every condition passed. ``failed`` names the
    conditions that did not.
    """

    passed: bool
    conditions: tuple[ConditionResult, ...]
    n_samples: int
    dt_s: float
    duration_s: float
    max_point_step_mm: float
    fk_max_deviation_mm: float
    fk_rms_deviation_mm: float
    fk_max_deviation_deg: float
    fk_rms_deviation_deg: float
    fk_times_s: FloatArray = field(repr=False)
    fk_positions_mm: FloatArray = field(repr=False)
    fk_rotations: FloatArray = field(repr=False)

    @property
    def failed(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.conditions if not c.passed)

    def condition(self, name: str) -> ConditionResult:
        for c in self.conditions:
            if c.name == name:
                return c
        raise KeyError(name)

    def as_dict(self) -> dict[str, object]:
        return {
            "passed": self.passed,
            "failed": list(self.failed),
            "conditions": [c.as_dict() for c in self.conditions],
            "n_samples": self.n_samples,
            "dt_s": self.dt_s,
            "duration_s": self.duration_s,
            "max_point_step_mm": self.max_point_step_mm,
            "fk_max_deviation_mm": self.fk_max_deviation_mm,
            "fk_rms_deviation_mm": self.fk_rms_deviation_mm,
            "fk_max_deviation_deg": self.fk_max_deviation_deg,
            "fk_rms_deviation_deg": self.fk_rms_deviation_deg,
        }


def _worst(
    name: str, margin: FloatArray, t_s: FloatArray, unit: str, detail: str = ""
) -> ConditionResult:
    m = np.asarray(margin, dtype=float)
    bad = np.isnan(m)
    if np.any(bad):  # NaN is a failure, never a pass (+inf: nothing to hit, e.g. no obstacle)
        k = int(np.argmax(bad))
        return ConditionResult(name, False, float("-inf"), unit, float(t_s[k]), "not a number")
    k = int(np.argmin(m))
    worst = float(m[k])
    return ConditionResult(name, worst >= 0.0, worst, unit, float(t_s[k]), detail)


def path_deviation(
    positions_mm: FloatArray,
    rotations: FloatArray,
    desired_positions_mm: FloatArray,
    desired_rotations: FloatArray,
    rotation_weight_mm_per_rad: float = 100.0,
) -> tuple[FloatArray, FloatArray]:
    """Deviation of poses from a densely sampled desired path (nearest desired pose).

    The nearest desired pose is found in the 6-D space (position mm, rotation
    vector relative to the first desired pose scaled by the weight) and refined by
    projection onto the two desired segments around it, so pure rotations are
    handled as well as translations.

    Returns
    -------
    deviation_mm : (N,) float
        Distance of each position from the projected desired position.
    deviation_rad : (N,) float
        Angle between each rotation and the desired rotation at that projection.
    """
    w = rotation_weight_mm_per_rad
    r0 = desired_rotations[0]
    ref = Rotation.from_matrix(r0)
    dz = np.concatenate(
        [
            desired_positions_mm,
            w * (ref.inv() * Rotation.from_matrix(desired_rotations)).as_rotvec(),
        ],
        axis=1,
    )
    z = np.concatenate(
        [positions_mm, w * (ref.inv() * Rotation.from_matrix(rotations)).as_rotvec()], axis=1
    )
    _, k = cKDTree(dz).query(z)
    k = np.asarray(k, dtype=int)
    best_pos = desired_positions_mm[k]
    best_rot = desired_rotations[k]
    best = np.linalg.norm(z - dz[k], axis=1)
    for lo in (k - 1, k):
        lo_c = np.clip(lo, 0, len(dz) - 2)
        a, b = dz[lo_c], dz[lo_c + 1]
        seg = b - a
        denom = np.maximum(np.einsum("ni,ni->n", seg, seg), 1e-300)
        s = np.clip(np.einsum("ni,ni->n", z - a, seg) / denom, 0.0, 1.0)
        proj = a + s[:, None] * seg
        dist = np.linalg.norm(z - proj, axis=1)
        better = dist < best
        if np.any(better):
            best = np.where(better, dist, best)
            pa = desired_positions_mm[lo_c]
            pb = desired_positions_mm[lo_c + 1]
            best_pos = np.where(better[:, None], pa + s[:, None] * (pb - pa), best_pos)
            rel = ref * Rotation.from_rotvec(proj[:, 3:] / w)
            best_rot = np.where(better[:, None, None], rel.as_matrix(), best_rot)
    dev_mm = np.linalg.norm(positions_mm - best_pos, axis=1)
    dev_rad = rotation_angle_rad(rotations, best_rot)
    return np.asarray(dev_mm, dtype=float), np.asarray(dev_rad, dtype=float)


@dataclass(frozen=True)
class SequenceConditions:
    """State conditions of a sampled continuous motion, held between samples too.

    Attributes
    ----------
    conditions : tuple of ConditionResult
        One per :data:`STATE_CONDITIONS`, each the worse of the sampled margin and the
        between-samples bound (module docstring, "Resolution").
    max_point_step_mm : float
        Largest ``delta_k`` (how far any body point moves between two samples).
    """

    conditions: tuple[ConditionResult, ...]
    max_point_step_mm: float


def pose_sequence_conditions(
    scene: Scene,
    positions_mm: ArrayLike,
    rotations: ArrayLike,
    t: ArrayLike,
    condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX,
    valid: ArrayLike | None = None,
) -> SequenceConditions:
    """Check a densely sampled *continuous* motion of the platform (any parameter).

    Used by the trajectory certificate (the FK motion in time) and by the fixator
    prescription (the motion along one strut's change): the margins of every state
    condition at the samples, and between consecutive samples the rate bound of the
    module docstring, so the verdict holds for the whole continuous motion provided
    consecutive samples are consecutive states of that motion.

    Parameters
    ----------
    positions_mm : (N, 3) float
    rotations : (N, 3, 3) float
    t : (N,) float
        Label of each sample (time in s, or any monotone parameter), reported as ``at_t_s``.
    valid : (N,) bool, optional
        Samples known to be bad (e.g. non-converged FK) count as violations.
    """
    g = scene.geometry
    pos = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
    rot = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    t = np.asarray(t, dtype=float).reshape(-1)
    n = pos.shape[0]
    if rot.shape[0] != n or t.shape[0] != n or n < 1:
        raise InvalidInputError(
            f"pose sequence needs matching positions, rotations and labels, got {n}, "
            f"{rot.shape[0]}, {t.shape[0]}"
        )
    ok = np.ones(n, dtype=bool) if valid is None else np.asarray(valid, dtype=bool).reshape(-1)
    out: list[ConditionResult] = []
    # resolution: a bound on how far any point of the moving body (platform joints,
    # fragment) travels between consecutive samples: |dp| + rho * dtheta
    rho = float(np.max(np.linalg.norm(g.platform_joints_mm, axis=1)))
    if scene.fragment is not None:
        rho = max(rho, float(np.hypot(scene.fragment.radius_mm, scene.fragment.length_mm)))
    dp = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    dth = rotation_angle_rad(rot[:-1], rot[1:])
    delta = dp + rho * dth
    max_step = float(np.nanmax(delta)) if n > 1 else 0.0

    safe_pos = np.nan_to_num(pos, nan=1e6)
    margins = state_margins(scene, safe_pos, rot, condition_number_max)
    l_min = max(float(g.rod_length_min_mm) - max_step, 1e-9)
    rate = {  # how much each margin can drop per interval (see module docstring)
        "rod_length": delta,
        "hinge_angle": deg_from_rad(delta / l_min + dth),
        "obstacle_clearance": delta,
        "bone_clearance": delta,
        "workspace": dp,
        "rod_rod_gap": 2.0 * delta,
    }
    t_mid = 0.5 * (t[:-1] + t[1:])
    for name in STATE_CONDITIONS:
        m = np.where(ok, margins[name], -np.inf)
        sampled = _worst(name, m, t, STATE_UNITS[name])
        if name not in rate or n < 2:
            out.append(sampled)
            continue
        with np.errstate(invalid="ignore"):  # inf - inf where nothing is near (no obstacle)
            between = np.where(
                np.isinf(m[:-1]) & np.isinf(m[1:]) & (m[:-1] > 0),
                np.inf,
                0.5 * (m[:-1] + m[1:] - rate[name]),
            )
        if name == "bone_clearance":  # docking: contact intervals judged at samples
            contact = np.minimum(m[:-1], m[1:]) <= CONTACT_TOLERANCE_MM
            between = np.where(contact, np.inf, between)
        interval = _worst(name, between, t_mid, STATE_UNITS[name], "between samples")
        out.append(interval if interval.worst_margin < sampled.worst_margin else sampled)
    return SequenceConditions(tuple(out), max_step)


def certify_trajectory(
    problem: PlanningProblem,
    trajectory: TimedRodTrajectory,
    desired_positions_mm: ArrayLike,
    desired_rotations: ArrayLike,
    limits: CertificateLimits,
) -> Certificate:
    """Sample a timed rod trajectory densely and check every safety condition.

    Parameters
    ----------
    problem : PlanningProblem
        Scene (robot, obstacles, workspace), start and goal.
    trajectory : TimedRodTrajectory
        Rod lengths in time (e.g. :class:`planning.trajectory.RodTrajectory`).
    desired_positions_mm : (D, 3) float
        The desired path, densely sampled (spacing well below ``fk_tolerance_mm``).
    desired_rotations : (D, 3, 3) float
    limits : CertificateLimits

    Returns
    -------
    Certificate
        ``passed`` and, per condition, the worst margin, its unit and when it occurs.
    """
    scene = problem.scene
    g = scene.geometry
    tf = float(trajectory.duration_s)
    if not (np.isfinite(tf) and tf > 0):
        raise InvalidInputError(f"trajectory duration must be > 0 s, got {tf}")
    d_pos = np.asarray(desired_positions_mm, dtype=float).reshape(-1, 3)
    d_rot = np.asarray(desired_rotations, dtype=float).reshape(-1, 3, 3)
    if d_pos.shape[0] < 2 or d_rot.shape[0] != d_pos.shape[0]:
        raise InvalidInputError(
            f"desired path needs >= 2 matching samples, got {d_pos.shape[0]} positions "
            f"and {d_rot.shape[0]} rotations"
        )
    n = int(min(MAX_SAMPLES, max(limits.min_samples, np.ceil(tf / limits.dt_s) + 1)))
    t = np.linspace(0.0, tf, n)
    lengths = trajectory.evaluate(t, 0)
    vel = trajectory.evaluate(t, 1)
    acc = trajectory.evaluate(t, 2)
    out: list[ConditionResult] = []

    # kinematic limits of the actuators: samples, and the exact maxima when provided
    v_abs = np.abs(vel)
    a_abs = np.abs(acc)
    exact_v = getattr(trajectory, "max_abs_velocity_mm_s", None)
    exact_a = getattr(trajectory, "max_abs_acceleration_mm_s2", None)
    if exact_v is not None and exact_a is not None:
        kv = int(np.argmax(v_abs.max(axis=1)))
        ka = int(np.argmax(a_abs.max(axis=1)))
        v_abs[kv] = np.maximum(v_abs[kv], np.asarray(exact_v, dtype=float))
        a_abs[ka] = np.maximum(a_abs[ka], np.asarray(exact_a, dtype=float))
    out.append(
        _worst(
            "rod_velocity",
            limits.v_max_mm_s - v_abs.max(axis=1),
            t,
            "mm/s",
            f"rod {int(np.argmax(v_abs.max(axis=0))) + 1}",
        )
    )
    out.append(
        _worst(
            "rod_acceleration",
            limits.a_max_mm_s2 - a_abs.max(axis=1),
            t,
            "mm/s^2",
            f"rod {int(np.argmax(a_abs.max(axis=0))) + 1}",
        )
    )
    ends = np.array([0, n - 1])
    out.append(
        _worst("end_velocity", limits.rest_tolerance - v_abs[ends].max(axis=1), t[ends], "mm/s")
    )
    out.append(
        _worst(
            "end_acceleration", limits.rest_tolerance - a_abs[ends].max(axis=1), t[ends], "mm/s^2"
        )
    )

    # the motion the robot actually makes
    if np.any(~np.isfinite(lengths)) or np.any(lengths <= 0):
        raise InvalidInputError("trajectory produced non-finite or non-positive rod lengths")
    fk = forward_kinematics_path(g, lengths, problem.start.position_mm, problem.start.rotation)
    residual = np.where(fk.converged, fk.residual_mm, np.inf)
    out.append(_worst("fk_convergence", 1e-6 - residual, t, "mm", "Newton residual <= 1e-6 mm"))
    pos, rot = fk.position_mm, fk.rotation
    if not fk.all_converged:
        # keep the geometry checks meaningful: a non-converged sample is already a failure
        pos = np.where(fk.converged[:, None], pos, np.nan)

    dev_mm, dev_rad = path_deviation(np.nan_to_num(pos), rot, d_pos, d_rot)
    dev_mm = np.where(fk.converged, dev_mm, np.inf)
    dev_deg = deg_from_rad(dev_rad)
    out.append(_worst("fk_position_deviation", limits.fk_tolerance_mm - dev_mm, t, "mm"))
    out.append(_worst("fk_rotation_deviation", limits.fk_tolerance_deg - dev_deg, t, "deg"))
    end_err_mm = np.array(
        [
            np.linalg.norm(pos[0] - problem.start.position_mm),
            np.linalg.norm(pos[-1] - problem.goal.position_mm),
        ]
    )
    end_err_deg = deg_from_rad(
        rotation_angle_rad(rot[[0, -1]], np.stack([problem.start.rotation, problem.goal.rotation]))
    )
    out.append(
        _worst(
            "endpoint_position",
            limits.fk_tolerance_mm - end_err_mm,
            t[ends],
            "mm",
            "FK pose at t=0 vs start, at t_f vs goal",
        )
    )
    out.append(
        _worst(
            "endpoint_rotation",
            limits.fk_tolerance_deg - end_err_deg,
            t[ends],
            "deg",
            "FK pose at t=0 vs start, at t_f vs goal",
        )
    )

    sequence = pose_sequence_conditions(
        scene, pos, rot, t, limits.condition_number_max, valid=fk.converged
    )
    out.extend(sequence.conditions)
    max_step = sequence.max_point_step_mm
    conv = fk.converged
    return Certificate(
        passed=all(c.passed for c in out),
        conditions=tuple(out),
        n_samples=n,
        dt_s=float(t[1] - t[0]),
        duration_s=tf,
        max_point_step_mm=max_step,
        fk_max_deviation_mm=float(np.max(dev_mm)),
        fk_rms_deviation_mm=float(np.sqrt(np.mean(np.square(dev_mm[conv]))))
        if conv.any()
        else float("inf"),
        fk_max_deviation_deg=float(np.max(dev_deg)),
        fk_rms_deviation_deg=float(np.sqrt(np.mean(np.square(dev_deg[conv]))))
        if conv.any()
        else float("inf"),
        fk_times_s=t,
        fk_positions_mm=pos,
        fk_rotations=rot,
    )
