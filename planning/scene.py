"""What a planner must avoid and respect: the planning scene, pure data.

All lengths in mm, base frame. Every margin is a uniform offset of its solid
(the Minkowski sum with a ball: rounded edges, end faces grown as much as the
sides). A ``Sphere.radius_mm`` here is the *effective* keep-out radius (the
paper's a_safe = anatomical radius + safety margin: a ball offset by a ball is a
ball); ``BoneCylinder.radius_mm`` is the TRUE bone radius and its
``safety_distance_mm`` the offset (the paper's r_safe = radius + safety distance
on the side, and the same on the end faces); ``FragmentCylinder.safety_distance_mm``
offsets the fragment the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from planning.errors import InvalidInputError
from planning.mesh import TriangleMesh
from planning.pose import Pose, as_points_mm
from planning.robot import HexapodGeometry, default_geometry
from planning.treatment import Treatment
from planning.units import FloatArray


def _frozen(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Sphere:
    """Keep-out sphere. ``radius_mm`` is effective (radius + safety margin)."""

    center_mm: FloatArray
    radius_mm: float
    name: str = ""

    def __post_init__(self) -> None:
        c = as_points_mm(self.center_mm, "center_mm")
        if c.shape != (3,):
            raise InvalidInputError(f"sphere center_mm must have shape (3,), got {c.shape}")
        if not (np.isfinite(self.radius_mm) and self.radius_mm > 0):
            raise InvalidInputError(f"sphere radius_mm must be > 0, got {self.radius_mm}")
        object.__setattr__(self, "center_mm", _frozen(c))


@dataclass(frozen=True)
class BoneCylinder:
    """Proximal bone as a cylinder parallel to base z (paper eq. 1).

    The solid is the capped cylinder ``(x - x_f)^2 + (y - y_f)^2 <= radius_mm^2``,
    ``z_min_mm <= z <= z_max_mm``. ``safety_distance_mm`` is a *uniform offset* of
    that solid (its Minkowski sum with a ball: rounded edges, end faces grown as
    much as the side): the keep-out clearance of anything is its signed distance
    to the solid minus ``safety_distance_mm``.

    ``mesh`` (base frame, mm), when given, *is* the bone in every collision check
    (its convex hull: :mod:`planning.mesh`); the cylinder then only declares where
    the bone is expected (a mesh far from it is flagged by the case checks).
    """

    center_xy_mm: FloatArray
    radius_mm: float
    z_min_mm: float
    z_max_mm: float
    safety_distance_mm: float = 0.0
    mesh: TriangleMesh | None = None

    def __post_init__(self) -> None:
        c = np.asarray(self.center_xy_mm, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise InvalidInputError(f"center_xy_mm must be 2 finite numbers, got {c.tolist()}")
        if not (np.isfinite(self.radius_mm) and self.radius_mm > 0):
            raise InvalidInputError(f"cylinder radius_mm must be > 0, got {self.radius_mm}")
        if not self.z_min_mm < self.z_max_mm:
            raise InvalidInputError(
                f"cylinder z_min_mm {self.z_min_mm} must be below z_max_mm {self.z_max_mm}"
            )
        if not (np.isfinite(self.safety_distance_mm) and self.safety_distance_mm >= 0):
            raise InvalidInputError(
                f"bone safety_distance_mm must be >= 0, got {self.safety_distance_mm}"
            )
        object.__setattr__(self, "center_xy_mm", _frozen(c))


@dataclass(frozen=True)
class Box:
    """Axis-aligned workspace box for the fragment reference point."""

    low_mm: FloatArray
    high_mm: FloatArray

    def __post_init__(self) -> None:
        lo = as_points_mm(self.low_mm, "low_mm")
        hi = as_points_mm(self.high_mm, "high_mm")
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise InvalidInputError(f"workspace needs low < high per axis, got {lo} and {hi}")
        object.__setattr__(self, "low_mm", _frozen(lo))
        object.__setattr__(self, "high_mm", _frozen(hi))

    def contains(self, points_mm: FloatArray) -> np.ndarray:
        p = np.asarray(points_mm, dtype=float)
        return np.asarray(np.all((p >= self.low_mm) & (p <= self.high_mm), axis=-1))


@dataclass(frozen=True)
class FragmentCylinder:
    """The distal fragment as a solid cylinder fixed to the platform.

    Its axis runs from the platform origin (the fragment reference point, the
    fracture end) along platform ``-z`` for ``length_mm``: the fragment lies on
    the far side of the reference point from the goal.

    ``safety_distance_mm`` is a uniform offset of the solid (rounded edges): every
    clearance of the fragment is its signed distance minus this margin.

    ``mesh`` (platform frame, mm), when given, *is* the fragment in every collision
    check (its convex hull: :mod:`planning.mesh`). ``radius_mm`` and ``length_mm``
    are then replaced by the mesh's bounding figures -- the largest distance of a
    vertex from the platform z axis and the largest ``|z|`` -- so that every rate
    bound built on ``hypot(radius_mm, length_mm)`` covers every mesh point.
    """

    radius_mm: float
    length_mm: float
    safety_distance_mm: float = 0.0
    mesh: TriangleMesh | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.radius_mm) and self.radius_mm > 0):
            raise InvalidInputError(f"fragment radius_mm must be > 0, got {self.radius_mm}")
        if not (np.isfinite(self.length_mm) and self.length_mm > 0):
            raise InvalidInputError(f"fragment length_mm must be > 0, got {self.length_mm}")
        if not (np.isfinite(self.safety_distance_mm) and self.safety_distance_mm >= 0):
            raise InvalidInputError(
                f"fragment safety_distance_mm must be >= 0, got {self.safety_distance_mm}"
            )
        if self.mesh is not None:
            v = self.mesh.vertices_mm
            radial = float(np.max(np.hypot(v[:, 0], v[:, 1])))
            axial = float(np.max(np.abs(v[:, 2])))
            object.__setattr__(self, "radius_mm", max(radial, 1e-9))
            object.__setattr__(self, "length_mm", max(axial, 1e-9))


@dataclass(frozen=True)
class Scene:
    """Everything a validity check needs.

    Attributes
    ----------
    geometry : HexapodGeometry
        Robot, with rod and hinge limits and rod diameter.
    workspace : Box
    spheres : tuple of Sphere
    bone : BoneCylinder or None
    fragment : FragmentCylinder or None
        When given, the solid model is checked as well as the point model.
    goal_tolerance_mm : float
        A tree planner may stop within this distance of the goal (paper's u);
        the final connection to the goal is still part of the path.
    dock_points_mm : tuple of (3,) float
        Reference-point positions where the fragment may touch the bone (a reduction
        starts and ends in contact: set to the problem's start and goal by
        :func:`docking_problem`). Near them the bone margins taper (see
        :func:`tapered_margin_mm`); with none, every margin holds everywhere.
    treatment : Treatment
        Structures at risk, start date, strut colours (:mod:`planning.treatment`):
        read by the fixator prescription only, never by validity checks.
    """

    workspace: Box
    geometry: HexapodGeometry = field(default_factory=default_geometry)
    spheres: tuple[Sphere, ...] = ()
    bone: BoneCylinder | None = None
    fragment: FragmentCylinder | None = None
    goal_tolerance_mm: float = 1.0
    dock_points_mm: tuple[FloatArray, ...] = ()
    treatment: Treatment = field(default_factory=Treatment)

    def __post_init__(self) -> None:
        pts = tuple(_frozen(as_points_mm(d, "dock_points_mm")) for d in self.dock_points_mm)
        if any(d.shape != (3,) for d in pts):
            raise InvalidInputError("every dock point must have shape (3,)")
        object.__setattr__(self, "dock_points_mm", pts)

    @property
    def sphere_centers_mm(self) -> FloatArray:
        """``(K, 3)`` centres (``K`` may be 0)."""
        if not self.spheres:
            return np.zeros((0, 3))
        return np.stack([s.center_mm for s in self.spheres])

    @property
    def sphere_radii_mm(self) -> FloatArray:
        """``(K,)`` effective radii."""
        return np.array([s.radius_mm for s in self.spheres], dtype=float)


@dataclass(frozen=True)
class PlanningProblem:
    """A scene plus the start and goal poses."""

    scene: Scene
    start: Pose
    goal: Pose


DOCKING_TAPER = 0.5
"""Slope of the bone-margin taper near a dock point (mm of margin per mm of distance)."""


def tapered_margin_mm(scene: Scene, positions_mm: FloatArray, margin_mm: float) -> FloatArray:
    """Bone margin required with the reference point at ``positions_mm``.

    ``min(margin_mm, DOCKING_TAPER * d)``, ``d`` the distance of the reference point from
    the nearest dock point (``margin_mm`` everywhere when the scene has none). A
    reduction must start and end in contact with the bone, so the full safety
    offset cannot hold there; it is required everywhere else, reached within
    ``margin_mm / DOCKING_TAPER`` of each end. A straight approach along the docking
    direction has clearance ``d`` and so satisfies it with room to spare.
    This is part of the scene's definition: the planner and the certificate both
    apply it.

    Parameters
    ----------
    positions_mm : (N, 3) float
        Fragment reference points, base frame.

    Returns
    -------
    (N,) float
    """
    p = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
    if not scene.dock_points_mm:
        return np.full(p.shape[0], float(margin_mm))
    docks = np.stack(scene.dock_points_mm)
    d = np.linalg.norm(p[:, None, :] - docks[None, :, :], axis=-1).min(axis=1)
    return np.asarray(np.minimum(float(margin_mm), DOCKING_TAPER * d), dtype=float)


def docking_problem(scene: Scene, start: Pose, goal: Pose) -> PlanningProblem:
    """A problem whose scene docks (may touch the bone) at the start and the goal."""
    docked = replace(
        scene,
        dock_points_mm=(np.array(start.position_mm, float), np.array(goal.position_mm, float)),
    )
    return PlanningProblem(scene=docked, start=start, goal=goal)


def inflated(scene: Scene, buffer_mm: float) -> Scene:
    """The scene with every keep-out sphere and the bone grown by ``buffer_mm``.

    Spheres grow their radius; the bone grows its ``safety_distance_mm`` (a uniform
    offset, end faces included), never its true radius. Used to plan and smooth
    with room for execution error (e.g. a fixator's strut graduation) while
    certificates and schedules check the real scene.
    """
    if not (np.isfinite(buffer_mm) and buffer_mm >= 0.0):
        raise InvalidInputError(f"buffer_mm must be finite and >= 0, got {buffer_mm}")
    if buffer_mm == 0.0:
        return scene
    spheres = tuple(Sphere(s.center_mm, s.radius_mm + buffer_mm, s.name) for s in scene.spheres)
    bone = (
        None
        if scene.bone is None
        else replace(scene.bone, safety_distance_mm=scene.bone.safety_distance_mm + buffer_mm)
    )
    return replace(scene, spheres=spheres, bone=bone)


def inflated_problem(problem: PlanningProblem, buffer_mm: float) -> PlanningProblem:
    """:func:`inflated` applied to a problem's scene."""
    return replace(problem, scene=inflated(problem.scene, buffer_mm))
