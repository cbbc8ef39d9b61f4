"""Rigid poses of the moving platform (the distal fragment) in the base frame.

A pose is a position in mm and a rotation. At the edges rotations are Euler
angles in degrees in the one convention of :mod:`planning.units`; inside, they
are 3x3 matrices (batched as ``(N, 3, 3)``) or scipy ``Rotation`` objects.

Distance metric
---------------
``distance_mm(a, b) = |p_a - p_b| + ROTATION_WEIGHT_MM_PER_RAD * angle(R_a^T R_b)``:
millimetres plus a weight (mm per radian) times the geodesic rotation angle.
The default weight, 100 mm/rad (about 1.75 mm per degree), is the order of the
platform radius, so one radian of rotation moves a platform joint about as far
as 100 mm of translation does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation, Slerp

from planning.errors import InvalidInputError
from planning.units import EULER_CONVENTION, FloatArray, deg_from_rad, rad_from_deg

ROTATION_WEIGHT_MM_PER_RAD = 100.0
"""Default weight of rotation against translation in :func:`distance_mm`."""


def as_points_mm(values: ArrayLike, name: str) -> FloatArray:
    """Validate ``(..., 3)`` finite coordinates and return them as float array."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise InvalidInputError(f"{name} must have shape (..., 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def matrix_from_euler_deg(euler_deg: ArrayLike) -> FloatArray:
    """Rotation matrices from Euler angles in the project convention.

    Parameters
    ----------
    euler_deg : (..., 3) float
        ``[about Z, about Y', about X'']`` in degrees (``EULER_CONVENTION``).

    Returns
    -------
    (..., 3, 3) float
        ``base_R_platform`` matrices.
    """
    angles = as_points_mm(euler_deg, "euler_deg")
    flat = angles.reshape(-1, 3)
    mats = Rotation.from_euler(EULER_CONVENTION, rad_from_deg(flat)).as_matrix()
    return np.asarray(mats, dtype=float).reshape((*angles.shape[:-1], 3, 3))


def euler_deg_from_matrix(matrix: ArrayLike) -> FloatArray:
    """Inverse of :func:`matrix_from_euler_deg`: ``(..., 3, 3) -> (..., 3)`` degrees.

    Angles are returned with Z and X in (-180, 180] and Y in [-90, 90].
    """
    mats = np.asarray(matrix, dtype=float)
    if mats.shape[-2:] != (3, 3):
        raise InvalidInputError(f"matrix must have shape (..., 3, 3), got {mats.shape}")
    flat = mats.reshape(-1, 3, 3)
    angles = Rotation.from_matrix(flat).as_euler(EULER_CONVENTION)
    return np.asarray(deg_from_rad(angles).reshape((*mats.shape[:-2], 3)), dtype=float)


def quat_wxyz_from_matrix(matrix: ArrayLike) -> FloatArray:
    """Scalar-first quaternions ``(..., 4)`` ``[w, x, y, z]`` (viser's order), ``w >= 0``.

    scipy's ``as_quat`` is scalar-last (``_xyzw``); this is the one adapter.
    """
    mats = np.asarray(matrix, dtype=float)
    flat = mats.reshape(-1, 3, 3)
    q_xyzw = Rotation.from_matrix(flat).as_quat(canonical=True)
    q_wxyz = np.concatenate([q_xyzw[:, 3:], q_xyzw[:, :3]], axis=1)
    return q_wxyz.reshape((*mats.shape[:-2], 4))


def matrix_from_quat_wxyz(q_wxyz: ArrayLike) -> FloatArray:
    """Inverse of :func:`quat_wxyz_from_matrix` (input need not be normalised)."""
    q = np.asarray(q_wxyz, dtype=float)
    if q.shape[-1] != 4:
        raise InvalidInputError(f"q_wxyz must have shape (..., 4), got {q.shape}")
    flat = q.reshape(-1, 4)
    q_xyzw = np.concatenate([flat[:, 1:], flat[:, :1]], axis=1)
    mats = Rotation.from_quat(q_xyzw).as_matrix()
    return np.asarray(mats, dtype=float).reshape((*q.shape[:-1], 3, 3))


def rotation_angle_rad(r_a: ArrayLike, r_b: ArrayLike) -> FloatArray:
    """Geodesic angle between rotation matrices, broadcasting over ``(..., 3, 3)``."""
    a = np.asarray(r_a, dtype=float)
    b = np.asarray(r_b, dtype=float)
    d = np.swapaxes(a, -1, -2) @ b
    cos = (np.trace(d, axis1=-2, axis2=-1) - 1.0) / 2.0
    skew = np.stack(
        [d[..., 2, 1] - d[..., 1, 2], d[..., 0, 2] - d[..., 2, 0], d[..., 1, 0] - d[..., 0, 1]],
        axis=-1,
    )
    sin = 0.5 * np.linalg.norm(skew, axis=-1)
    # atan2 keeps full precision near 0 where arccos(trace) loses half the digits
    return np.asarray(np.arctan2(sin, cos), dtype=float)


@dataclass(frozen=True)
class Pose:
    """Pose of the platform frame in the base frame.

    Attributes
    ----------
    position_mm : (3,) float
        Origin of the platform (the fragment reference point) in the base frame, mm.
    rotation : (3, 3) float
        ``base_R_platform``.
    """

    position_mm: FloatArray
    rotation: FloatArray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        p = as_points_mm(self.position_mm, "position_mm")
        r = np.asarray(self.rotation, dtype=float)
        if p.shape != (3,):
            raise InvalidInputError(f"position_mm must have shape (3,), got {p.shape}")
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise InvalidInputError(f"rotation must be a finite (3, 3) matrix, got {r.shape}")
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise InvalidInputError("rotation must be a proper rotation matrix")
        p.setflags(write=False)
        r = r.copy()
        r.setflags(write=False)
        object.__setattr__(self, "position_mm", p)
        object.__setattr__(self, "rotation", r)

    @classmethod
    def from_euler_deg(cls, position_mm: ArrayLike, euler_deg: ArrayLike) -> Pose:
        """Build from a position in mm and Euler angles in degrees (``EULER_CONVENTION``)."""
        return cls(np.asarray(position_mm, dtype=float), matrix_from_euler_deg(euler_deg))

    @property
    def euler_deg(self) -> FloatArray:
        """``(3,)`` Euler angles in degrees in ``EULER_CONVENTION``."""
        return euler_deg_from_matrix(self.rotation)

    @property
    def quat_wxyz(self) -> FloatArray:
        """``(4,)`` scalar-first unit quaternion."""
        return quat_wxyz_from_matrix(self.rotation)


def interpolate(a: Pose, b: Pose, fractions: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Poses between ``a`` and ``b``: linear in position, slerp in rotation.

    Parameters
    ----------
    fractions : (N,) float in [0, 1]

    Returns
    -------
    positions_mm : (N, 3) float
    rotations : (N, 3, 3) float
    """
    s = np.atleast_1d(np.asarray(fractions, dtype=float))
    positions = a.position_mm[None, :] + s[:, None] * (b.position_mm - a.position_mm)[None, :]
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a.rotation, b.rotation])))
    rotations = slerp(np.clip(s, 0.0, 1.0)).as_matrix().reshape(-1, 3, 3)
    return positions, rotations


def distance_mm(
    a: Pose, b: Pose, rotation_weight_mm_per_rad: float = ROTATION_WEIGHT_MM_PER_RAD
) -> float:
    """Pose distance: mm of translation plus ``rotation_weight_mm_per_rad`` times the angle."""
    translation = float(np.linalg.norm(a.position_mm - b.position_mm))
    angle = float(rotation_angle_rad(a.rotation, b.rotation))
    return translation + rotation_weight_mm_per_rad * angle
