"""State validity and motion validation over a :class:`~planning.scene.Scene`.

A *state* is a full platform pose (position of the fragment reference point in
mm, ``base_R_platform``). Every margin is a uniform offset of its solid (rounded
edges, see :mod:`planning.scene`), and every clearance is inclusive: ``>= 0`` is
clear, as in the certificate. A state is **valid** when every one of these holds:

1. point model (paper eq. 1): the reference point lies in the workspace box,
   outside every keep-out sphere (effective radius, i.e. radius plus a_safe
   margin) and, when a bone cylinder is given, outside the bone offset by its
   safety distance (tapered to 0 near the scene's dock points,
   :func:`planning.scene.tapered_margin_mm`);
2. solid model (when the scene has a fragment cylinder): the fragment offset by
   its safety distance is clear of every keep-out sphere, and its clearance from
   the bone, minus the fragment's and the (tapered) bone safety distances, is
   ``>= -contact_tolerance_mm`` (docking ends in face contact);
3. kinematics: every rod length within ``[min, max]`` and all twelve hinge
   angles within the limit (inclusive, as :func:`planning.robot.feasible_mask`);
4. rod interference: no two rods, modelled as capsules of the geometry's
   ``rod_diameter_mm``, interpenetrate (surface gap >= 0);
5. the whole robot against the obstacles: each rod capsule (segment joint to
   joint) clear of every sphere (exact), of the bone offset by its safety
   distance (not tapered) and of the fragment offset by its own (exact to 1e-7
   mm, :func:`planning.collision.capsule_cylinder_clearance_mm`); with
   ``ring_tube_radius_mm > 0`` the base ring (torus in plane z = 0 of the base
   frame) clear of the spheres (exact) and of the offset fragment, and the moving
   ring (plane z = 0 of the platform frame) clear of the spheres and of the
   offset bone (torus-cylinder: a lower bound at most 2 sagittas, 0.36 mm for a
   150 mm ring, below the truth, :func:`planning.collision.torus_cylinder_clearance_mm`).
   The moving ring carries the fragment and the base ring is mounted on the
   bone: those two pairs are constant and not checked.

A fragment or bone given as a triangle mesh (``FragmentCylinder.mesh``,
``BoneCylinder.mesh``) replaces its cylinder in every one of these checks by its
convex hull (:mod:`planning.mesh`: GJK lower bounds, never above the mesh's true
clearance; the rings cannot be modelled with a mesh yet).

``clearance_mm`` of a state is the smallest signed obstacle clearance over all
of these bodies (mm; > 0 free, < 0 minus the penetration depth, see
:mod:`planning.collision`); it is ``+inf`` in an empty scene. Kinematic margins
are reported separately.

A *motion* between two poses is linear in position and slerp in rotation
(:func:`planning.pose.interpolate`). It is valid when both ends are valid and

* point model: the straight segment is clear of every sphere and of the true
  bone cylinder -- exact, closed form (the workspace is a box, hence convex, so
  the segment is inside when its ends are); the bone's offset, when it has one,
  is part of the certified margins below;
* everything else (kinematics, rod interference, solid model, rods and rings
  against obstacles, the bone offset) is *certified* from the margins at the
  two ends: along the motion every platform joint (and every rod and moving-ring
  point) moves at most ``|dp| + rho * angle``, which bounds how fast each margin
  can shrink (Lipschitz), so ``g0 + g1 >= L`` proves the margin stays >= 0
  throughout (see :meth:`MotionValidator.certified`). Motions the certificate
  cannot prove are sampled so that consecutive states are at most
  ``Resolution.translation_mm`` apart in position and ``Resolution.rotation_rad``
  in rotation (defaults 0.5 mm and 0.5 deg, the largest allowed), and every
  sampled interval must pass the same Lipschitz test -- except bone contact,
  which docking makes tight and which is judged at the samples alone. An
  interval failing only the fragment-bone cone (a fragment turning in near contact
  with the bone) is halved below the resolution, up to ``MotionValidator.subgrid_depth`` times,
  each piece passing its own cone (:meth:`MotionValidator._grid_ok`).

All checks are vectorised over states (and rods x obstacles); they are pure
functions of the scene and the poses (no global state), so validators pickle and
run in worker processes; the counters ``states_checked`` / ``motions_checked``
are plain attributes of the validator.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from planning.collision import (
    _GATHER_ALL,
    _PI,
    _PJ,
    ROD_PAIRS,
    capsule_cylinder_clearance_mm,
    cylinder_cylinder_clearance_mm,
    cylinder_cylinder_clearance_tangent_mm,
    cylinder_sphere_clearance_mm,
    cylinder_zcylinder_separation_lower_mm,
    point_cylinder_clearance_mm,
    point_sphere_clearance_mm,
    point_torus_clearance_mm,
    rod_capsule_gaps_from_rods_mm,
    rod_capsule_gaps_mm,
    segment_hits_zcylinder,
    torus_cylinder_clearance_mm,
)
from planning.errors import InvalidInputError
from planning.mesh import (
    mesh_cylinder_clearance_mm,
    mesh_mesh_clearance_mm,
    mesh_point_clearance_mm,
    mesh_segment_clearance_mm,
)
from planning.pose import Pose
from planning.robot import LimitViolation, inverse_kinematics, limit_violations, rod_vectors_mm
from planning.scene import DOCKING_TAPER, Scene, tapered_margin_mm
from planning.units import FloatArray

MAX_RESOLUTION_MM = 0.5
MARGINS_MEMO_ROWS = 1 << 15
"""States whose margins a :class:`StateValidator` keeps for later motion checks."""
MAX_RESOLUTION_RAD = float(np.deg2rad(0.5))


@dataclass(frozen=True)
class Resolution:
    """Sampling resolution of motion checks (largest spacing between checked states).

    Attributes
    ----------
    translation_mm : float in (0, 0.5]
    rotation_rad : float in (0, 0.5 deg]
    """

    translation_mm: float = MAX_RESOLUTION_MM
    rotation_rad: float = MAX_RESOLUTION_RAD

    def __post_init__(self) -> None:
        if not 0.0 < self.translation_mm <= MAX_RESOLUTION_MM:
            raise InvalidInputError(
                f"translation resolution {self.translation_mm} mm must be in (0, 0.5] mm"
            )
        if not 0.0 < self.rotation_rad <= MAX_RESOLUTION_RAD + 1e-15:
            raise InvalidInputError(
                f"rotation resolution {np.rad2deg(self.rotation_rad)} deg must be in (0, 0.5] deg"
            )

    @property
    def rotation_deg(self) -> float:
        return float(np.rad2deg(self.rotation_rad))


@dataclass(frozen=True)
class StateCheck:
    """Every condition of ``N`` states (see the module docstring for the rules).

    Every clearance is signed (mm, > 0 apart, < 0 penetration) and already has the
    safety offsets taken off; a state satisfies it when it is ``>= 0`` (inclusive,
    like the certificate), fragment-bone contact within the contact tolerance.

    Attributes
    ----------
    in_workspace : (N,) bool
    sphere_clearance_mm : (N, K) float
        Point model: reference point to each keep-out sphere.
    in_bone : (N,) bool
        Point model: reference point inside the offset bone (``bone_clearance_mm < 0``).
    bone_clearance_mm : (N,) float
        Point model: signed distance to the bone cylinder minus its (tapered) safety
        distance (``inf`` without one).
    fragment_sphere_clearance_mm : (N, K) float
        Solid model: fragment cylinder to each sphere minus the fragment's safety
        distance (``inf`` without a fragment).
    fragment_bone_clearance_mm : (N,) float
        Solid model: certified lower bound of the fragment-bone signed clearance minus
        the fragment's and the (tapered) bone safety distances.
    rod_lengths_mm : (N, 6) float
    base_hinge_rad, platform_hinge_rad : (N, 6) float
    rod_gap_mm : (N, 15) float
        Capsule surface gaps, pair order :data:`planning.collision.ROD_PAIRS`.
    rod_sphere_clearance_mm : (N, 6, K) float
        Rod capsules to each keep-out sphere (exact).
    rod_bone_clearance_mm : (N, 6) float
        Rod capsules to the bone minus its safety distance (not tapered; ``inf`` without).
    rod_fragment_clearance_mm : (N, 6) float
        Rod capsules to the fragment minus its safety distance (``inf`` without).
    ring_sphere_clearance_mm : (N, 2, K) float
        Base ring (0) and moving ring (1) tori to each sphere (exact; ``inf`` when the
        rings are not modelled).
    ring_bone_clearance_mm : (N,) float
        Moving ring to the bone minus its safety distance (lower bound, see
        :func:`planning.collision.torus_cylinder_clearance_mm`).
    ring_fragment_clearance_mm : (N,) float
        Base ring to the fragment minus its safety distance (lower bound).
    valid : (N,) bool
    """

    in_workspace: np.ndarray
    sphere_clearance_mm: FloatArray
    in_bone: np.ndarray
    bone_clearance_mm: FloatArray
    fragment_sphere_clearance_mm: FloatArray
    fragment_bone_clearance_mm: FloatArray
    rod_lengths_mm: FloatArray
    base_hinge_rad: FloatArray
    platform_hinge_rad: FloatArray
    rod_gap_mm: FloatArray
    rod_sphere_clearance_mm: FloatArray
    rod_bone_clearance_mm: FloatArray
    rod_fragment_clearance_mm: FloatArray
    ring_sphere_clearance_mm: FloatArray
    ring_bone_clearance_mm: FloatArray
    ring_fragment_clearance_mm: FloatArray
    rods_ok: np.ndarray
    hinges_ok: np.ndarray
    rod_gaps_ok: np.ndarray
    obstacles_ok: np.ndarray
    valid: np.ndarray

    @property
    def robot_clearance_mm(self) -> FloatArray:
        """``(N,)`` smallest clearance of the rods and rings from the obstacles, mm."""
        n = self.rod_bone_clearance_mm.shape[0]
        parts = [
            self.rod_bone_clearance_mm.min(axis=1),
            self.rod_fragment_clearance_mm.min(axis=1),
            self.ring_bone_clearance_mm,
            self.ring_fragment_clearance_mm,
        ]
        if self.sphere_clearance_mm.shape[1]:
            parts.append(self.rod_sphere_clearance_mm.reshape(n, -1).min(axis=1))
            parts.append(self.ring_sphere_clearance_mm.reshape(n, -1).min(axis=1))
        return np.asarray(np.min(np.stack(parts), axis=0), dtype=float)

    @property
    def clearance_mm(self) -> FloatArray:
        """``(N,)`` smallest signed obstacle clearance (point, solid model, rods, rings), mm."""
        parts = [self.bone_clearance_mm, self.fragment_bone_clearance_mm, self.robot_clearance_mm]
        if self.sphere_clearance_mm.shape[1]:
            parts.append(np.min(self.sphere_clearance_mm, axis=1))
            parts.append(np.min(self.fragment_sphere_clearance_mm, axis=1))
        return np.asarray(np.min(np.stack(parts), axis=0), dtype=float)


def _as_batch(positions_mm: ArrayLike, rotations: ArrayLike) -> tuple[FloatArray, FloatArray]:
    p = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
    r = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    if p.shape[0] != r.shape[0]:
        raise InvalidInputError(f"{p.shape[0]} positions do not match {r.shape[0]} rotations")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(r))):
        raise InvalidInputError("poses must be finite")
    return p, r


def _rod_point_distance_mm(q: FloatArray, w: FloatArray) -> FloatArray:
    """Distances of segments ``B -> B + q`` from points ``B + w`` (``(..., D)`` each,
    broadcasting): ``t = clip(w.q / q.q, 0, 1)``, ``|w - t q|``."""
    qq = np.einsum("...i,...i->...", q, q)
    wq = np.einsum("...i,...i->...", w, q)
    ww = np.einsum("...i,...i->...", w, w)
    t = wq / np.maximum(qq, 1e-300)
    _clip01(t)
    return np.asarray(np.sqrt(np.maximum(ww - t * (2.0 * wq - t * qq), 0.0)), dtype=float)


def _dot3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise dot product of ``(N, 3)`` arrays."""
    return np.asarray(_add(a * b, axis=1), dtype=float)


def _clip01(x: FloatArray) -> FloatArray:
    """``np.clip(x, 0, 1, out=x)`` as two ufunc calls (the same values, less overhead)."""
    np.maximum(x, 0.0, out=x)
    return np.asarray(np.minimum(x, 1.0, out=x), dtype=float)


_add = np.add.reduce
_min = functools.partial(np.minimum.reduce, axis=1)
"""Row minimum of an ``(N, C)`` array (``x.min(axis=1)`` without its Python wrappers)."""

GRID_SPLIT = 16
"""Coarse-to-fine motion checks split an uncertified interval into at most this many
pieces per level (:meth:`MotionValidator._grid_ok`)."""

