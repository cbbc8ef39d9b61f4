"""The independent dense check of a final timed trajectory (the certificate).

Nothing here calls the planner's collision or validity code: every clearance is
computed from first principles (this module and :mod:`planning._certify_geometry`),
and the robot's motion is the one the *fitted rod lengths* produce (forward
kinematics), not the desired path.

Sign convention
---------------
Every condition is reported as a *margin* in its own unit: ``limit - value`` for
an upper limit, ``value - limit`` for a lower one, a signed distance minus the
required offsets for a clearance. **A negative margin is a violation**; zero passes
(limits inclusive). Each condition is the minimum of named *components* (e.g.
``"rod 1 vs sphere 2 'nerve'"``); a result's ``detail`` names the worst one.

Offsets
-------
Safety distances are uniform offsets of the solids (Minkowski sums with a ball:
rounded edges, end faces grown like the sides): a clearance is the signed distance
between the bare solids minus the offsets of both. ``Sphere.radius_mm`` already
contains the sphere's margin. The *bone* offset tapers near the scene's dock
points (:func:`planning.scene.tapered_margin_mm`) for the reference point and the
fragment; the fragment's own offset, rods and rings always keep the full offsets
(as the planner's validity does).

State conditions (functions of one pose, :func:`state_margins`)
---------------------------------------------------------------
``rod_length`` (mm)
    ``min(l_i - l_min, l_max - l_i)`` over the six rods; with strut sizes, ``l_min``
    and ``l_max`` of each strut are its active size's
    (:attr:`planning.robot.HexapodGeometry.rod_length_limits_mm`).
``hinge_angle`` (deg)
    ``hinge_max - angle`` over the twelve universal hinges.
``obstacle_clearance`` (mm)
    Fragment reference point (platform origin) to every keep-out sphere
    (``|p - c| - r``) and, when a fragment cylinder is given, the solid fragment to
    every sphere (exact signed distance from the sphere centre to the capped
    cylinder, minus the radius and the fragment's offset).
``bone_clearance`` (mm)
    The proximal bone (a reduction *ends* in contact with it): the reference point's
    exact signed distance to the capped bone cylinder (paper eq. 1) minus the
    tapered bone offset and, when a fragment cylinder is given, the solid-solid
    clearance of fragment and bone minus the tapered bone offset and the
    fragment's offset; plus the
    docking contact tolerance ``CONTACT_TOLERANCE_MM``.
``workspace`` (mm)
    Distance of the reference point inside the workspace box (inclusive).
``rod_rod_gap`` (mm)
    Rods as capsules (joint-centre segment, radius ``rod_diameter / 2``): the
    exact segment-segment distance of each of the 15 pairs minus the diameter.
``rod_obstacle_clearance`` (mm)
    The whole robot: each rod's capsule against every sphere (exact
    point-segment distance), the bone solid with its full offset and the solid
    fragment with its offset (segment vs capped cylinder, solid-solid clearance).
``ring_clearance`` (mm)
    Only when the geometry models the rings (``ring_tube_radius_mm > 0``; ``+inf``
    otherwise): tori of the tube radius about the ring centre lines. The base ring
    (plane z = 0 of the base frame) against every sphere (exact) and the fragment;
    the moving ring (plane z = 0 of the platform frame) against every sphere
    (exact) and the bone. Ring-solid pairs are bounded along the centre line (see
    "Exactness").
``condition_number`` (dimensionless)
    ``bound - cond(J)`` of the dimensionless rod Jacobian: distance from a
    singularity.

Exactness of the solid-solid clearance
--------------------------------------
Fragment-bone, rod-bone and rod-fragment clearances are GJK distances on the
exact support functions of the two capped cylinders (a rod's axis is a cylinder
of radius 0), reported by GJK's *dual* value, which is a lower bound of the signed
distance for any iterate, so the figure **never overstates** the clearance. When
the solids are apart it is exact within ``GJK_TOL_MM`` = 1e-4 mm (iterations stop
when primal and dual differ by less); measured against an independent
constrained optimisation (``benchmarks/bench_certificate.py``,
``tests/planning/test_certify_solids.py``) the error is below 1e-4 mm and never
of the wrong sign. Touching or overlapping solids get a conservative non-positive
figure (the larger of the GJK dual and a separating-axis bound; exact for coaxial
end-to-end and side-by-side contact). Pairs whose axis-segment bound is at least
``EXACT_BELOW_MM`` (20 mm) report that bound (a lower bound, >= 20 mm) instead.
Ring-solid pairs: the minimum of the solid's signed distance along the ring's
centre line (minus the tube radius) by hierarchical Lipschitz bounds on arcs:
never above, within 0.011 mm for a 450 mm ring (0.0036 mm for 150 mm) unless the
distance is flat along a long stretch of the ring
(:func:`planning._certify_geometry.circle_bound_slack_mm`).
Sphere, point and rod-rod figures are exact closed forms.
A mesh fragment or bone is checked through the certificate's own convex hull of
its vertices (:mod:`planning._certify_mesh`, never above the mesh's clearance):
GJK within 1e-4 mm when apart, a conservative depth when overlapping.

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
``min_samples``). Between samples ``k`` and ``k+1`` no point of a moving part
within ``rho`` of the platform origin moves more than
``delta_k(rho) = |dp| + rho * dtheta``; every point of a rod moves at most as far
as its platform joint (its base joint is fixed). Each component uses the ``rho``
of the parts it depends on: 0 for the reference point, the farthest platform
joint for rods and hinges, ``hypot(r, length)`` for the fragment, the moving
ring's outer radius (centre-line plus tube radius) for the moving ring. So a
component's margin ``m`` that drops by at most ``L delta_k(rho) + T |dp|`` is at
least ``(m_k + m_{k+1} - L delta_k(rho) - T |dp|) / 2`` on the whole interval,
and the certificate reports, per component, the worse of the sampled and of this
interval figure. ``L = 1`` for rod length, workspace (``rho = 0``) and every
clearance to a fixed obstacle; ``L = 2`` for rod-rod gaps and rod-fragment (both
bodies move); ``L = 0`` for the base ring against spheres (both fixed); ``T =
DOCKING_TAPER`` for bone clearances when the scene has dock points (the required
tapered margin grows by at most that per mm of the reference point's travel),
else 0; hinge angles drop by at most ``delta_k / l_min + dtheta`` (radians).
Exceptions, judged at the samples: the condition number (no useful rate bound;
it is a distance-from-singularity guard, not a collision), and the bone
clearance on intervals that touch the bone (docking contact: margin at most the
contact tolerance at one end). ``max_point_step_mm`` reports the largest
``delta_k`` of the whole body (:func:`body_radius_mm`).

Where both samples of an interval pass but the interval figure does not (the last
steps of an approach into docking contact shrink the margin as fast as the step),
:func:`certify_trajectory` re-samples the interval: FK of the trajectory at
``REFINE_SUBDIVISIONS`` intermediate times, up to ``REFINE_LEVELS`` times, and the
verdict is that of the merged sequence (``n_refined_samples`` counts the added
samples). :func:`pose_sequence_conditions` reports such intervals
(``unproven_intervals``) for callers that can re-sample their own motion.
Rod velocity and acceleration are checked at the samples *and* against the
trajectory's exact maxima when it provides them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from planning._certify_geometry import (
    capped_cylinder_sdf_mm,
    circle_solid_clearance_mm,
    convex_clearance_mm,
    point_segment_distance_mm,
    point_torus_distance_mm,
    segment_distance_mm,
)
from planning._certify_mesh import (
    CertHull,
    hull_cylinder_clearance_mm,
    hull_hull_clearance_mm,
    hull_segment_clearance_mm,
)
from planning.errors import InvalidInputError
from planning.pose import rotation_angle_rad
from planning.robot import (
    condition_number,
    forward_kinematics,
    forward_kinematics_path,
    inverse_kinematics,
)
from planning.scene import DOCKING_TAPER, PlanningProblem, Scene, tapered_margin_mm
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
    "rod_obstacle_clearance",
    "ring_clearance",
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
    "rod_obstacle_clearance": "mm",
    "ring_clearance": "mm",
    "condition_number": "1",
}


_ROD_PAIRS = np.array([(i, j) for i in range(6) for j in range(i + 1, 6)])

StateMargins = Callable[[FloatArray, FloatArray], dict[str, FloatArray]]
"""``(positions (N, 3) mm, rotations (N, 3, 3)) -> {condition: (N,) margin}``; >= 0 is valid."""


# --------------------------------------------------------------------------------------
# state conditions as named components (vectorised, first principles)
# --------------------------------------------------------------------------------------

EXACT_BELOW_MM = 20.0
"""Solid-solid pairs (fragment-bone, rod-bone, rod-fragment) get the exact GJK clearance
whenever their axis-segment bound is below this; above it that bound (>= this) is reported."""


@dataclass(frozen=True)
class _Component:
    """One named contribution to a state condition.

    Between two samples its margin drops by at most
    ``lip * (|dp| + rho_mm * dtheta) + taper * |dp|``: ``rho_mm`` is the farthest point
    of the moving part it depends on from the platform origin (0: the reference point
    only), ``taper`` the slope of a required margin that depends on the reference
    point's position (the dock taper). ``rate = "hinge"`` uses the hinge formula of the
    module docstring, ``"none"`` judges the component at the samples only.
    """

    label: str
    margin: FloatArray
    rho_mm: float = 0.0
    lip: float = 1.0
    taper: float = 0.0
    rate: str = "linear"


def _sphere_label(scene: Scene, j: int) -> str:
    name = scene.spheres[j].name
    return f"sphere {j + 1} '{name}'" if name else f"sphere {j + 1}"


def _state_components(
    scene: Scene, p: FloatArray, r: FloatArray, condition_number_max: float
) -> dict[str, list[_Component]]:
    """Every state condition as its named components, ``(N,)`` margins each."""
    g = scene.geometry
    n = p.shape[0]
    out: dict[str, list[_Component]] = {name: [] for name in STATE_CONDITIONS}
    ik = inverse_kinematics(g, p, r)
    lengths = ik.rod_lengths_mm
    lo_mm, hi_mm = g.rod_length_limits_mm  # per strut: the active strut size's range
    rod = np.minimum(lengths - lo_mm, hi_mm - lengths).min(axis=1)
    rho_joints = float(np.max(np.linalg.norm(g.platform_joints_mm, axis=1)))
    out["rod_length"].append(_Component("", rod, rho_joints))
    hinge_rad = np.maximum(ik.base_hinge_rad.max(axis=1), ik.platform_hinge_rad.max(axis=1))
    out["hinge_angle"].append(
        _Component("", deg_from_rad(g.hinge_max_rad - hinge_rad), rho_joints, rate="hinge")
    )

    frag, bone = scene.fragment, scene.bone
    centers = scene.sphere_centers_mm
    radii = scene.sphere_radii_mm
    rho_frag = 0.0 if frag is None else float(np.hypot(frag.radius_mm, frag.length_mm))
    # fragment: axis from the reference point along platform -z (end-disc centres)
    f0 = p
    f1 = None if frag is None else p - frag.length_mm * r[:, :, 2]
    local_spheres = np.einsum("nji,nkj->nki", r, centers[None, :, :] - p[:, None, :])
    # meshes: the certificate's own hulls (planning._certify_mesh), never above the truth
    fhull = None if frag is None or frag.mesh is None else CertHull.of(frag.mesh.vertices_mm)
    bhull = None if bone is None or bone.mesh is None else CertHull.of(bone.mesh.vertices_mm)
    if g.rings_modelled and (fhull is not None or bhull is not None):
        raise InvalidInputError("the rings cannot be certified with a mesh fragment or bone yet")
    for j in range(len(scene.spheres)):
        lab = _sphere_label(scene, j)
        d = np.linalg.norm(p - centers[j], axis=1) - radii[j]
        out["obstacle_clearance"].append(_Component(f"reference point vs {lab}", d))
        if frag is not None:
            if fhull is not None:
                cj = np.broadcast_to(centers[j], (n, 3))
                sdf = hull_segment_clearance_mm(fhull, cj, cj, p, r, EXACT_BELOW_MM)
            else:
                sdf = capped_cylinder_sdf_mm(
                    local_spheres[:, j], frag.radius_mm, -frag.length_mm, 0.0
                )
            m = sdf - radii[j] - frag.safety_distance_mm
            out["obstacle_clearance"].append(_Component(f"fragment vs {lab}", m, rho_frag))

    bone0 = bone1 = None
    if bone is not None:
        taper = DOCKING_TAPER if scene.dock_points_mm else 0.0
        cx, cy = float(bone.center_xy_mm[0]), float(bone.center_xy_mm[1])
        bone0 = np.array([cx, cy, bone.z_min_mm])
        bone1 = np.array([cx, cy, bone.z_max_mm])
        if bhull is not None:
            sdf = hull_segment_clearance_mm(bhull, p, p)
        else:
            sdf = capped_cylinder_sdf_mm(
                p - np.array([cx, cy, 0.0]), bone.radius_mm, bone.z_min_mm, bone.z_max_mm
            )
        need = tapered_margin_mm(scene, p, bone.safety_distance_mm)
        out["bone_clearance"].append(
            _Component("reference point vs bone", sdf - need + CONTACT_TOLERANCE_MM, taper=taper)
        )
        if frag is not None and f1 is not None:
            if fhull is not None and bhull is not None:
                solid = hull_hull_clearance_mm(fhull, p, r, bhull, exact_below_mm=EXACT_BELOW_MM)
            elif fhull is not None:
                solid = hull_cylinder_clearance_mm(
                    fhull, bone0, bone1, bone.radius_mm, p, r, EXACT_BELOW_MM
                )
            elif bhull is not None:
                solid = hull_cylinder_clearance_mm(
                    bhull, f0, f1, frag.radius_mm, exact_below_mm=EXACT_BELOW_MM
                )
            else:
                solid = convex_clearance_mm(
                    f0, f1, frag.radius_mm, bone0, bone1, bone.radius_mm, EXACT_BELOW_MM
                )
            # the bone's offset tapers near the dock points, the fragment's does not
            need = tapered_margin_mm(scene, p, bone.safety_distance_mm) + frag.safety_distance_mm
            out["bone_clearance"].append(
                _Component(
                    "fragment vs bone", solid - need + CONTACT_TOLERANCE_MM, rho_frag, taper=taper
                )
            )

    box = np.minimum(p - scene.workspace.low_mm, scene.workspace.high_mm - p).min(axis=1)
    out["workspace"].append(_Component("", box))

    base = np.broadcast_to(g.base_joints_mm, (n, 6, 3))
    tips = base + ik.rod_unit * lengths[..., None]
    i, j2 = _ROD_PAIRS[:, 0], _ROD_PAIRS[:, 1]
    gaps = segment_distance_mm(base[:, i], tips[:, i], base[:, j2], tips[:, j2])
    out["rod_rod_gap"].append(
        _Component("", gaps.min(axis=1) - g.rod_diameter_mm, rho_joints, lip=2.0)
    )

    # the whole robot: rods (capsules) against every obstacle
    rod_r = 0.5 * g.rod_diameter_mm
    for k in range(6):
        b_k = base[:, k]
        t_k = tips[:, k]
        for j in range(len(scene.spheres)):
            d = point_segment_distance_mm(centers[j][None, :], b_k, t_k) - rod_r - radii[j]
            out["rod_obstacle_clearance"].append(
                _Component(f"rod {k + 1} vs {_sphere_label(scene, j)}", d, rho_joints)
            )
        if bone is not None and bone0 is not None and bone1 is not None:
            if bhull is not None:
                d = hull_segment_clearance_mm(bhull, b_k, t_k, exact_below_mm=EXACT_BELOW_MM)
            else:
                d = convex_clearance_mm(b_k, t_k, 0.0, bone0, bone1, bone.radius_mm, EXACT_BELOW_MM)
            m = d - rod_r - bone.safety_distance_mm
            out["rod_obstacle_clearance"].append(_Component(f"rod {k + 1} vs bone", m, rho_joints))
        if frag is not None and f1 is not None:
            if fhull is not None:
                d = hull_segment_clearance_mm(fhull, b_k, t_k, p, r, EXACT_BELOW_MM)
            else:
                d = convex_clearance_mm(b_k, t_k, 0.0, f0, f1, frag.radius_mm, EXACT_BELOW_MM)
            m = d - rod_r - frag.safety_distance_mm
            out["rod_obstacle_clearance"].append(
                _Component(f"rod {k + 1} vs fragment", m, max(rho_joints, rho_frag), lip=2.0)
            )

    if g.rings_modelled:
        out["ring_clearance"].extend(_ring_components(scene, p, r, local_spheres))

    cond = condition_number_max - condition_number(g, p, r)
    out["condition_number"].append(_Component("", np.asarray(cond, dtype=float), rate="none"))
    return out


def _ring_components(
    scene: Scene, p: FloatArray, r: FloatArray, local_spheres: FloatArray
) -> list[_Component]:
    """Base ring vs spheres and the fragment; moving ring vs spheres and the bone (tori)."""
    g = scene.geometry
    n = p.shape[0]
    tube = g.ring_tube_radius_mm
    frag, bone = scene.fragment, scene.bone
    centers = scene.sphere_centers_mm
    radii = scene.sphere_radii_mm
    out: list[_Component] = []
    rho_frag = 0.0 if frag is None else float(np.hypot(frag.radius_mm, frag.length_mm))
    rho_ring = g.platform_ring_radius_mm + tube
    ex = np.broadcast_to(np.array([1.0, 0.0, 0.0]), (n, 3))
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), (n, 3))
    if g.base_ring_radius_mm > 0.0:
        for j in range(len(scene.spheres)):
            d = float(point_torus_distance_mm(centers[j], g.base_ring_radius_mm, tube)) - radii[j]
            out.append(
                _Component(f"base ring vs {_sphere_label(scene, j)}", np.full(n, d), lip=0.0)
            )
        if frag is not None:

            def frag_sdf(pts: FloatArray, lanes: np.ndarray) -> FloatArray:
                local = np.einsum("nji,nsj->nsi", r[lanes], pts - p[lanes, None, :])
                return capped_cylinder_sdf_mm(local, frag.radius_mm, -frag.length_mm, 0.0)

            d = circle_solid_clearance_mm(frag_sdf, np.zeros((n, 3)), ex, ey, g.base_ring_radius_mm)
            m = d - tube - frag.safety_distance_mm
            out.append(_Component("base ring vs fragment", m, rho_frag))
    if g.platform_ring_radius_mm > 0.0:
        for j in range(len(scene.spheres)):
            d = point_torus_distance_mm(local_spheres[:, j], g.platform_ring_radius_mm, tube)
            out.append(
                _Component(f"moving ring vs {_sphere_label(scene, j)}", d - radii[j], rho_ring)
            )
        if bone is not None:
            shift = np.array([bone.center_xy_mm[0], bone.center_xy_mm[1], 0.0])

            def bone_sdf(pts: FloatArray, lanes: np.ndarray) -> FloatArray:
                return capped_cylinder_sdf_mm(
                    pts - shift, bone.radius_mm, bone.z_min_mm, bone.z_max_mm
                )

            d = circle_solid_clearance_mm(
                bone_sdf, p, r[:, :, 0], r[:, :, 1], g.platform_ring_radius_mm
            )
            out.append(
                _Component("moving ring vs bone", d - tube - bone.safety_distance_mm, rho_ring)
            )
    return out


def _as_poses(positions_mm: ArrayLike, rotations: ArrayLike) -> tuple[FloatArray, FloatArray]:
    p = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
    r = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    if r.shape[0] != p.shape[0]:
        raise InvalidInputError(
            f"need one rotation per position, got {p.shape[0]} positions and {r.shape[0]} rotations"
        )
    return p, r


def _reduce(components: list[_Component], n: int) -> FloatArray:
    if not components:
        return np.full(n, np.inf)
    return np.asarray(np.min(np.stack([c.margin for c in components]), axis=0), dtype=float)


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
        Keys :data:`STATE_CONDITIONS`; units :data:`STATE_UNITS`; ``< 0`` is a violation;
        ``+inf`` where there is nothing to hit (e.g. no obstacle, rings not modelled).
    """
    p, r = _as_poses(positions_mm, rotations)
    comps = _state_components(scene, p, r, condition_number_max)
    return {name: _reduce(comps[name], p.shape[0]) for name in STATE_CONDITIONS}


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
    n_refined_samples: int = 0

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
            "n_refined_samples": self.n_refined_samples,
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
    unproven_intervals : (M,) int
        Intervals ``k`` (samples ``k``, ``k+1``) where some component passes at both
        samples but its between-samples bound does not: sampling more finely there
        may prove them (:func:`certify_trajectory` does).
    """

    conditions: tuple[ConditionResult, ...]
    max_point_step_mm: float
    unproven_intervals: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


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

    Returns
    -------
    SequenceConditions
        One result per :data:`STATE_CONDITIONS`; its ``detail`` names the worst
        component (e.g. ``"rod 1 vs sphere 2 'nerve'"``) and says ``"between samples"``
        when the interval bound is the worse figure.
    """
    return pose_sequences_conditions(
        scene, positions_mm, rotations, t, np.zeros(1, dtype=int), condition_number_max, valid
    )[0]