REFINE_BELOW_MM = 30.0
"""Rod and ring clearances from cylinders are refined to exact below this (a bound above)."""
SOLID_FAR_SLACK_MM = 1.0
"""In :meth:`StateValidator.margins` the fragment-bone clearance is bracketed exactly
only below one grid step's fragment travel plus this (a bound above, see ``__post_init__``)."""
SCREEN_DEPTH_MM = 1e-9
""":meth:`StateValidator.screen_invalid` rejects states this deep inside (mm), far
beyond the rounding of a pose (see there)."""
NEAR_PART_RADII = 1.0
"""The fragment cylinder's *near part*: its first ``NEAR_PART_RADII * radius_mm`` of
length from the reference point (the fracture end, the part that docks); the rest is
its *far part*. The motion check's bone cone moves the near part by its own, shorter
lever ``hypot(near, radius)`` and bounds the far part by its own clearance (margins
column 12; :meth:`MotionValidator._cones`)."""


@dataclass(frozen=True)
class _Clearances:
    """The obstacle clearances of ``N`` states, offsets taken off (see :class:`StateCheck`)."""

    bone_point: FloatArray
    fragment_sphere: FloatArray
    fragment_bone: FloatArray
    rod_sphere: FloatArray
    rod_bone: FloatArray
    rod_fragment: FloatArray
    ring_sphere: FloatArray
    ring_bone: FloatArray
    ring_fragment: FloatArray


@dataclass
class StateValidator:
    """Validity of poses in ``scene``; counts the states it checks.

    Attributes
    ----------
    scene : Scene
    contact_tolerance_mm : float
        Allowed fragment-bone penetration (docking ends in contact), default 1e-6 mm.
    states_checked : int
    """

    scene: Scene
    contact_tolerance_mm: float = 1e-6
    states_checked: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.contact_tolerance_mm) and self.contact_tolerance_mm >= 0.0):
            raise InvalidInputError(
                f"contact_tolerance_mm must be >= 0, got {self.contact_tolerance_mm}"
            )
        s = self.scene
        g = s.geometry
        self._centers = s.sphere_centers_mm
        self._radii = s.sphere_radii_mm
        self._radii2 = self._radii**2
        self._k = len(s.spheres)
        self._rod_radius = 0.5 * g.rod_diameter_mm
        self._bone_sd = 0.0 if s.bone is None else float(s.bone.safety_distance_mm)
        self._frag_sd = 0.0 if s.fragment is None else float(s.fragment.safety_distance_mm)
        self._frag_mesh = None if s.fragment is None else s.fragment.mesh
        self._bone_mesh = None if s.bone is None else s.bone.mesh
        if g.rings_modelled and (self._frag_mesh is not None or self._bone_mesh is not None):
            raise InvalidInputError(
                f"ring_tube_radius_mm = {g.ring_tube_radius_mm:g} mm: the rings cannot be "
                "modelled with a mesh fragment or bone yet (limit: 0 with a mesh)"
            )
        self._w = self._centers[None, :, :] - g.base_joints_mm[:, None, :]  # (6, K, 3)
        # rod screens (:meth:`_clearances`): bone axis relative to the base joints in
        # xy, and the radius of the fragment's bounding ball
        self._bone_w_xy = np.zeros((6, 2))
        if s.bone is not None:
            self._bone_w_xy = (
                np.asarray(s.bone.center_xy_mm, dtype=float)[None] - (g.base_joints_mm[:, :2])
            )
        self._frag_ball_mm = 0.0
        if s.fragment is not None:
            self._frag_ball_mm = float(np.hypot(0.5 * s.fragment.length_mm, s.fragment.radius_mm))
        # margins (motion checks): a fragment-bone clearance this large needs no more
        # than the axes' bound, as every grid step of a motion check (resolution at most
        # MAX_RESOLUTION_MM and _RAD) moves the fragment less: its cone passes with any
        # value this large at both ends (MotionValidator.certified)
        self._margins_solid_far_mm = REFINE_BELOW_MM
        if s.fragment is not None:
            reach = MAX_RESOLUTION_MM + np.hypot(s.fragment.length_mm, s.fragment.radius_mm) * (
                MAX_RESOLUTION_RAD
            )
            self._margins_solid_far_mm = float(min(REFINE_BELOW_MM, reach + SOLID_FAR_SLACK_MM))
        # the fragment's near part (the first NEAR_PART_RADII radii of its length from
        # the reference point) and far part, for the far-part bone column (12) of the
        # margins and the motion check's split bone cone (MotionValidator._cones): only
        # a cylinder fragment and a cylinder bone, and only when the far part is not empty
        self.near_part_mm: float | None = None
        f = s.fragment
        if f is not None and s.bone is not None and f.mesh is None and s.bone.mesh is None:
            near = NEAR_PART_RADII * f.radius_mm
            if near < f.length_mm:
                self.near_part_mm = float(near)
        self._ww = np.einsum("rki,rki->rk", self._w, self._w)
        # constants of the fused margins (:meth:`_margins_fast`)
        self._base_t = np.ascontiguousarray(g.base_joints_mm.T)[None]  # (1, 3, 6)
        self._base_axes_t = np.ascontiguousarray(g.base_neutral_axes.T)[None]
        rvec = g.base_joints_mm[_PI] - g.base_joints_mm[_PJ]
        self._pair_rr = (rvec * rvec).sum(axis=1)
        self._docks = np.stack(s.dock_points_mm) if s.dock_points_mm else None
        self._bone_b0 = self._bone_b1 = np.zeros(3)
        # the memo of margins rows (:meth:`_margins_recalled`): only where every kernel
        # of the fast path is row-wise (not with a mesh: see row_wise)
        self._recall_next = False
        self._memo_index: dict[bytes, int] | None = {} if self.row_wise else None
        self._memo_store: FloatArray | None = None  # allocated at first use
        # the shared-end screen (:meth:`screen_invalid_pose`): spheres as plain floats
        self._screen_spheres: list[tuple[float, float, float, float]] | None = None
        if s.fragment is not None and s.fragment.mesh is None and self._k:
            self._screen_spheres = [
                (float(c[0]), float(c[1]), float(c[2]), float(rad))
                for c, rad in zip(self._centers, self._radii, strict=True)
            ]
        if s.bone is not None:
            self._bone_b0, self._bone_b1 = self._bone_ends()
        # the base ring is fixed: its clearance from the spheres is one (K,) constant
        self._base_ring_sphere = np.full(self._k, np.inf)
        if g.rings_modelled and self._k:
            self._base_ring_sphere = (
                point_torus_clearance_mm(
                    self._centers,
                    np.zeros(3),
                    np.array([0.0, 0.0, 1.0]),
                    g.base_ring_radius_mm,
                    g.ring_tube_radius_mm,
                )
                - self._radii
            )
        self._base_ring_sphere_min = float(np.min(self._base_ring_sphere, initial=np.inf))

    @property
    def row_wise(self) -> bool:
        """Whether every state's margins are computed on their own, independent of the
        other states of the batch: all scenes without a mesh (the fragment-bone
        bracket's candidates, rim search and fallback directions are decided row by
        row; tests/planning/test_margins_fast.py checks sub-batches and orders bit for
        bit on the 6-DOF scenes); mesh scenes iterate per batch."""
        return self._frag_mesh is None and self._bone_mesh is None

    # --------------------------------------------------------------- the pieces
    def _fragment_ends(self, p: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
        frag = self.scene.fragment
        assert frag is not None
        return p, p - frag.length_mm * r[:, :, 2]

    def _bone_ends(self) -> tuple[FloatArray, FloatArray]:
        bone = self.scene.bone
        assert bone is not None
        c = bone.center_xy_mm
        return (
            np.array([c[0], c[1], bone.z_min_mm]),
            np.array([c[0], c[1], bone.z_max_mm]),
        )

    def _clearances(
        self, p: FloatArray, r: FloatArray, tips: FloatArray, solid_far_mm: float = REFINE_BELOW_MM
    ) -> _Clearances:
        """Every obstacle clearance but the point-sphere one (vectorised over states).

        ``tips`` are the platform joints in the base frame ``(N, 6, 3)``. Fragment-bone
        pairs whose offset clearance is certainly ``>= solid_far_mm`` keep the axes'
        bound (at least that much) instead of the projections' bracket.
        """
        s = self.scene
        g = s.geometry
        n, k = p.shape[0], self._k
        bone_point = np.full(n, np.inf)
        frag_sph = np.full((n, k), np.inf)
        frag_bone = np.full(n, np.inf)
        rod_bone = np.full((n, 6), np.inf)
        rod_frag = np.full((n, 6), np.inf)
        ring_sph = np.full((n, 2, k), np.inf)
        ring_bone = np.full(n, np.inf)
        ring_frag = np.full(n, np.inf)
        rod_sph = self._rod_sphere(tips)
        base = np.broadcast_to(g.base_joints_mm, (n, 6, 3))
        taper = tapered_margin_mm(s, p, self._bone_sd) if s.bone is not None else None
        if s.bone is not None:
            assert taper is not None
            b = s.bone
            b0, b1 = self._bone_ends()
            if self._bone_mesh is not None:
                bone_point = mesh_point_clearance_mm(self._bone_mesh, p) - taper
                rod_bone = (
                    mesh_segment_clearance_mm(
                        self._bone_mesh,
                        base.reshape(-1, 3),
                        tips.reshape(-1, 3),
                        refine_below_mm=REFINE_BELOW_MM,
                    ).reshape(n, 6)
                    - self._rod_radius
                    - self._bone_sd
                )
            else:
                bone_point = point_cylinder_clearance_mm(p, b0, b1, b.radius_mm) - taper
                # screen: the bone lies in the infinite vertical cylinder, so the rods'
                # distance from its axis in xy, minus the radii, is a lower bound
                q_xy = tips[:, :, :2] - g.base_joints_mm[None, :, :2]
                cheap = (
                    _rod_point_distance_mm(q_xy, self._bone_w_xy[None])
                    - b.radius_mm
                    - self._rod_radius
                )
                rod_bone = self._refine_rods(cheap, base, tips, b0, b1, b.radius_mm) - self._bone_sd
        if s.fragment is not None and (self._frag_mesh is not None or self._bone_mesh is not None):
            frag_sph, frag_bone, rod_frag = self._mesh_fragment(p, r, tips, taper)
        elif s.fragment is not None:
            f = s.fragment
            e0, e1 = self._fragment_ends(p, r)
            if k:
                frag_sph = (
                    cylinder_sphere_clearance_mm(e0, e1, f.radius_mm, self._centers, self._radii)
                    - self._frag_sd
                )
            if s.bone is not None:
                assert taper is not None
                b0, b1 = self._bone_ends()
                # far pairs keep the axes' bound: still >= solid_far_mm after the offsets
                far_mm = solid_far_mm + self._frag_sd + float(np.max(taper, initial=0.0))
                lower, _ = cylinder_cylinder_clearance_mm(
                    e0, e1, f.radius_mm, b0, b1, s.bone.radius_mm, refine_below_mm=far_mm
                )
                frag_bone = lower - taper - self._frag_sd
            # screen: the fragment lies in the ball around its centre through its rims
            mid = 0.5 * (e0 + e1)
            cheap = (
                _rod_point_distance_mm(
                    tips - g.base_joints_mm[None], mid[:, None, :] - g.base_joints_mm[None]
                )
                - self._frag_ball_mm
                - self._rod_radius
            )
            rod_frag = (
                self._refine_rods(
                    cheap,
                    base,
                    tips,
                    np.repeat(e0[:, None], 6, 1),
                    np.repeat(e1[:, None], 6, 1),
                    f.radius_mm,
                )
                - self._frag_sd
            )
        if g.rings_modelled:
            tube = g.ring_tube_radius_mm
            ring_sph[:, 0, :] = self._base_ring_sphere[None, :]
            if k:
                ring_sph[:, 1, :] = (
                    point_torus_clearance_mm(
                        self._centers[None, :, :],
                        p[:, None, :],
                        r[:, None, :, 2],
                        g.platform_ring_radius_mm,
                        tube,
                    )
                    - self._radii[None, :]
                )
            if s.bone is not None:
                b0, b1 = self._bone_ends()
                ring_bone = (
                    torus_cylinder_clearance_mm(
                        p,
                        r[:, :, 0],
                        r[:, :, 1],
                        g.platform_ring_radius_mm,
                        tube,
                        b0,
                        b1,
                        s.bone.radius_mm,
                        refine_below_mm=REFINE_BELOW_MM,
                    )
                    - self._bone_sd
                )
            if s.fragment is not None:
                e0, e1 = self._fragment_ends(p, r)
                ring_frag = (
                    torus_cylinder_clearance_mm(
                        np.zeros((n, 3)),
                        np.array([1.0, 0.0, 0.0]),
                        np.array([0.0, 1.0, 0.0]),
                        g.base_ring_radius_mm,
                        tube,
                        e0,
                        e1,
                        s.fragment.radius_mm,
                        refine_below_mm=REFINE_BELOW_MM,
                    )
                    - self._frag_sd
                )
        return _Clearances(
            bone_point=np.asarray(bone_point, dtype=float),
            fragment_sphere=np.asarray(frag_sph, dtype=float),
            fragment_bone=np.asarray(frag_bone, dtype=float),
            rod_sphere=np.asarray(rod_sph, dtype=float),
            rod_bone=np.asarray(rod_bone, dtype=float),
            rod_fragment=np.asarray(rod_frag, dtype=float),
            ring_sphere=ring_sph,
            ring_bone=np.asarray(ring_bone, dtype=float),
            ring_fragment=np.asarray(ring_frag, dtype=float),
        )

    def _refine_rods(
        self,
        cheap: FloatArray,
        base: FloatArray,
        tips: FloatArray,
        e0: FloatArray,
        e1: FloatArray,
        radius_mm: float,
    ) -> FloatArray:
        """``(N, 6)`` rod-capsule clearances from cylinders ``e0 -> e1`` (``(3,)`` or
        ``(N, 6, 3)``): ``cheap`` (a lower bound) where it is ``>= REFINE_BELOW_MM``,
        else :func:`~planning.collision.capsule_cylinder_clearance_mm` (exact below
        ``REFINE_BELOW_MM``). Far rods keep a bound above ``REFINE_BELOW_MM`` either
        way; the screen only skips the costlier one."""
        out = np.array(cheap, dtype=float)
        near = out < REFINE_BELOW_MM
        if near.any():
            c0 = e0 if e0.ndim == 1 else e0[near]
            c1 = e1 if e1.ndim == 1 else e1[near]
            out[near] = capsule_cylinder_clearance_mm(
                base[near], tips[near], self._rod_radius, c0, c1, radius_mm, REFINE_BELOW_MM
            )
        return out

    def _mesh_fragment(
        self, p: FloatArray, r: FloatArray, tips: FloatArray, taper: FloatArray | None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Fragment vs spheres, bone and rods when the fragment or the bone is a mesh.

        Hull clearances (:mod:`planning.mesh`): never above the mesh's true clearance.
        Returns ``(N, K)``, ``(N,)`` and ``(N, 6)`` clearances, offsets taken off.
        """
        s = self.scene
        f = s.fragment
        assert f is not None
        n, k = p.shape[0], self._k
        fm, bm = self._frag_mesh, self._bone_mesh
        e0, e1 = self._fragment_ends(p, r)
        frag_sph = np.full((n, k), np.inf)
        frag_bone = np.full(n, np.inf)
        base = np.broadcast_to(s.geometry.base_joints_mm, (n, 6, 3)).reshape(-1, 3)
        if fm is not None:
            if k:
                frag_sph = (
                    mesh_point_clearance_mm(
                        fm, np.tile(self._centers, (n, 1)), np.repeat(p, k, 0), np.repeat(r, k, 0)
                    ).reshape(n, k)
                    - self._radii[None, :]
                    - self._frag_sd
                )
            rod_frag = (
                mesh_segment_clearance_mm(
                    fm,
                    base,
                    tips.reshape(-1, 3),
                    np.repeat(p, 6, 0),
                    np.repeat(r, 6, 0),
                    refine_below_mm=REFINE_BELOW_MM,
                ).reshape(n, 6)
                - self._rod_radius
                - self._frag_sd
            )
        else:
            if k:
                frag_sph = (
                    cylinder_sphere_clearance_mm(e0, e1, f.radius_mm, self._centers, self._radii)
                    - self._frag_sd
                )
            rod_frag = (
                capsule_cylinder_clearance_mm(
                    base,
                    tips.reshape(-1, 3),
                    self._rod_radius,
                    np.repeat(e0, 6, axis=0),
                    np.repeat(e1, 6, axis=0),
                    f.radius_mm,
                    REFINE_BELOW_MM,
                ).reshape(n, 6)
                - self._frag_sd
            )
        if s.bone is not None:
            assert taper is not None
            far_mm = REFINE_BELOW_MM + self._frag_sd + float(np.max(taper, initial=0.0))
            if fm is not None and bm is not None:
                solid = mesh_mesh_clearance_mm(fm, p, r, bm, n=n, refine_below_mm=far_mm)
            elif fm is not None:
                b0, b1 = self._bone_ends()
                solid = mesh_cylinder_clearance_mm(
                    fm, b0, b1, s.bone.radius_mm, p, r, refine_below_mm=far_mm
                )
            else:
                assert bm is not None
                solid = mesh_cylinder_clearance_mm(bm, e0, e1, f.radius_mm, refine_below_mm=far_mm)
            frag_bone = solid - taper - self._frag_sd
        return frag_sph, frag_bone, rod_frag

    def _rod_sphere(self, tips: FloatArray) -> FloatArray:
        """``(N, 6, K)`` exact rod-capsule to sphere clearances from the joints ``(N, 6, 3)``.

        :func:`planning.collision.capsule_sphere_clearance_mm` specialised to rods whose
        base joints are fixed: ``w = c - B`` is a constant, so per state only the dot
        products ``w . q`` and ``q . q`` of the rod vectors ``q`` are computed.
        """
        n = tips.shape[0]
        if not self._k:
            return np.zeros((n, 6, 0))
        q = tips - self.scene.geometry.base_joints_mm[None]
        qq = np.einsum("nri,nri->nr", q, q)
        wq = np.einsum("rki,nri->nrk", self._w, q)
        t = _clip01(wq / qq[..., None])
        d2 = self._ww[None] - t * (2.0 * wq - t * qq[..., None])
        return np.asarray(
            np.sqrt(np.maximum(d2, 0.0)) - self._radii - self._rod_radius, dtype=float
        )

    def _rod_points(self, tips: FloatArray, mid: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`_rod_sphere` ``(N, 6, K)`` and the rods' distances from the points
        ``mid`` ``(N, 3)`` (:func:`_rod_point_distance_mm`, ``(N, 6)``) in one kernel:
        the same operations on the same operands, so the same values."""
        n, k = tips.shape[0], self._k
        base = self.scene.geometry.base_joints_mm
        q = tips - base[None]
        w = np.empty((n, 6, k + 1, 3))
        w[:, :, :k] = self._w[None]
        w[:, :, k] = mid[:, None, :] - base[None]
        qq = np.einsum("nri,nri->nr", q, q)
        wq = np.einsum("nrki,nri->nrk", w, q)
        ww = np.einsum("nrki,nrki->nrk", w, w)
        t = _clip01(wq / qq[..., None])
        d = np.sqrt(np.maximum(ww - t * (2.0 * wq - t * qq[..., None]), 0.0))
        return d[:, :, :k] - self._radii - self._rod_radius, d[:, :, k]

    def _robot(
        self, p: FloatArray, r: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Rod lengths ``(N, 6)``, hinge angles ``(N, 12)`` (base then platform, rad), gaps,
        platform joints in the base frame ``(N, 6, 3)``."""
        g = self.scene.geometry
        q, rp = rod_vectors_mm(g, p, r)
        lengths = np.sqrt(np.einsum("nki,nki->nk", q, q))
        unit = q / lengths[..., None]
        cos_base = np.einsum("nki,ki->nk", unit, g.base_neutral_axes)
        axes_platform = np.einsum("nij,kj->nki", r, g.platform_neutral_axes)
        cos_platform = np.einsum("nki,nki->nk", unit, axes_platform)
        hinges = np.arccos(np.clip(np.concatenate([cos_base, cos_platform], axis=1), -1.0, 1.0))
        tips = p[:, None, :] + rp
        gaps = rod_capsule_gaps_mm(g.base_joints_mm, tips, g.rod_diameter_mm)
        return lengths, hinges, gaps, tips

    # ------------------------------------------------------------------ public
    def check(self, positions_mm: ArrayLike, rotations: ArrayLike) -> StateCheck:
        """Every condition of ``N`` states.

        Parameters
        ----------
        positions_mm : (N, 3) float
            Reference point, base frame.
        rotations : (N, 3, 3) float
            ``base_R_platform``.
        """
        p, r = _as_batch(positions_mm, rotations)
        n = p.shape[0]
        self.states_checked += n
        s = self.scene
        g = s.geometry
        in_ws = np.asarray(s.workspace.contains(p))
        sph = point_sphere_clearance_mm(p, self._centers, self._radii)
        lengths, hinges, gaps, tips = self._robot(p, r)
        c = self._clearances(p, r, tips)
        in_bone = c.bone_point < 0.0
        rods_ok = np.all(
            (lengths >= g.rod_length_min_mm) & (lengths <= g.rod_length_max_mm), axis=1
        )
        hinges_ok = np.all(hinges <= g.hinge_max_rad, axis=1)
        gaps_ok = np.all(gaps >= 0.0, axis=1)
        # only the bodies the scene has (absent ones are +inf throughout)
        obstacles_ok = in_ws.copy()
        if self._k:
            obstacles_ok &= (sph.min(axis=1) >= 0.0) & (c.rod_sphere.min(axis=(1, 2)) >= 0.0)
        if s.bone is not None:
            obstacles_ok &= ~in_bone & (c.rod_bone.min(axis=1) >= 0.0)
        if s.fragment is not None:
            obstacles_ok &= c.fragment_bone >= -self.contact_tolerance_mm
            obstacles_ok &= c.rod_fragment.min(axis=1) >= 0.0
            if self._k:
                obstacles_ok &= c.fragment_sphere.min(axis=1) >= 0.0
        if g.rings_modelled:
            obstacles_ok &= (c.ring_bone >= 0.0) & (c.ring_fragment >= 0.0)
            if self._k:
                obstacles_ok &= c.ring_sphere.min(axis=(1, 2)) >= 0.0
        valid = obstacles_ok & rods_ok & hinges_ok & gaps_ok
        return StateCheck(
            in_workspace=in_ws,
            sphere_clearance_mm=sph,
            in_bone=in_bone,
            bone_clearance_mm=c.bone_point,
            fragment_sphere_clearance_mm=c.fragment_sphere,
            fragment_bone_clearance_mm=c.fragment_bone,
            rod_lengths_mm=lengths,
            base_hinge_rad=hinges[:, :6],
            platform_hinge_rad=hinges[:, 6:],
            rod_gap_mm=gaps,
            rod_sphere_clearance_mm=c.rod_sphere,
            rod_bone_clearance_mm=c.rod_bone,
            rod_fragment_clearance_mm=c.rod_fragment,
            ring_sphere_clearance_mm=c.ring_sphere,
            ring_bone_clearance_mm=c.ring_bone,
            ring_fragment_clearance_mm=c.ring_fragment,
            rods_ok=rods_ok,
            hinges_ok=hinges_ok,
            rod_gaps_ok=gaps_ok,
            obstacles_ok=obstacles_ok,
            valid=valid,
        )

    def valid_mask(self, positions_mm: ArrayLike, rotations: ArrayLike) -> np.ndarray:
        """``(N,)`` bool: the states that are valid."""
        return self.check(positions_mm, rotations).valid

    def margins(self, p: FloatArray, r: FloatArray) -> FloatArray:
        """``(N, 13)`` margins of the sampled part of a motion check.

        Columns (:data:`MARGIN_COLUMNS`): 0 rod length margin (mm, to the nearer
        limit, worst rod), 1 shortest rod (mm), 2 base hinge margin (rad), 3 platform
        hinge margin (rad), 4 smallest rod capsule gap (mm), 5 fragment-sphere
        clearance (mm), 6 bone clearance plus the contact tolerance (mm: the solid
        fragment's and, when the bone has a safety distance, the reference point's;
        the point model without one is checked exactly by
        :meth:`MotionValidator.point_model_ok`), 7 rods and base ring against the
        fixed obstacles (spheres, bone), 8 rods against the fragment, 9 moving ring
        against spheres and bone, 10 base ring against the fragment (mm; ``inf``
        when absent), 11 distance of the reference point from the nearest dock point
        (mm, ``inf`` without: where the bone margin tapers, see
        :meth:`MotionValidator.certified`), 12 a lower bound of the bone clearance
        of the fragment's far part plus the contact tolerance (mm, never below column
        6, ``inf`` without a fragment and a bone: :meth:`_far_bone_column`). A state
        satisfies the conditions iff every column but 1 is ``>= 0`` (see
        :func:`margins_ok`; column 12 holds whenever column 6 does).

        Scenes without meshes take a fused fast path (:meth:`_margins_fast`: the same
        formulas with the per-call constants precomputed and fewer, larger array
        operations); mesh scenes the general one (:meth:`_margins_reference`). Both
        give the same values (tests/planning/test_margins_fast.py).
        """
        self.states_checked += p.shape[0]
        if self._frag_mesh is not None or self._bone_mesh is not None:
            return self._margins_reference(p, r)
        p = np.asarray(p, dtype=float)
        r = np.asarray(r, dtype=float)
        if self._recall_next and p.shape[0] > 1:
            self._recall_next = False
            return self._margins_recalled(p, r)
        return self._margins_fast(p, r)

    def margins_for_gradient(
        self,
        p: FloatArray,
        r: FloatArray,
        bone_linearisation: FloatArray | None = None,
        columns: frozenset[int] | None = None,
    ) -> tuple[FloatArray, FloatArray | None]:
        """:meth:`margins` for an optimiser's finite differences.

        Without ``bone_linearisation``: the margins (the same values as :meth:`margins`)
        and ``(N, 7)`` each state's linearisation of the fragment-bone clearance
        (:func:`~planning.collision.cylinder_cylinder_clearance_tangent_mm`): the unit
        direction ``d`` from the fragment to the bone, the fragment's point ``w`` in the
        fragment's frame (``r^T (w - p)``; the closest point where the bracket is tight,
        else the point whose motion moves the lower bound), and ``c = lower + d . w``; a
        row is ``NaN`` only where there is none (the axes meet). ``None`` when the scene
        has no fragment or no bone, or has meshes.

        With ``bone_linearisation`` ``(N, 7)`` (returned for nearby states): on its rows
        that are not ``NaN`` the fragment's bone clearance is ``c - d . (p + r w)``, the
        tangent of the clearance (or of its bound) at the state it came from (equal
        there; the bone is fixed, so the derivative is minus ``d`` dotted with the
        point's velocity). The probes of a central difference then need no bracket of
        their own, which is most of a margins call near the bone; ``NaN`` rows are
        computed as in :meth:`margins`, as is every other column. Mesh scenes ignore it.

        ``columns`` (indices of :data:`MARGIN_COLUMNS`; ``None``: all) computes what those
        columns need (6 and 12 together, with the linearisation) and leaves the others
        ``inf`` (or, computed alongside, their values): an optimiser whose active
        conditions are a few columns pays for those alone (the values are the same;
        mesh scenes compute every column).
        """
        if self._frag_mesh is not None or self._bone_mesh is not None:
            return self.margins(p, r), None
        self.states_checked += p.shape[0]
        holder: list[FloatArray] = []
        out = self._margins_fast(
            np.asarray(p, dtype=float),
            np.asarray(r, dtype=float),
            bone_linearisation=bone_linearisation,
            linearisation_out=holder,
            columns=columns,
        )
        return out, (holder[0] if holder else None)

    def recall_next(self, on: bool = True) -> None:
        """Let the next :meth:`margins` call look up the states it has seen (``on``), or
        not (``False``: e.g. when that call did not happen).

        A motion check starts with the margins of both ends of every motion, and those
        ends are mostly states checked before (a tree's nodes, the new node repeated
        once per neighbour, a path's vertices), unlike the inner states of a sampled
        motion. A caller that knows the next call is such a batch of ends says so
        (:meth:`planning.planners.base.Context.motions_valid`); only scenes whose margins
        are computed row by row (:attr:`row_wise`) remember anything. The values are
        the same either way.
        """
        self._recall_next = bool(on) and self._memo_index is not None

    def _margins_recalled(self, p: FloatArray, r: FloatArray) -> FloatArray:
        """:meth:`_margins_fast` with the rows of states seen before looked up.

        Rows are keyed by the exact bytes of the pose; the fast path's rows do not
        depend on the batch they are computed in (:attr:`row_wise`), so a looked-up
        row equals a recomputed one. Up to :data:`MARGINS_MEMO_ROWS` rows are kept,
        then the memo starts afresh.
        """
        n = p.shape[0]
        index = self._memo_index
        assert index is not None
        if n > MARGINS_MEMO_ROWS // 2:
            return self._margins_fast(p, r)
        if len(index) + n > MARGINS_MEMO_ROWS:
            index.clear()
        if self._memo_store is None:
            self._memo_store = np.empty((MARGINS_MEMO_ROWS, len(MARGIN_COLUMNS)))
        poses = np.empty((n, 12))
        poses[:, :3] = p
        poses[:, 3:] = r.reshape(n, 9)
        raw = poses.tobytes()
        keys = [raw[i : i + 96] for i in range(0, 96 * n, 96)]
        start = len(index)
        fresh: dict[bytes, int] = {}
        todo: list[int] = []
        for i, key in enumerate(keys):
            if key not in index and key not in fresh:
                fresh[key] = start + len(todo)
                todo.append(i)
        if todo:
            rows = self._margins_fast(p[todo], r[todo])
            self._memo_store[start : start + len(todo)] = rows
            index.update(fresh)
        return np.asarray(self._memo_store[[index[key] for key in keys]], dtype=float)

    def screen_invalid(self, p: FloatArray, r: FloatArray) -> np.ndarray:
        """``(N,)`` bool: states a cheap test proves invalid (``False``: not decided).

        The fragment cylinder's clearance from the keep-out spheres (column 5 of
        :meth:`margins`, the same formula) below ``-SCREEN_DEPTH_MM``: a state that
        deep inside is invalid however the pose was rounded on its way here (a motion
        check computes its ends' rotations by interpolation, which may differ from
        these in the last bits: at most ``rho_f * 1e-15`` mm of clearance). Only
        scenes with a fragment cylinder and spheres screen anything; counts the states.
        """
        n = p.shape[0]
        f = self.scene.fragment
        if f is None or not self._k or self._frag_mesh is not None:
            return np.zeros(n, dtype=bool)
        self.states_checked += n
        e1 = p - f.length_mm * r[:, :, 2]
        clear = (
            _min(cylinder_sphere_clearance_mm(p, e1, f.radius_mm, self._centers, self._radii))
            - self._frag_sd
        )
        return np.asarray(clear < -SCREEN_DEPTH_MM)

    def screen_invalid_pose(self, p_mm: tuple[float, ...], z_axis: tuple[float, ...]) -> bool:
        """:meth:`screen_invalid` of one state in plain floats (the planner's new node).

        ``p_mm`` the reference point, ``z_axis`` the platform's z axis (the third
        column of ``base_R_platform``), both in the base frame. The fragment cylinder's
        signed distance from each sphere centre (the formula of
        :func:`~planning.collision.point_cylinder_clearance_mm`, agreeing with it to
        rounding, far below ``SCREEN_DEPTH_MM``) minus the sphere's radius and the
        fragment's safety distance; counts the state when it screens anything.
        """
        if self._screen_spheres is None:
            return False
        self.states_checked += 1
        frag = self.scene.fragment
        assert frag is not None
        px, py, pz = p_mm
        # the cylinder runs from p along u = -z_axis for the fragment's length
        ux, uy, uz = -z_axis[0], -z_axis[1], -z_axis[2]
        norm = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / norm, uy / norm, uz / norm
        length, radius = frag.length_mm, frag.radius_mm
        for cx, cy, cz, rc in self._screen_spheres:
            wx, wy, wz = cx - px, cy - py, cz - pz
            s = wx * ux + wy * uy + wz * uz
            rx, ry, rz = wx - s * ux, wy - s * uy, wz - s * uz
            dr = math.sqrt(rx * rx + ry * ry + rz * rz) - radius
            ds = max(-s, s - length)
            d = math.hypot(max(dr, 0.0), max(ds, 0.0)) + min(max(dr, ds), 0.0)
            if d - rc - self._frag_sd < -SCREEN_DEPTH_MM:
                return True
        return False

    def _margins_reference(self, p: FloatArray, r: FloatArray) -> FloatArray:
        """:meth:`margins` through :meth:`_clearances` (every scene; no state counting)."""
        s = self.scene
        g = s.geometry
        n = p.shape[0]
        ik = inverse_kinematics(g, p, r)
        lengths = ik.rod_lengths_mm
        q = ik.rod_unit * lengths[..., None]
        out = np.empty((n, len(MARGIN_COLUMNS)))
        out[:, 0] = np.minimum(lengths - g.rod_length_min_mm, g.rod_length_max_mm - lengths).min(
            axis=1
        )
        out[:, 1] = lengths.min(axis=1)
        out[:, 2] = g.hinge_max_rad - ik.base_hinge_rad.max(axis=1)
        out[:, 3] = g.hinge_max_rad - ik.platform_hinge_rad.max(axis=1)
        out[:, 4] = rod_capsule_gaps_from_rods_mm(g.base_joints_mm, q, g.rod_diameter_mm).min(
            axis=1
        )
        tips = g.base_joints_mm[None, :, :] + q
        out[:, 5:] = np.inf
        if s.dock_points_mm:
            docks = np.stack(s.dock_points_mm)
            out[:, 11] = np.linalg.norm(p[:, None, :] - docks[None], axis=-1).min(axis=1)
        if s.bone is None and s.fragment is None and not g.rings_modelled:
            # the paper's scenes: only the rods against the spheres (the fast path)
            if self._k:
                out[:, 7] = self._rod_sphere(tips).reshape(n, -1).min(axis=1)
            return out
        c = self._clearances(p, r, tips, self._margins_solid_far_mm)
        if self._k:
            out[:, 5] = c.fragment_sphere.min(axis=1)
        bone = c.fragment_bone
        if s.bone is not None and self._bone_sd > 0.0:
            bone = np.minimum(bone, c.bone_point)
        # contact within the tolerance counts as clear
        out[:, 6] = bone + self.contact_tolerance_mm
        if s.bone is not None and s.fragment is not None:
            taper = tapered_margin_mm(s, p, self._bone_sd)
            out[:, 12] = self._far_bone_column(p, r, c.fragment_bone, taper)
        out[:, 7] = np.minimum(
            c.rod_sphere.reshape(n, -1).min(axis=1, initial=np.inf),
            np.minimum(c.rod_bone.min(axis=1), c.ring_sphere[:, 0].min(axis=1, initial=np.inf)),
        )
        out[:, 8] = c.rod_fragment.min(axis=1)
        out[:, 9] = np.minimum(c.ring_sphere[:, 1].min(axis=1, initial=np.inf), c.ring_bone)
        out[:, 10] = c.ring_fragment
        return out

    def _margins_fast(
        self,
        p: FloatArray,
        r: FloatArray,
        bone_linearisation: FloatArray | None = None,
        linearisation_out: list[FloatArray] | None = None,
        columns: frozenset[int] | None = None,
    ) -> FloatArray:
        """:meth:`margins` of a scene without meshes, fused (no state counting).

        ``bone_linearisation`` and ``linearisation_out`` serve
        :meth:`margins_for_gradient`: the fragment-bone clearance from a given
        linearisation, or the bracket's linearisation appended to ``linearisation_out``.
        ``columns`` (``None``: all) limits the work to what those columns need; the
        others are left ``inf`` or, computed alongside, hold their values (columns 6
        and 12 come together).

        The formulas of :func:`~planning.robot.inverse_kinematics`,
        :func:`~planning.collision.rod_capsule_gaps_from_rods_mm` and
        :meth:`_clearances`, evaluated in the same order on the same operands (so
        the values are the same to the last bit), with the constants of the scene
        precomputed in ``__post_init__``, only the columns the scene has computed,
        and no per-call validation, broadcasting copies or splits.
        """
        s = self.scene
        g = s.geometry
        n = p.shape[0]
        out = np.full((n, len(MARGIN_COLUMNS)), np.inf)
        if n == 0:
            return out

        def want(*cols: int) -> bool:
            return columns is None or not columns.isdisjoint(cols)

        tips: FloatArray | None = None
        if want(0, 1, 2, 3, 4, 7, 8):
            # inverse kinematics (planning.robot.inverse_kinematics): rods in (N, 3, 6)
            rc = np.ascontiguousarray(r).reshape(3 * n, 3)
            q = (rc @ g.platform_joints_mm.T).reshape(n, 3, 6)
            q += p[:, :, None]
            q -= self._base_t
            lengths = np.sqrt(_add(q * q, axis=1))
            q /= lengths[:, None, :]
            if want(2, 3):
                cos = np.empty((n, 12))
                cos[:, :6] = _add(q * self._base_axes_t, axis=1)
                cos[:, 6:] = _add(q * (rc @ g.platform_neutral_axes.T).reshape(n, 3, 6), axis=1)
                np.maximum(cos, -1.0, out=cos)
                np.minimum(cos, 1.0, out=cos)
                hinge = np.maximum.reduce(np.arccos(cos).reshape(n, 2, 6), axis=2)
                out[:, 2:4] = g.hinge_max_rad - hinge
            out[:, 0] = _min(
                np.minimum(lengths - g.rod_length_min_mm, g.rod_length_max_mm - lengths)
            )
            out[:, 1] = _min(lengths)
            rods = q * lengths[:, None, :]  # (N, 3, 6): the rod vectors of the margins
            rods_t = rods.transpose(0, 2, 1)
            if want(4):
                out[:, 4] = self._rod_gap_min(rods, rods_t)
            tips = g.base_joints_mm[None, :, :] + rods_t
        bone_cols = want(6, 12)
        if self._docks is not None and (bone_cols or want(11)):
            dock_d = np.linalg.norm(p[:, None, :] - self._docks[None], axis=-1).min(axis=1)
            out[:, 11] = dock_d
        f = s.fragment
        frag_mid: FloatArray | None = None
        rod_mid_mm: FloatArray | None = None
        if f is not None:
            e1 = p - f.length_mm * r[:, :, 2]
            frag_mid = 0.5 * (p + e1)
        if self._k and want(7, 8):
            assert tips is not None
            if frag_mid is not None:
                # the rods against the spheres and their screen against the fragment's
                # ball: one segment-point kernel over the K centres and the ball's centre
                rod_sph_all, rod_mid_mm = self._rod_points(tips, frag_mid)
                rod_sph = _min(rod_sph_all.reshape(n, -1))
            else:
                rod_sph = _min(self._rod_sphere(tips).reshape(n, -1))
            if want(7):
                out[:, 7] = np.minimum(rod_sph, self._base_ring_sphere_min)
        if s.bone is None and s.fragment is None and not g.rings_modelled:
            return out
        taper: FloatArray | None = None
        bone_col: FloatArray | None = None
        if s.bone is not None:
            b = s.bone
            if self._docks is None:
                taper = np.full(n, self._bone_sd)
            elif bone_cols:
                taper = np.minimum(self._bone_sd, DOCKING_TAPER * dock_d)
            if self._bone_sd > 0.0 and bone_cols:
                assert taper is not None
                bone_col = (
                    point_cylinder_clearance_mm(p, self._bone_b0, self._bone_b1, b.radius_mm)
                    - taper
                )
            if want(7):
                assert tips is not None
                q_xy = tips[:, :, :2] - g.base_joints_mm[None, :, :2]
                cheap = (
                    _rod_point_distance_mm(q_xy, self._bone_w_xy[None])
                    - b.radius_mm
                    - self._rod_radius
                )
                rod_bone = (
                    self._refine_rods_fast(cheap, tips, self._bone_b0, self._bone_b1, b.radius_mm)
                    - self._bone_sd
                )
                out[:, 7] = np.minimum(out[:, 7], _min(rod_bone))
        if f is not None:
            assert frag_mid is not None
            e0 = p
            if self._k and want(5):
                frag_sph = (
                    cylinder_sphere_clearance_mm(e0, e1, f.radius_mm, self._centers, self._radii)
                    - self._frag_sd
                )
                out[:, 5] = _min(frag_sph)
            if s.bone is not None and bone_cols:
                assert taper is not None
                far_mm = (
                    self._margins_solid_far_mm + self._frag_sd + float(np.max(taper, initial=0.0))
                )
                pair = (e0, e1, f.radius_mm, self._bone_b0, self._bone_b1, s.bone.radius_mm)
                if bone_linearisation is not None:
                    lower = self._bone_linearised(p, r, e1, far_mm, bone_linearisation)
                elif linearisation_out is not None:
                    lower, _, bone_d, bone_w = cylinder_cylinder_clearance_tangent_mm(
                        *pair, refine_below_mm=far_mm
                    )
                    w_body = np.matmul((bone_w - p)[:, None, :], r)[:, 0]  # r^T (w - p)
                    c_lin = lower + _dot3(bone_d, bone_w)
                    linearisation_out.append(np.concatenate([bone_d, w_body, c_lin[:, None]], 1))
                else:
                    lower, _ = cylinder_cylinder_clearance_mm(*pair, refine_below_mm=far_mm)
                frag_bone = lower - taper - self._frag_sd
                bone_col = frag_bone if bone_col is None else np.minimum(frag_bone, bone_col)
                out[:, 12] = self._far_bone_column(p, r, frag_bone, taper)
            if want(8):
                assert tips is not None
                if rod_mid_mm is None:
                    rod_mid_mm = _rod_point_distance_mm(
                        tips - g.base_joints_mm[None],
                        frag_mid[:, None, :] - g.base_joints_mm[None],
                    )
                cheap = rod_mid_mm - self._frag_ball_mm - self._rod_radius
                rod_frag = self._refine_rods_fast(cheap, tips, e0, e1, f.radius_mm) - self._frag_sd
                out[:, 8] = _min(rod_frag)
        if bone_col is not None:
            # contact within the tolerance counts as clear
            out[:, 6] = bone_col + self.contact_tolerance_mm
        if g.rings_modelled:
            tube = g.ring_tube_radius_mm
            if self._k and want(9):
                moving = (
                    point_torus_clearance_mm(
                        self._centers[None, :, :],
                        p[:, None, :],
                        r[:, None, :, 2],
                        g.platform_ring_radius_mm,
                        tube,
                    )
                    - self._radii[None, :]
                )
                out[:, 9] = _min(moving)
            if s.bone is not None and want(9):
                ring_bone = (
                    torus_cylinder_clearance_mm(
                        p,
                        r[:, :, 0],
                        r[:, :, 1],
                        g.platform_ring_radius_mm,
                        tube,
                        self._bone_b0,
                        self._bone_b1,
                        s.bone.radius_mm,
                        refine_below_mm=REFINE_BELOW_MM,
                    )
                    - self._bone_sd
                )
                out[:, 9] = np.minimum(out[:, 9], ring_bone)
            if f is not None and want(10):
                out[:, 10] = (
                    torus_cylinder_clearance_mm(
                        np.zeros((n, 3)),
                        np.array([1.0, 0.0, 0.0]),
                        np.array([0.0, 1.0, 0.0]),
                        g.base_ring_radius_mm,
                        tube,
                        p,
                        p - f.length_mm * r[:, :, 2],
                        f.radius_mm,
                        refine_below_mm=REFINE_BELOW_MM,
                    )
                    - self._frag_sd
                )
        return out

    def _bone_linearised(
        self, p: FloatArray, r: FloatArray, e1: FloatArray, far_mm: float, lin: FloatArray
    ) -> FloatArray:
        """The fragment-bone ``lower`` of :meth:`_margins_fast` from a linearisation
        ``(N, 7)`` (:meth:`margins_for_gradient`); its ``NaN`` rows by the bracket."""
        f, b = self.scene.fragment, self.scene.bone
        assert f is not None and b is not None
        out = np.empty(p.shape[0])
        held = ~np.isnan(lin[:, 0])
        if held.any():
            d = lin[held, 0:3]
            w = p[held] + np.matmul(r[held], lin[held, 3:6, None])[..., 0]
            out[held] = lin[held, 6] - _dot3(d, w)
        free = ~held
        if free.any():
            out[free], _ = cylinder_cylinder_clearance_mm(
                p[free],
                e1[free],
                f.radius_mm,
                self._bone_b0,
                self._bone_b1,
                b.radius_mm,
                refine_below_mm=far_mm,
            )
        return out

    def _zcylinder_bound(self, e0: FloatArray, e1: FloatArray) -> FloatArray:
        """The cheap lower bound of the clearance of fragment cylinders (or parts of
        them) ``e0 -> e1`` ``(N, 3)`` from the bone cylinder, no offsets taken off
        (:func:`~planning.collision.cylinder_zcylinder_separation_lower_mm`)."""
        f, b = self.scene.fragment, self.scene.bone
        assert f is not None and b is not None
        return cylinder_zcylinder_separation_lower_mm(
            e0, e1, f.radius_mm, b.center_xy_mm, b.z_min_mm, b.z_max_mm, b.radius_mm
        )

    def _far_bone_column(
        self, p: FloatArray, r: FloatArray, fragment_bone: FloatArray, taper: FloatArray
    ) -> FloatArray:
        """Column 12 of :meth:`margins`: a lower bound of the bone clearance of the
        fragment's far part (:data:`NEAR_PART_RADII`), plus the contact tolerance.

        The far part lies inside the fragment, so its clearance is at least the whole
        fragment's (``fragment_bone``, offsets taken off) and at least the cheap
        separation bound of its own cylinder
        (:func:`~planning.collision.cylinder_zcylinder_separation_lower_mm`, minus the
        same offsets): the larger of the two. Without a split (a mesh, or no far part)
        the whole fragment's. Never below column 6 (which is the smaller of the whole
        fragment's and the reference point's)."""
        if self.near_part_mm is None:
            return np.asarray(fragment_bone + self.contact_tolerance_mm, dtype=float)
        f = self.scene.fragment
        assert f is not None
        axis = r[:, :, 2]
        far = (
            self._zcylinder_bound(p - self.near_part_mm * axis, p - f.length_mm * axis)
            - taper
            - self._frag_sd
        )
        return np.asarray(np.maximum(fragment_bone, far) + self.contact_tolerance_mm, dtype=float)

    def _rod_gap_min(self, rods: FloatArray, rods_t: FloatArray) -> FloatArray:
        """``(N,)`` smallest rod capsule gap, mm: the kernel of
        :func:`~planning.collision.rod_capsule_gaps_from_rods_mm` on the rod vectors
        ``rods`` ``(N, 3, 6)`` (``rods_t`` its ``(N, 6, 3)`` view), constants precomputed."""
        n = rods.shape[0]
        right = np.empty((n, 3, 12))
        right[:, :, :6] = rods
        right[:, :, 6:] = self._base_t
        gathered = (rods_t @ right).reshape(n, 72)[:, _GATHER_ALL].reshape(n, 7, 15)
        a = gathered[:, 0]
        e = gathered[:, 1]
        bb = gathered[:, 2]
        c = gathered[:, 3] - gathered[:, 4]  # d1 . r, r = B_i - B_j
        f = gathered[:, 5] - gathered[:, 6]  # d2 . r
        denom = a * e - bb * bb
        general = denom > 1e-12 * a * e
        s = _clip01((bb * f - c * e) / np.where(general, denom, np.inf))
        t = (bb * s + f) / e
        s = _clip01(np.where(t < 0.0, -c / a, np.where(t > 1.0, (bb - c) / a, s)))
        _clip01(t)
        d2 = self._pair_rr + s * (a * s - 2.0 * bb * t + 2.0 * c) + t * (e * t - 2.0 * f)
        np.maximum(d2, 0.0, out=d2)
        return np.asarray(_min(np.sqrt(d2, out=d2)) - self.scene.geometry.rod_diameter_mm)

    def _refine_rods_fast(
        self,
        cheap: FloatArray,
        tips: FloatArray,
        c0: FloatArray,
        c1: FloatArray,
        radius_mm: float,
    ) -> FloatArray:
        """:meth:`_refine_rods` with cylinders ``c0 -> c1`` given once (``(3,)``) or per
        state (``(N, 3)``), the base joints gathered only for the near rods."""
        out = np.array(cheap, dtype=float)
        near = out < REFINE_BELOW_MM
        if near.any():
            rows, cols = np.nonzero(near)
            a0 = c0 if c0.ndim == 1 else c0[rows]
            a1 = c1 if c1.ndim == 1 else c1[rows]
            out[near] = capsule_cylinder_clearance_mm(
                self.scene.geometry.base_joints_mm[cols],
                tips[near],
                self._rod_radius,
                a0,
                a1,
                radius_mm,
                REFINE_BELOW_MM,
            )
        return out

    def robot_and_solid_ok(self, p: FloatArray, r: FloatArray) -> np.ndarray:
        """``(N,)`` bool: the sampled conditions only (see :meth:`margins`)."""
        return margins_ok(self.margins(p, r))

    def is_valid(self, pose: Pose) -> bool:
        """Whether one pose is valid."""
        return bool(self.check(pose.position_mm, pose.rotation).valid[0])

    def clearance_mm(self, pose: Pose) -> float:
        """Smallest signed obstacle clearance of one pose, mm (> 0 free, < 0 penetration)."""
        return float(self.check(pose.position_mm, pose.rotation).clearance_mm[0])

    def reasons(self, pose: Pose, where: str = "") -> list[str]:
        """Why a pose is invalid, one sentence per broken condition (empty list: valid)."""
        c = self.check(pose.position_mm, pose.rotation)
        s = self.scene
        suffix = f" at {where}" if where else ""
        out: list[str] = []
        if not c.in_workspace[0]:
            p = pose.position_mm
            for axis, lo, hi, x in zip(
                "xyz", s.workspace.low_mm, s.workspace.high_mm, p, strict=True
            ):
                if not lo <= x <= hi:
                    out.append(
                        f"{axis} = {x:.3f} mm lies outside the workspace "
                        f"[{lo:g}, {hi:g}] mm{suffix}"
                    )
        out.extend(self.collision_reasons(c, suffix))
        violations: list[LimitViolation] = limit_violations(
            s.geometry, c.rod_lengths_mm[0], c.base_hinge_rad[0], c.platform_hinge_rad[0]
        )
        out.extend(v.message(where) for v in violations)
        for (i, j), gap in zip(ROD_PAIRS, c.rod_gap_mm[0], strict=True):
            if gap < 0.0:
                out.append(
                    f"rods {i + 1} and {j + 1} touch and interpenetrate: capsule gap "
                    f"{gap:.3f} mm with rod diameter {s.geometry.rod_diameter_mm:g} mm{suffix}"
                )
        return out

    def collision_reasons(
        self, c: StateCheck, suffix: str = "", point_spheres: bool = True
    ) -> list[str]:
        """The obstacle sentences of the first state of ``c`` (empty list: clear).

        Point model, solid fragment, rods and rings against spheres, bone and
        fragment; each names the body and the obstacle. ``point_spheres=False``
        leaves out the reference point against the spheres (the case schema words
        that one itself).
        """
        s = self.scene
        out: list[str] = []
        frag_word = (
            "fragment mesh (its hull)" if self._frag_mesh is not None else "fragment cylinder"
        )
        bone_word = "bone mesh (its hull)" if self._bone_mesh is not None else "bone cylinder"
        for k, sphere in enumerate(s.spheres):
            label = f" ({sphere.name})" if sphere.name else ""
            quoted = f" '{sphere.name}'" if sphere.name else ""
            cl = float(c.sphere_clearance_mm[0, k])
            if point_spheres and cl < 0.0:
                out.append(
                    f"the fragment reference point is {-cl:.3f} mm inside keep-out sphere {k}"
                    f"{label} (effective radius {sphere.radius_mm:g} mm){suffix}"
                )
            fcl = float(c.fragment_sphere_clearance_mm[0, k])
            if fcl < 0.0:
                out.append(
                    f"the {frag_word} penetrates keep-out sphere {k}{label} by "
                    f"{-fcl:.3f} mm (fragment safety distance {self._frag_sd:g} mm){suffix}"
                )
            for i in range(6):
                rcl = float(c.rod_sphere_clearance_mm[0, i, k])
                if rcl < 0.0:
                    out.append(
                        f"rod {i + 1} passes {-rcl:.3f} mm inside keep-out sphere {k}{quoted} "
                        f"(effective radius {sphere.radius_mm:g} mm, rod diameter "
                        f"{s.geometry.rod_diameter_mm:g} mm){suffix}"
                    )
            for ring, name in ((0, "base"), (1, "moving")):
                gcl = float(c.ring_sphere_clearance_mm[0, ring, k])
                if gcl < 0.0:
                    out.append(
                        f"the {name} ring passes {-gcl:.3f} mm inside keep-out sphere {k}"
                        f"{quoted} (ring tube radius {s.geometry.ring_tube_radius_mm:g} mm)"
                        f"{suffix}"
                    )
        if c.in_bone[0]:
            out.append(
                f"the fragment reference point is {-float(c.bone_clearance_mm[0]):.3f} mm inside "
                f"the proximal {bone_word} offset by its safety distance "
                f"{self._bone_sd:g} mm (tapered to 0 at the dock points){suffix}"
            )
        if c.fragment_bone_clearance_mm[0] < -self.contact_tolerance_mm:
            out.append(
                f"the {frag_word} penetrates the proximal {bone_word} (offset by the "
                f"bone's safety distance {self._bone_sd:g} mm, tapered to 0 at the dock points, "
                f"plus the fragment's {self._frag_sd:g} mm) by at least "
                f"{-float(c.fragment_bone_clearance_mm[0]):.3f} mm{suffix}"
            )
        for i in range(6):
            bcl = float(c.rod_bone_clearance_mm[0, i])
            if bcl < 0.0:
                out.append(
                    f"rod {i + 1} passes {-bcl:.3f} mm inside the proximal {bone_word} "
                    f"(offset by its safety distance {self._bone_sd:g} mm){suffix}"
                )
            fcl = float(c.rod_fragment_clearance_mm[0, i])
            if fcl < 0.0:
                out.append(
                    f"rod {i + 1} passes {-fcl:.3f} mm inside the {frag_word} "
                    f"(offset by its safety distance {self._frag_sd:g} mm){suffix}"
                )
        if c.ring_bone_clearance_mm[0] < 0.0:
            out.append(
                "the moving ring penetrates the proximal bone cylinder (offset by its safety "
                f"distance {self._bone_sd:g} mm) by at most "
                f"{-float(c.ring_bone_clearance_mm[0]):.3f} mm{suffix}"
            )
        if c.ring_fragment_clearance_mm[0] < 0.0:
            out.append(
                "the base ring penetrates the fragment cylinder (offset by its safety "
                f"distance {self._frag_sd:g} mm) by at most "
                f"{-float(c.ring_fragment_clearance_mm[0]):.3f} mm{suffix}"
            )
        return out

    def reason(self, pose: Pose, where: str = "") -> str:
        """All reasons joined with ``"; "`` (empty string: valid)."""
        return "; ".join(self.reasons(pose, where))


MARGIN_COLUMNS = (
    "rod_length_margin_mm",
    "shortest_rod_mm",
    "base_hinge_margin_rad",
    "platform_hinge_margin_rad",
    "rod_gap_mm",
    "fragment_sphere_clearance_mm",
    "bone_clearance_mm",
    "rod_obstacle_clearance_mm",
    "rod_fragment_clearance_mm",
    "moving_ring_clearance_mm",
    "base_ring_fragment_clearance_mm",
    "dock_distance_mm",
    "fragment_far_bone_clearance_mm",
)


def _select(mask: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """The rows ``mask`` of each of several parallel arrays."""
    return tuple(a[mask] for a in arrays)


def margins_ok(m: FloatArray) -> np.ndarray:
    """``(N,)`` bool from :meth:`StateValidator.margins` rows (inclusive: ``>= 0``)."""
    return np.asarray((m[:, 0] >= 0.0) & (m[:, 2:] >= 0.0).all(axis=1))


def _quat_xyzw_from_matrix(r: FloatArray) -> FloatArray:
    """``(M, 3, 3) -> (M, 4)`` unit quaternions ``[x, y, z, w]`` (scipy's order).

    Shepperd's method: of the four algebraically equal formulas the one with the
    largest pivot is used, so the result is accurate for every rotation.
    """
    m = r
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    piv = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2], tr], axis=1)
    k = np.argmax(piv, axis=1)
    q = np.empty((m.shape[0], 4))
    # w largest
    w = k == 3
    if np.any(w):
        mm = m[w]
        s4 = 2.0 * np.sqrt(1.0 + tr[w])
        q[w] = np.stack(
            [
                (mm[:, 2, 1] - mm[:, 1, 2]) / s4,
                (mm[:, 0, 2] - mm[:, 2, 0]) / s4,
                (mm[:, 1, 0] - mm[:, 0, 1]) / s4,
                0.25 * s4,
            ],
            axis=1,
        )
    for axis in range(3):
        sel = k == axis
        if not np.any(sel):
            continue
        mm = m[sel]
        i, j, kk = axis, (axis + 1) % 3, (axis + 2) % 3
        s4 = 2.0 * np.sqrt(np.maximum(1.0 + mm[:, i, i] - mm[:, j, j] - mm[:, kk, kk], 0.0))
        out = np.empty((mm.shape[0], 4))
        out[:, i] = 0.25 * s4
        out[:, j] = (mm[:, j, i] + mm[:, i, j]) / s4
        out[:, kk] = (mm[:, kk, i] + mm[:, i, kk]) / s4
        out[:, 3] = (mm[:, kk, j] - mm[:, j, kk]) / s4
        q[sel] = out
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q


def _matrix_from_quat_xyzw(q: FloatArray) -> FloatArray:
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out = np.empty((q.shape[0], 3, 3))
    out[:, 0, 0] = 1 - 2 * (y * y + z * z)
    out[:, 0, 1] = 2 * (x * y - z * w)
    out[:, 0, 2] = 2 * (x * z + y * w)
    out[:, 1, 0] = 2 * (x * y + z * w)
    out[:, 1, 1] = 1 - 2 * (x * x + z * z)
    out[:, 1, 2] = 2 * (y * z - x * w)
    out[:, 2, 0] = 2 * (x * z - y * w)
    out[:, 2, 1] = 2 * (y * z + x * w)
    out[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def slerp_rotations(
    r0: ArrayLike, r1: ArrayLike, fractions: ArrayLike, index: ArrayLike | None = None
) -> FloatArray:
    """Batched slerp: ``R(t) = R0 exp(t log(R0^T R1))`` along the shorter arc.

    Parameters
    ----------
    r0, r1 : (M, 3, 3) float
        Rotations at the ends of ``M`` motions.
    fractions : (S,) float in [0, 1]
    index : (S,) int, optional
        Motion of each fraction (default ``arange(S)``, i.e. ``S == M``).

    Returns
    -------
    (S, 3, 3) float
    """
    a = np.asarray(r0, dtype=float).reshape(-1, 3, 3)
    b = np.asarray(r1, dtype=float).reshape(-1, 3, 3)
    t = np.asarray(fractions, dtype=float).reshape(-1)
    idx = np.arange(t.shape[0]) if index is None else np.asarray(index, dtype=int).reshape(-1)
    qa = _quat_xyzw_from_matrix(a)
    qb = _quat_xyzw_from_matrix(b)
    dot = np.einsum("mi,mi->m", qa, qb)
    qb = np.where(dot[:, None] < 0.0, -qb, qb)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    th = theta[idx]
    sn = sin[idx]
    small = sn < 1e-9
    safe = np.where(small, 1.0, sn)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * th) / safe)
    wb = np.where(small, t, np.sin(t * th) / safe)
    q = wa[:, None] * qa[idx] + wb[:, None] * qb[idx]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return _matrix_from_quat_xyzw(q)


def rotation_angles_rad(r0: ArrayLike, r1: ArrayLike) -> FloatArray:
    """``(M,)`` geodesic angles between rotation pairs."""
    a = np.asarray(r0, dtype=float).reshape(-1, 3, 3)
    b = np.asarray(r1, dtype=float).reshape(-1, 3, 3)
    tr = np.einsum("mji,mji->m", a, b)
    return np.asarray(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)), dtype=float)


SUBGRID_DEPTH = 6
"""Halvings below the resolution of a grid step whose fragment-bone cone fails
(:meth:`MotionValidator._grid_ok`): at most ``2**SUBGRID_DEPTH - 1`` extra states per
grid step, in batches of :data:`HALVING_LEVELS` levels."""
HALVING_LEVELS = 2
"""Levels of halving evaluated per batch of states (:meth:`MotionValidator._halve_ok`):
a batch costs far more than a state, so a failing piece gets the three points of its
next two levels at once (three batches for the six levels). Measured on the 6-DOF
suite scenarios, CPU per plan: 1 level 0.232 s (tilt) / 1.51 s (dock), 2 levels 0.198 /
1.21, 3 levels 0.219 / 1.26 (more states than batches saved)."""


@dataclass
class MotionValidator:
    """Continuous validity of straight motions (linear position, slerp rotation).

    Attributes
    ----------
    states : StateValidator
    resolution : Resolution
    motions_checked : int
    subgrid_depth : int >= 0
        Halvings below the resolution (:meth:`_grid_ok`); 0 is the plain grid rule.
    """

    states: StateValidator
    resolution: Resolution = field(default_factory=Resolution)
    motions_checked: int = 0
    subgrid_depth: int = SUBGRID_DEPTH

    @property
    def scene(self) -> Scene:
        return self.states.scene

    @property
    def states_checked(self) -> int:
        return self.states.states_checked

    def point_model_ok(self, p0: FloatArray, p1: FloatArray) -> np.ndarray:
        """``(M,)`` bool: exact, closed-form point-model check of segments ``p0 -> p1``.

        Covers spheres and the bone cylinder; the box is convex, so the ends decide it.
        """
        s = self.scene
        lo, hi = s.workspace.low_mm, s.workspace.high_mm
        ok = ((p0 >= lo) & (p0 <= hi) & (p1 >= lo) & (p1 <= hi)).all(axis=1)
        if s.spheres:
            # closest point of each segment to each centre, squared distance vs r^2
            c = self.states._centers[None]
            ab = (p1 - p0)[:, None, :]
            ac = c - p0[:, None, :]
            den = (ab * ab).sum(axis=2)
            t = (ac * ab).sum(axis=2) / np.where(den > 0.0, den, 1.0)
            np.clip(t, 0.0, 1.0, out=t)
            diff = ac - t[..., None] * ab
            ok = ok & ((diff * diff).sum(axis=2) >= self.states._radii2).all(axis=1)
        if s.bone is not None and s.bone.mesh is not None:
            # the bone's hull: a lower bound of the distance (touching, as docking does, is clear)
            ok = np.array(ok, dtype=bool)
            todo = np.flatnonzero(ok)
            if todo.size:
                d = mesh_segment_clearance_mm(s.bone.mesh, p0[todo], p1[todo])
                ok[todo] = d >= -self.states.contact_tolerance_mm
        elif s.bone is not None:
            b = s.bone
            ok = ok & ~segment_hits_zcylinder(
                p0, p1, b.center_xy_mm, b.radius_mm, b.z_min_mm, b.z_max_mm
            )
        return np.asarray(ok)

    def check_motions(
        self,
        positions0_mm: ArrayLike,
        rotations0: ArrayLike,
        positions1_mm: ArrayLike,
        rotations1: ArrayLike,
    ) -> np.ndarray:
        """``(M,)`` bool: which of ``M`` motions are valid over their whole length.

        Parameters
        ----------
        positions0_mm, positions1_mm : (M, 3) float
        rotations0, rotations1 : (M, 3, 3) float
        """
        p0, r0 = _as_batch(positions0_mm, rotations0)
        p1, r1 = _as_batch(positions1_mm, rotations1)
        if p0.shape[0] != p1.shape[0]:
            raise InvalidInputError(f"{p0.shape[0]} motion starts but {p1.shape[0]} ends")

        def rotations_at(sub: np.ndarray, owner: np.ndarray, frac: FloatArray) -> FloatArray:
            return slerp_rotations(r0[sub], r1[sub], frac, owner)

        return self.check_sampled(p0, p1, rotation_angles_rad(r0, r1), rotations_at)

    def check_sampled(
        self,
        p0: FloatArray,
        p1: FloatArray,
        angles_rad: FloatArray,
        rotations_at: Callable[[np.ndarray, np.ndarray, FloatArray], FloatArray],
        axis_turn: float | FloatArray | None = None,
    ) -> np.ndarray:
        """Motion check with the caller's rotation interpolation (the shared kernel).

        Parameters
        ----------
        p0, p1 : (M, 3) float
            Motion ends (positions are interpolated linearly).
        angles_rad : (M,) float
            Rotation angle of each motion (sets the number of samples).
        rotations_at : callable
            ``rotations_at(sub, owner, frac) -> (S, 3, 3)``: rotations of the samples at
            fractions ``frac`` of motions ``sub[owner]`` (``sub`` indexes the ``M`` motions).
            Planners whose motions lie on one geodesic pass a cheap closed form; for
            general motions it is slerp (:meth:`check_motions`).
        axis_turn : float or (M,) float in [0, 1], optional
            For constant-axis rotations (slerp): ``sin(beta)``, ``beta`` the angle between
            the rotation's body-frame axis and platform z, so the fragment's axis turns
            through ``axis_turn * angle``. A cylinder fragment (no mesh) is symmetric
            about that axis, so as a *set* it moves at most ``|dp| + rho_f * axis_turn *
            angle`` (the set is that of the smallest rotation carrying the one axis to the
            other), and the fragment's cones (:meth:`certified`) use that; ``None`` (e.g.
            chart motions, whose axis varies): the full angle.

        Returns
        -------
        (M,) bool
        """
        m = p0.shape[0]
        frag = self.scene.fragment
        frag_angles = angles_rad
        if axis_turn is not None and frag is not None and frag.mesh is None:
            turn = np.clip(
                np.broadcast_to(np.asarray(axis_turn, dtype=float), angles_rad.shape), 0, 1
            )
            frag_angles = angles_rad * turn
        self.motions_checked += m
        ok = self.point_model_ok(p0, p1)
        todo = np.flatnonzero(ok)
        if todo.size == 0:
            return ok
        # 1. both ends, and the Lipschitz certificate for the whole motion
        t = todo.size
        owner = np.concatenate([np.arange(t), np.arange(t)])
        frac = np.concatenate([np.zeros(t), np.ones(t)])
        ends_p = np.concatenate([p0[todo], p1[todo]])
        ends_m = self.states.margins(ends_p, rotations_at(todo, owner, frac))
        ends_ok = margins_ok(ends_m)
        ends_ok = ends_ok[:t] & ends_ok[t:]
        cert = ends_ok & self.certified(
            ends_m[:t],
            ends_m[t:],
            p1[todo] - p0[todo],
            angles_rad[todo],
            fragment_angle_rad=frag_angles[todo],
        )
        ok[todo[~ends_ok]] = False
        dense = todo[ends_ok & ~cert]
        if dense.size == 0:
            return ok
        # 2. the rest: states on the grid of the resolution, every grid interval
        #    certified by the same Lipschitz cone (intervals in fragment-bone contact:
        #    sampled only), checked coarse to fine (:meth:`_grid_ok`)
        length = np.sqrt(((p1[dense] - p0[dense]) ** 2).sum(axis=1))
        counts = np.maximum(
            np.ceil(length / self.resolution.translation_mm),
            np.ceil(angles_rad[dense] / self.resolution.rotation_rad),
        )
        counts = np.maximum(counts, 1).astype(int)
        keep = ends_ok & ~cert
        good = self._grid_ok(
            dense,
            p0,
            p1,
            angles_rad,
            counts,
            rotations_at,
            ends_m[:t][keep],
            ends_m[t:][keep],
            frag_angles,
        )
        ok[dense[~good]] = False
        return ok

    def _grid_ok(
        self,
        dense: np.ndarray,
        p0: FloatArray,
        p1: FloatArray,
        angles_rad: FloatArray,
        counts: np.ndarray,
        rotations_at: Callable[[np.ndarray, np.ndarray, FloatArray], FloatArray],
        m_start: FloatArray,
        m_end: FloatArray,
        fragment_angles_rad: FloatArray | None = None,
    ) -> np.ndarray:
        """``(D,)`` bool: motions ``dense`` pass the sampled check on their grid.

        The rule: motion ``j`` is cut into ``counts[j]`` equal grid steps, every grid
        state must satisfy the conditions and every grid step must pass
        :meth:`certified` with ``contact=False`` -- or, when only its *solid* cone
        fails (:meth:`_cones`: the fragment-bone clearance, e.g. of a fragment
        turning while it closes on the bone's end face), be halved
        below the resolution: the midpoint state must satisfy the conditions and each
        half must pass its own solid cone (``contact=False``) or be halved again, at
        most :attr:`subgrid_depth` times; the motion fails when a piece at the finest
        level still fails. Sound: the other cones of the grid step prove its other
        margins ``>= 0`` throughout, and each accepted piece's solid cone proves the
        bone clearance on that piece (contact within the tolerance, as docking makes,
        judged at the samples as on the grid). Everything the plain grid rule
        (``subgrid_depth == 0``) accepts is accepted. Cost: at most
        ``2**subgrid_depth - 1`` extra states per grid step, and ``subgrid_depth``
        extra batches of states per call; only steps whose solid cone fails pay.

        The grid is evaluated coarse to fine, with identical outcome: an interval of
        several grid steps whose ends are valid and which passes the whole-interval
        cone (``contact=True``: no contact exemption) has every margin
        ``>= 0`` throughout, and every grid interval inside it passes its own cone (the
        margins at its ends are bounded below by the Lipschitz bound from the coarse
        ends, the constants scale with the step, and the hinge's rod-length bound only
        grows), so it needs no samples inside. Uncertified intervals are split into at
        most :data:`GRID_SPLIT` pieces at grid states, one batch of states per level,
        until they are single grid steps; a motion stops at its first failure.
        ``m_start``, ``m_end`` ``(D, 13)`` are the margins at the motions' ends.
        """
        d = dense.size
        alive = np.ones(d, dtype=bool)
        q0 = p0[dense]
        dq = p1[dense] - q0
        ang = angles_rad[dense]
        fang = ang if fragment_angles_rad is None else fragment_angles_rad[dense]
        own = np.arange(d)
        lo = np.zeros(d, dtype=int)
        hi = counts.copy()
        m_lo, m_hi = m_start, m_end
        # grid steps whose solid cones fail, to halve below the resolution
        deep: list[tuple[np.ndarray, FloatArray, FloatArray, FloatArray, FloatArray]] = []
        while own.size:
            # every interval here has ends valid and is uncertified (>= 2 steps wide,
            # but for motions of a single step)
            width = hi - lo
            stride = -(-width // GRID_SPLIT)
            pieces = -(-width // stride)
            inner = pieces - 1
            n_iv = own.size
            rep = np.repeat(np.arange(n_iv), inner)
            first = np.cumsum(inner) - inner
            kk = np.arange(rep.size) - first[rep] + 1
            motion = own[rep]
            frac = (lo[rep] + stride[rep] * kk) / counts[motion]
            pos = q0[motion] + frac[:, None] * dq[motion]
            if rep.size:
                mar = self.states.margins(pos, rotations_at(dense, motion, frac))
                alive[motion[~margins_ok(mar)]] = False
            else:  # single-step motions: only their one grid interval to test
                mar = np.empty((0, m_lo.shape[1]))
            # the pieces: interval i's boundaries lo, lo + s, ..., hi
            piv = np.repeat(np.arange(n_iv), pieces)
            pfirst = np.cumsum(pieces) - pieces
            j = np.arange(piv.size) - pfirst[piv]
            a = lo[piv] + stride[piv] * j
            b = np.minimum(a + stride[piv], hi[piv])
            table = np.concatenate([m_lo, m_hi, mar])
            row = 2 * n_iv + first[piv] + j  # margins of inner point j of interval piv
            ia = np.where(j == 0, piv, row - 1)
            ib = np.where(j == pieces[piv] - 1, n_iv + piv, row)
            sub_own = own[piv]
            live = alive[sub_own]
            ia, ib, a, b, sub_own = ia[live], ib[live], a[live], b[live], sub_own[live]
            steps = b - a
            fine = steps == 1
            part = steps / counts[sub_own]
            robot, solid = self._cones(
                table[ia],
                table[ib],
                dq[sub_own] * part[:, None],
                ang[sub_own] * part,
                contact=~fine,
                fragment_angle_rad=fang[sub_own] * part,
            )
            cone = robot & solid
            halve = fine & robot & ~solid if self.subgrid_depth > 0 else np.zeros_like(fine)
            alive[sub_own[fine & ~cone & ~halve]] = False
            if halve.any():
                c = counts[sub_own[halve]]
                deep.append(
                    (
                        sub_own[halve],
                        a[halve] / c,
                        b[halve] / c,
                        table[ia[halve]],
                        table[ib[halve]],
                    )
                )
            nxt = ~fine & ~cone & alive[sub_own]
            own, lo, hi = sub_own[nxt], a[nxt], b[nxt]
            m_lo, m_hi = table[ia[nxt]], table[ib[nxt]]
        if deep:
            own, fa, fb, ma, mb = (np.concatenate(col) for col in zip(*deep, strict=True))
            self._halve_ok(alive, dense, q0, dq, ang, rotations_at, own, fa, fb, ma, mb, fang)
        return alive

    def _halve_ok(
        self,
        alive: np.ndarray,
        dense: np.ndarray,
        q0: FloatArray,
        dq: FloatArray,
        ang: FloatArray,
        rotations_at: Callable[[np.ndarray, np.ndarray, FloatArray], FloatArray],
        own: np.ndarray,
        fa: FloatArray,
        fb: FloatArray,
        ma: FloatArray,
        mb: FloatArray,
        fang: FloatArray | None = None,
    ) -> None:
        """The sub-grid part of :meth:`_grid_ok`: pieces ``[fa, fb]`` (fractions of
        motions ``own``, margins ``ma``, ``mb`` at their ends) whose solid cone fails
        are halved, at most :attr:`subgrid_depth` times; ``alive`` is cleared, in
        place, for the motions with an invalid midpoint or a piece still failing at
        the finest level.

        The rule is the recursive one -- a piece passes when its solid cone does, or
        (above the finest level) when its midpoint is valid and both halves pass --
        evaluated :data:`HALVING_LEVELS` levels per batch of states: every dyadic
        point of those levels of a failing piece at once (``2**HALVING_LEVELS - 1``
        states), then the decision read off the tree as the recursion would make it
        (a node counts only when every ancestor in the batch failed its cone; an
        invalid state under a passing ancestor is never looked at). Same outcome as
        one level per batch, fewer batches, at most ``2**HALVING_LEVELS - 2`` extra
        states per failing piece.
        """
        depth = np.zeros(own.size, dtype=int)  # the pieces' levels below the grid
        while own.size:
            own, fa, fb, ma, mb, depth = _select(alive[own], own, fa, fb, ma, mb, depth)
            if own.size == 0:
                return
            # levels of this batch: HALVING_LEVELS, or fewer down to the finest level
            j = np.minimum(HALVING_LEVELS, self.subgrid_depth - depth)
            span = 2**j  # the batch's points per piece: 0 (fa), 1, ..., span (fb)
            n_in = span - 1
            rep = np.repeat(np.arange(own.size), n_in)
            first = np.cumsum(n_in) - n_in
            k = np.arange(rep.size) - first[rep] + 1  # inner point k of piece rep
            f_in = fa[rep] + (fb[rep] - fa[rep]) * k / span[rep]
            m_in = self.states.margins(
                q0[own[rep]] + f_in[:, None] * dq[own[rep]], rotations_at(dense, own[rep], f_in)
            )
            ok_in = margins_ok(m_in)
            n = own.size
            table = np.concatenate([ma, mb, m_in])

            def row(
                piece: np.ndarray,
                point: np.ndarray,
                span: np.ndarray = span,
                n: int = n,
                first: np.ndarray = first,
            ) -> np.ndarray:
                """Rows of ``table`` holding point ``point`` (0..span) of ``piece``."""
                return np.where(
                    point == 0,
                    piece,
                    np.where(point == span[piece], n + piece, 2 * n + first[piece] + point - 1),
                )

            # walk the batch's levels top-down: nodes (piece, lo, width in points)
            node_piece = np.arange(n)
            node_lo = np.zeros(n, dtype=int)
            node_w = span.copy()
            level = depth.copy()  # the nodes' levels below the grid (roots: failed)
            pend_piece: list[np.ndarray] = []
            pend_lo: list[np.ndarray] = []
            pend_level: list[np.ndarray] = []
            while node_piece.size:
                # a failing node at the finest level fails its motion; one at the
                # batch's last level is halved in the next batch
                at_cap = level >= self.subgrid_depth
                alive[own[node_piece[at_cap]]] = False
                bottom = ~at_cap & (node_w == 1)
                if bottom.any():
                    pend_piece.append(node_piece[bottom])
                    pend_lo.append(node_lo[bottom])
                    pend_level.append(level[bottom])
                node_piece, node_lo, node_w, level = _select(
                    ~at_cap & ~bottom, node_piece, node_lo, node_w, level
                )
                if node_piece.size == 0:
                    break
                mid = node_lo + node_w // 2
                # the midpoint must be valid
                bad_mid = ~ok_in[row(node_piece, mid) - 2 * n]
                alive[own[node_piece[bad_mid]]] = False
                # the halves: their cones; the failing ones are the next level's nodes
                c_piece = np.concatenate([node_piece, node_piece])
                c_lo = np.concatenate([node_lo, mid])
                c_w = np.concatenate([node_w // 2, node_w // 2])
                c_level = np.concatenate([level, level]) + 1
                c_piece, c_lo, c_w, c_level = _select(
                    alive[own[c_piece]], c_piece, c_lo, c_w, c_level
                )
                part = (fb[c_piece] - fa[c_piece]) * c_w / span[c_piece]
                o = own[c_piece]
                fa_own = None if fang is None else fang[o] * part
                _, solid = self._cones(
                    table[row(c_piece, c_lo)],
                    table[row(c_piece, c_lo + c_w)],
                    dq[o] * part[:, None],
                    ang[o] * part,
                    False,
                    fragment_angle_rad=fa_own,
                )
                node_piece, node_lo, node_w, level = _select(~solid, c_piece, c_lo, c_w, c_level)
            if not pend_piece:
                return
            # the pending nodes are the next batch's pieces
            pp = np.concatenate(pend_piece)
            plo = np.concatenate(pend_lo)
            plev = np.concatenate(pend_level)
            width = fb[pp] - fa[pp]
            new_fa = fa[pp] + width * plo / span[pp]
            new_fb = fa[pp] + width * (plo + 1) / span[pp]
            new_ma = table[row(pp, plo)]
            new_mb = table[row(pp, plo + 1)]
            own, fa, fb, ma, mb, depth = own[pp], new_fa, new_fb, new_ma, new_mb, plev

    def certified(
        self,
        m0: FloatArray,
        m1: FloatArray,
        dp_mm: FloatArray,
        angle_rad: FloatArray,
        contact: bool | np.ndarray = True,
        fragment_angle_rad: FloatArray | None = None,
    ) -> np.ndarray:
        """``(M,)`` bool: the end margins prove conditions 2-4 along the whole motion.

        Along a motion (linear position, constant-rate slerp) every platform joint
        moves at most ``delta = |dp| + rho_p * angle`` and every fragment point at most
        ``|dp| + rho_f * angle`` (``rho`` the largest distance from the platform origin).
        Each margin ``g`` is then Lipschitz in the motion parameter with a known
        constant ``L`` (rod length: ``delta``; rod gap: ``2 delta``; hinge angles:
        ``(pi / 2) delta / l_low`` (+ ``angle`` on the platform side), ``l_low`` a lower
        bound of the rod lengths; fragment-sphere clearance: the fragment bound
        ``reach``; bone clearance: ``reach``, plus ``DOCKING_TAPER |dp|`` near the
        dock points (the required margin tapers with the reference point's distance
        from them); rods
        and rings against fixed obstacles: ``delta`` (a rod point is a convex
        combination of its fixed base joint and its platform joint; with rings
        modelled ``rho_p`` includes the moving ring's outer radius); rods against the
        fragment ``delta + reach``; base ring against the fragment ``reach``), and
        ``g(t) >= max(g0 - L t, g1 - L (1 - t)) >= 0`` when ``g0 + g1 >= L``.
        Motions that fail the certificate are sampled instead, and every sampled
        interval must pass the same test (``contact=False``: a sampled interval that
        touches the bone within the contact tolerance, as docking does, is judged by
        its samples alone -- with a bone safety distance only at a dock point, where
        the margin tapers to 0; every other interval by the cone). ``contact`` may be an
        ``(M,)`` bool array: ``False`` rows are grid steps, ``True`` rows whole intervals.
        ``fragment_angle_rad`` (default ``angle_rad``): the angle through which the
        fragment's axis turns, for its cones (``reach = |dp| + rho_f *
        fragment_angle``; see :meth:`check_sampled` ``axis_turn``). The conjunction of
        :meth:`_cones`.
        """
        robot, solid = self._cones(m0, m1, dp_mm, angle_rad, contact, fragment_angle_rad)
        return np.asarray(robot & solid)

    def _cones(
        self,
        m0: FloatArray,
        m1: FloatArray,
        dp_mm: FloatArray,
        angle_rad: FloatArray,
        contact: bool | np.ndarray = True,
        fragment_angle_rad: FloatArray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(rest, solid)``, each ``(M,)`` bool: the cones of :meth:`certified` in
        two groups. *solid*: the fragment-bone clearance (column 6), the one condition
        a motion may hold near zero on purpose (docking: a fragment turning while it
        closes on the bone's end face), whose steps :meth:`_grid_ok` may halve below
        the resolution; *rest*: every other condition (rods, hinges, rod gap, rods and
        rings against the obstacles and the fragment, fragment-sphere). Keep-out
        spheres are not halved: a motion skimming one is refused at the grid, as
        before (they get the execution buffer anyway), which keeps those plans'
        results and cost as they were."""
        rho_p, rho_f = self._radii_of_motion
        move = np.sqrt((dp_mm**2).sum(axis=1))
        delta = move + rho_p * angle_rad
        l_low = np.minimum(m0[:, 1], m1[:, 1]) - delta
        safe_l = np.where(l_low > 0.0, l_low, 1.0)
        turn = np.where(l_low > 0.0, (np.pi / 2.0) * delta / safe_l, np.inf)
        robot = m0[:, 0] + m1[:, 0] >= delta
        robot &= m0[:, 2] + m1[:, 2] >= turn
        robot &= m0[:, 3] + m1[:, 3] >= turn + angle_rad
        robot &= m0[:, 4] + m1[:, 4] >= 2.0 * delta
        # rods (and rings): every point moves at most ``delta``
        robot &= m0[:, 7] + m1[:, 7] >= delta
        robot &= m0[:, 9] + m1[:, 9] >= delta
        axis_angle = angle_rad if fragment_angle_rad is None else fragment_angle_rad
        reach = move + rho_f * axis_angle
        robot &= m0[:, 5] + m1[:, 5] >= reach
        # bone: the body moves at most ``reach``. Near a dock point the required margin
        # tapers, ``min(sd, T d)`` with ``d`` the reference point's distance from the
        # dock point, which moves at most ``|dp|``: the margin column then changes by at
        # most ``reach + T |dp|`` (T = 0 without dock points).
        # split into the near part (column 6 bounds its clearance too, the whole
        # fragment's being the smaller; its points lie within ``rho_near`` of the
        # origin, so they move at most ``move + rho_near * axis_angle``) and the far part
        # (column 12, which moves at most ``reach``): each part's clearance stays ``>= 0``
        # by its own cone, so the whole fragment's does. With ``rho_near <= rho_f`` and
        # column 12 never below column 6 this accepts everything the whole-fragment
        # cone ``m0[6] + m1[6] >= reach`` does.
        bone_sd = self.states._bone_sd
        taper_rate: FloatArray | float = 0.0
        if bone_sd > 0.0 and self.scene.dock_points_mm:
            # the distance from the dock points stays >= (d0 + d1 - |dp|) / 2 along the
            # motion; where that is beyond the taper zone the margin is the constant sd
            in_zone = (m0[:, 11] + m1[:, 11] - move) / 2.0 < bone_sd / DOCKING_TAPER
            taper_rate = np.where(in_zone, DOCKING_TAPER * move, 0.0)
        near_reach = move + self._near_part_radius_mm * axis_angle + taper_rate
        bone_ok = (m0[:, 6] + m1[:, 6] >= near_reach) & (
            m0[:, 12] + m1[:, 12] >= reach + taper_rate
        )
        sampled = ~np.asarray(contact, dtype=bool)
        if sampled.any():
            # contact: a sampled interval with an end in bone contact is judged by its
            # samples (no rate bound can prove a margin that is 0 at an end). Contact
            # means the bone itself: without a safety distance a zero margin is contact;
            # with one, only at a dock point (``d`` = 0, where the taper takes the margin
            # to 0). A margin of 0 elsewhere (a path pulled taut against the offset or the
            # taper) is not contact and must be proven by the cone, so the planner's
            # paths keep the clearance the certificate's dense samples find.
            tol = 2.0 * self.states.contact_tolerance_mm
            touching = np.minimum(m0[:, 6], m1[:, 6]) <= tol
            if bone_sd > 0.0:
                touching &= np.minimum(m0[:, 11], m1[:, 11]) <= tol
            bone_ok |= sampled & touching
        solid = bone_ok
        # against the moving fragment the rods' and the fragment's motions add up
        robot &= m0[:, 8] + m1[:, 8] >= delta + reach
        robot &= m0[:, 10] + m1[:, 10] >= reach
        return np.asarray(robot), np.asarray(solid)

    @cached_property
    def _radii_of_motion(self) -> tuple[float, float]:
        """``(rho_p, rho_f)`` of :meth:`certified`: the largest distance from the platform
        origin of a platform joint (or moving-ring point) and of a fragment point, mm."""
        g = self.scene.geometry
        rho_p = float(np.max(np.linalg.norm(g.platform_joints_mm, axis=1)))
        if g.rings_modelled:
            rho_p = max(rho_p, g.platform_ring_radius_mm + g.ring_tube_radius_mm)
        frag = self.scene.fragment
        rho_f = 0.0 if frag is None else float(np.hypot(frag.length_mm, frag.radius_mm))
        return rho_p, rho_f

    @cached_property
    def _near_part_radius_mm(self) -> float:
        """The largest distance from the platform origin of a point of the fragment's
        near part (:data:`NEAR_PART_RADII`; the whole fragment's without a split)."""
        near = self.states.near_part_mm
        frag = self.scene.fragment
        if near is None or frag is None:
            return self._radii_of_motion[1]
        return float(np.hypot(near, frag.radius_mm))

    def check_motion(self, a: Pose, b: Pose) -> bool:
        """Whether the motion from ``a`` to ``b`` is valid."""
        return bool(self.check_motions(a.position_mm, a.rotation, b.position_mm, b.rotation)[0])


def make_validators(
    scene: Scene, resolution: Resolution | None = None, contact_tolerance_mm: float = 1e-6
) -> MotionValidator:
    """A fresh :class:`MotionValidator` (with its :class:`StateValidator`) over ``scene``."""
    return MotionValidator(StateValidator(scene, contact_tolerance_mm), resolution or Resolution())