def pose_sequences_conditions(
    scene: Scene,
    positions_mm: ArrayLike,
    rotations: ArrayLike,
    t: ArrayLike,
    starts: ArrayLike,
    condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX,
    valid: ArrayLike | None = None,
) -> list[SequenceConditions]:
    """:func:`pose_sequence_conditions` of many motions at once: the same results.

    The motions' samples are given one after the other (``positions_mm`` ``(N, 3)``,
    ``rotations`` ``(N, 3, 3)``, labels ``t`` and ``valid`` ``(N,)``); motion ``i`` is
    rows ``starts[i]`` to ``starts[i + 1]`` (the last to ``N``). The state conditions of
    all samples are computed in one batch (they are row by row, so each motion's are
    those of its own call) and each motion is judged on its own rows, between-samples
    bounds included (never across two motions): what the fixator's order search asks
    of the 192 one-strut moves of a session, where a call per move costs ~1 ms of
    per-call overhead.
    """
    pos, rot = _as_poses(positions_mm, rotations)
    t = np.asarray(t, dtype=float).reshape(-1)
    n = pos.shape[0]
    at = np.asarray(starts, dtype=int).reshape(-1)
    if t.shape[0] != n or n < 1 or at.size < 1:
        raise InvalidInputError(
            f"pose sequences need matching positions, rotations and labels and at least one "
            f"motion, got {n}, {rot.shape[0]}, {t.shape[0]} and {at.size} motions"
        )
    ends = np.append(at[1:], n)
    if at[0] != 0 or np.any(ends <= at):
        raise InvalidInputError("pose sequences: starts must begin at 0 and increase")
    ok = np.ones(n, dtype=bool) if valid is None else np.asarray(valid, dtype=bool).reshape(-1)
    comps = _state_components(scene, np.nan_to_num(pos, nan=1e6), rot, condition_number_max)
    return _judge_sequences(scene, comps, pos, rot, t, ok, at)


def _judge_sequence(
    scene: Scene,
    comps: dict[str, list[_Component]],
    pos: FloatArray,
    rot: FloatArray,
    t: FloatArray,
    ok: np.ndarray,
) -> SequenceConditions:
    """Sampled and between-samples verdict of every condition from its components."""
    return _judge_sequences(scene, comps, pos, rot, t, ok, np.zeros(1, dtype=int))[0]


def _segment_worst(v: FloatArray, seg: np.ndarray, n_seg: int) -> tuple[FloatArray, np.ndarray]:
    """Per segment, what :func:`_worst` finds in its values: ``(worst, index)``.

    ``v`` holds the values of segments ``seg`` (non-decreasing ids in ``[0, n_seg)``).
    ``worst`` is the smallest value (``-inf`` where the segment has a NaN), ``index`` the
    position in ``v`` of its first occurrence (of the first NaN); segments without values
    get ``+inf`` and ``-1``."""
    worst = np.full(n_seg, np.inf)
    index = np.full(n_seg, -1, dtype=int)
    if v.size == 0:
        return worst, index
    present, first = np.unique(seg, return_index=True)
    mins = np.minimum.reduceat(v, first)
    worst[present] = mins
    rank = np.searchsorted(present, seg)
    hit = np.flatnonzero(v == mins[rank])  # NaN equals nothing
    got, at = np.unique(seg[hit], return_index=True)
    index[got] = hit[at]
    nan = np.flatnonzero(np.isnan(v))
    if nan.size:
        got, at = np.unique(seg[nan], return_index=True)
        worst[got] = -np.inf
        index[got] = nan[at]
    return worst, index


def _judge_sequences(
    scene: Scene,
    comps: dict[str, list[_Component]],
    pos: FloatArray,
    rot: FloatArray,
    t: FloatArray,
    ok: np.ndarray,
    starts: np.ndarray,
) -> list[SequenceConditions]:
    """The verdict of every condition for each of the motions (segments of the samples,
    motion ``i`` from row ``starts[i]``): sampled, and between consecutive samples of the
    same motion by the rate bound (never across two motions).

    Each condition's worst figure is its components' smallest (the first among equals),
    each component's the smaller of its worst sample and, when it has a rate and the
    motion two samples, its worst interval (the sample's among equals); a NaN margin is a
    failure at its first occurrence. All motions are evaluated in array operations over
    the whole batch (the fixator's order search judges a session's 192 moves at once).
    """
    g = scene.geometry
    n = pos.shape[0]
    at = np.asarray(starts, dtype=int)
    n_seg = at.size
    ends = np.append(at[1:], n)
    seg = np.repeat(np.arange(n_seg), ends - at)
    # resolution: a bound on how far any point of the moving body (platform joints,
    # fragment, moving ring, every point of a rod) travels between consecutive
    # samples: |dp| + rho * dtheta
    rho = body_radius_mm(scene)
    dp = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    dth = rotation_angle_rad(rot[:-1], rot[1:]) if n > 1 else np.zeros(0)
    iv = np.flatnonzero(seg[:-1] == seg[1:])  # the intervals inside a motion
    iseg = seg[iv]
    dp, dth = dp[iv], dth[iv]
    delta = dp + rho * dth
    # each motion's largest step: NaN when all its steps are (FK failed throughout)
    max_step = np.zeros(n_seg)
    if iv.size:
        finite = ~np.isnan(delta)
        max_step[np.unique(iseg)] = np.nan
        if finite.any():
            got, first = np.unique(iseg[finite], return_index=True)
            max_step[got] = np.maximum.reduceat(delta[finite], first)
    length_min = float(np.min(g.rod_length_limits_mm[0]))
    with np.errstate(invalid="ignore"):
        l_min = np.where(np.isnan(max_step), np.nan, np.maximum(length_min - max_step, 1e-9))
    t_mid = (0.5 * (t[:-1] + t[1:]))[iv] if n > 1 else np.zeros(0)
    unproven = np.zeros(iv.size, dtype=bool)
    results: list[list[ConditionResult]] = [[] for _ in range(n_seg)]
    for name in STATE_CONDITIONS:
        unit = STATE_UNITS[name]
        worst = np.full(n_seg, np.nan)  # NaN: no component yet
        when = np.zeros(n_seg)
        detail = np.full(n_seg, -1, dtype=int)  # index into labels
        labels: list[str] = []
        for c in comps[name]:
            m = np.where(ok, c.margin, -np.inf)
            w, k = _segment_worst(m, seg, n_seg)
            nan_s = np.isin(np.arange(n_seg), seg[np.isnan(m)])
            cw, ct = w, t[k]
            cd = np.where(nan_s, len(labels), len(labels) + 1)
            labels += ["not a number", c.label]
            if c.rate != "none" and iv.size:
                m0, m1 = m[iv], m[iv + 1]
                step = dp + c.rho_mm * dth  # how far the component's points move
                if c.rate == "hinge":
                    drop = deg_from_rad(step / l_min[iseg] + dth)
                else:
                    drop = c.lip * step + c.taper * dp
                with np.errstate(invalid="ignore"):  # inf - inf where nothing is near
                    between = np.where(
                        np.isinf(m0) & np.isinf(m1) & (m0 > 0), np.inf, 0.5 * (m0 + m1 - drop)
                    )
                if name == "bone_clearance":  # docking: contact intervals judged at samples
                    contact = np.minimum(m0, m1) <= CONTACT_TOLERANCE_MM
                    between = np.where(contact, np.inf, between)
                unproven |= (between < 0.0) & (m0 >= 0.0) & (m1 >= 0.0)
                bw, bk = _segment_worst(between, iseg, n_seg)
                nan_b = np.isin(np.arange(n_seg), iseg[np.isnan(between)])
                label = f"{c.label}, between samples" if c.label else "between samples"
                labels += [label]
                worse = bw < cw
                cw = np.where(worse, bw, cw)
                ct = np.where(worse, t_mid[np.maximum(bk, 0)], ct)
                cd = np.where(worse, np.where(nan_b, len(labels) - 3, len(labels) - 1), cd)
            better = np.isnan(worst) | (cw < worst)
            worst = np.where(better, cw, worst)
            when = np.where(better, ct, when)
            detail = np.where(better, cd, detail)
        for i in range(n_seg):
            if np.isnan(worst[i]):  # nothing to hit (e.g. rings not modelled, no obstacle)
                results[i].append(
                    ConditionResult(
                        name, True, float("inf"), unit, float(t[at[i]]), "nothing to check"
                    )
                )
            else:
                wi = float(worst[i])
                results[i].append(
                    ConditionResult(name, wi >= 0.0, wi, unit, float(when[i]), labels[detail[i]])
                )
    out: list[SequenceConditions] = []
    for i in range(n_seg):
        mine = iseg == i
        local = iv[mine & unproven] - at[i]
        out.append(SequenceConditions(tuple(results[i]), float(max_step[i]), local))
    return out


def body_radius_mm(scene: Scene) -> float:
    """``rho``: the farthest point of the moving body from the platform origin, mm.

    Platform joints, the fragment (solid cylinder) and, when modelled, the moving
    ring's outer edge (centre-line radius plus tube radius). Every point of a rod
    moves at most as far as its platform joint.
    """
    g = scene.geometry
    rho = float(np.max(np.linalg.norm(g.platform_joints_mm, axis=1)))
    if scene.fragment is not None:
        rho = max(rho, float(np.hypot(scene.fragment.radius_mm, scene.fragment.length_mm)))
    if g.rings_modelled:
        rho = max(rho, g.platform_ring_radius_mm + g.ring_tube_radius_mm)
    return rho


REFINE_LEVELS = 3
"""How many times intervals that pass at both samples but not in between are subdivided."""
REFINE_SUBDIVISIONS = 16
"""Sub-intervals per refined interval and level."""
MAX_REFINED_SAMPLES = 50_000
"""Cap on the extra FK samples a certificate may add."""


def _refined_sequence(
    scene: Scene,
    trajectory: TimedRodTrajectory,
    t: FloatArray,
    pos: FloatArray,
    rot: FloatArray,
    converged: np.ndarray,
    condition_number_max: float,
) -> tuple[SequenceConditions, int]:
    """:func:`pose_sequence_conditions`, re-sampling the intervals it cannot prove.

    An interval whose two samples pass but whose between-samples bound does not (e.g.
    the last steps of a docking approach, where the margin and the step shrink
    together) is subdivided into ``REFINE_SUBDIVISIONS`` by FK of the trajectory at the
    intermediate times, up to ``REFINE_LEVELS`` times; the verdict is that of the
    final, merged sample sequence. Returns it and the number of samples added.
    """
    g = scene.geometry
    comps = _state_components(scene, np.nan_to_num(pos, nan=1e6), rot, condition_number_max)
    seq = _judge_sequence(scene, comps, pos, rot, t, converged)
    added = 0
    sub = REFINE_SUBDIVISIONS
    frac = np.arange(1, sub) / sub
    for _ in range(REFINE_LEVELS):
        k = seq.unproven_intervals
        if k.size == 0 or added + k.size * (sub - 1) > MAX_REFINED_SAMPLES:
            break
        t_new = (t[k, None] + frac[None, :] * (t[k + 1] - t[k])[:, None]).reshape(-1)
        fk = forward_kinematics(
            g,
            trajectory.evaluate(t_new, 0),
            np.repeat(pos[k], sub - 1, axis=0),
            np.repeat(rot[k], sub - 1, axis=0),
        )
        new_pos = np.where(fk.converged[:, None], fk.position_mm, np.nan)
        fresh = _state_components(
            scene, np.nan_to_num(new_pos, nan=1e6), fk.rotation, condition_number_max
        )
        order = np.argsort(np.concatenate([t, t_new]), kind="stable")
        t = np.concatenate([t, t_new])[order]
        pos = np.concatenate([pos, new_pos])[order]
        rot = np.concatenate([rot, fk.rotation])[order]
        converged = np.concatenate([converged, fk.converged])[order]
        comps = {
            name: [
                replace(c, margin=np.concatenate([c.margin, f.margin])[order])
                for c, f in zip(comps[name], fresh[name], strict=True)
            ]
            for name in STATE_CONDITIONS
        }
        added += t_new.size
        seq = _judge_sequence(scene, comps, pos, rot, t, converged)
    return seq, added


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

    sequence, n_refined = _refined_sequence(
        scene, trajectory, t, pos, rot, fk.converged, limits.condition_number_max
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
        n_refined_samples=n_refined,
    )
