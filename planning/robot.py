"""6-UPU hexapod geometry, inverse and forward kinematics, hinge angles, Jacobian.

Frames and conventions
----------------------
* Base frame: fixed ring (proximal side), z axis along the ring normal, mm.
* Platform frame: moving ring carrying the distal fragment; its origin is the
  fragment reference point whose pose (``position_mm`` + rotation) is planned.
* Rod ``i`` (0-based in arrays, 1-based in human-readable messages) joins base
  joint ``B_i`` (base frame) to platform joint ``p_i`` (platform frame). With
  platform pose ``(P, R)`` the rod vector is ``q_i = P + R p_i - B_i`` and its
  length ``l_i = |q_i|`` (paper eq. 7).
* Hinge angle: the angle between the rod axis ``n_i = q_i / l_i`` and the
  joint's *neutral axis* -- the direction the universal hinge points when
  undeflected. Base joints: ``a_i`` in the base frame; platform joints: ``R c_i``
  with ``c_i`` in the platform frame. Default neutral axes are the ring
  normals (+z of each frame), so a hinge angle is the rod's tilt from the ring
  normal at that joint. The limit (paper: 70 deg) is on every one of the
  twelve hinges.

Forward kinematics is the paper's Newton iteration (eq. 7-8) with Jacobian rows
``[n_i^T, (R p_i x n_i)^T]``. The paper multiplies that matrix by the Z-Y-X
Euler-rate matrix to update Euler angles; we update the rotation by the
exponential of the angular step instead (``R <- exp([w]x) R``). Both are the
same Newton step to first order; ours has no gimbal lock.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planning.errors import InvalidInputError
from planning.pose import Pose, as_points_mm
from planning.units import FloatArray, deg_from_rad, rad_from_deg

ROD_LENGTH_MIN_MM = 569.0
ROD_LENGTH_MAX_MM = 800.0
HINGE_ANGLE_MAX_DEG = 70.0

# Default design (README "Robot geometry"), chosen so the paper's start and goal
# are feasible with rods in the paper's band: base joints on a 450 mm ring in
# pairs 24 deg apart around 0/120/240 deg, platform joints on a 150 mm ring in
# pairs 20 deg apart around 60/180/300 deg. Rod i joins base joint i to
# platform joint i (each base joint to the nearer joint of the neighbouring
# platform pair). Every pose of the paper's workspace box, at any rotation
# between start and goal, is then feasible (rods 577-779 mm, hinges <= 55 deg,
# dimensionless condition number <= 4.1).
DEFAULT_BASE_RADIUS_MM = 450.0
DEFAULT_PLATFORM_RADIUS_MM = 150.0
DEFAULT_BASE_JOINT_ANGLES_DEG = (-12.0, 12.0, 108.0, 132.0, 228.0, 252.0)
DEFAULT_PLATFORM_JOINT_ANGLES_DEG = (-50.0, 50.0, 70.0, 170.0, 190.0, 290.0)


def _ring_points_mm(radius_mm: float, angles_deg: ArrayLike) -> FloatArray:
    ang = rad_from_deg(angles_deg)
    return np.stack([radius_mm * np.cos(ang), radius_mm * np.sin(ang), np.zeros_like(ang)], axis=1)


def _unit_rows(vectors: ArrayLike, name: str) -> FloatArray:
    v = as_points_mm(vectors, name).reshape(6, 3)
    norms = np.linalg.norm(v, axis=1)
    if np.any(norms < 1e-12):
        raise InvalidInputError(f"{name} rows must be non-zero vectors")
    return np.asarray(v / norms[:, None], dtype=float)


@dataclass(frozen=True)
class StrutSize:
    """One strut size of a frame (e.g. a Taylor-frame "short" strut).

    Attributes
    ----------
    name : str
        Label printed on the prescription (e.g. ``"short"``), 1-40 characters.
    length_min_mm, length_max_mm : float
        Length range of a strut of this size, joint centre to joint centre, mm
        (``0 < min < max``).
    graduation_mm : float or None
        Step of its scale, mm (readings of a strut of this size are multiples of it);
        ``None``: the prescription's ``graduation_mm``.
    colour : str
        Colour code of the size (may be empty), up to 40 characters.
    """

    name: str
    length_min_mm: float
    length_max_mm: float
    graduation_mm: float | None = None
    colour: str = ""

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and 1 <= len(self.name) <= 40):
            raise InvalidInputError(f"strut size name must be 1-40 characters, got {self.name!r}")
        lo, hi = float(self.length_min_mm), float(self.length_max_mm)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise InvalidInputError(
                f"strut size '{self.name}' needs 0 < length_min_mm < length_max_mm, "
                f"got {lo} and {hi} mm"
            )
        g = self.graduation_mm
        if g is not None and not (np.isfinite(g) and 0.0 <= g <= 5.0):
            raise InvalidInputError(
                f"strut size '{self.name}' graduation_mm must be in [0, 5] mm, got {g}"
            )
        if len(self.colour) > 40:
            raise InvalidInputError(f"strut size '{self.name}' colour is over 40 characters")

    def contains(self, length_mm: float, tol_mm: float = 1e-9) -> bool:
        """Whether a strut of this size can be set to ``length_mm`` (inclusive)."""
        return self.length_min_mm - tol_mm <= length_mm <= self.length_max_mm + tol_mm


@dataclass(frozen=True)
class HexapodGeometry:
    """Joint layout and limits of a 6-UPU hexapod.

    Attributes
    ----------
    base_joints_mm : (6, 3) float
        Base hinge centres ``B_i`` in the base frame.
    platform_joints_mm : (6, 3) float
        Platform hinge centres ``p_i`` in the platform frame.
    rod_length_min_mm, rod_length_max_mm : float
        Rod (strut) length range, joint centre to joint centre.
    hinge_max_rad : float
        Largest allowed angle between a rod and a joint's neutral axis.
    base_neutral_axes, platform_neutral_axes : (6, 3) float
        Unit neutral axes of the base (base frame) and platform (platform frame) hinges.
    rod_diameter_mm : float
        Rod diameter: each rod is a capsule of this diameter between its two joint
        centres, for rod-rod and rod-obstacle checks.
    base_ring_radius_mm, platform_ring_radius_mm : float
        Centre-line radius of the base ring (plane z = 0 of the base frame, centred
        on its origin) and of the moving ring (plane z = 0 of the platform frame,
        centred on the platform origin). Only used when ``ring_tube_radius_mm > 0``.
    ring_tube_radius_mm : float
        Half the ring's cross-section: each ring is modelled as a torus of this
        tube radius around its centre line. ``0`` (default) = rings not in the
        collision model.
    strut_sizes : tuple of StrutSize
        Strut sizes of a frame (empty: one size, the rod length range above). With
        sizes, ``strut_active_sizes`` names each strut's mounted size.
    strut_active_sizes : tuple of int
        Index into ``strut_sizes`` of each of the six struts' size (empty without
        sizes). Length limits of strut ``i`` are then its size's range intersected
        with ``[rod_length_min_mm, rod_length_max_mm]``
        (:attr:`rod_length_limits_mm`); the certificate and the fixator's per-move
        checks use them, the planner the overall range.
    """

    base_joints_mm: FloatArray
    platform_joints_mm: FloatArray
    rod_length_min_mm: float = ROD_LENGTH_MIN_MM
    rod_length_max_mm: float = ROD_LENGTH_MAX_MM
    hinge_max_rad: float = float(np.deg2rad(HINGE_ANGLE_MAX_DEG))
    base_neutral_axes: FloatArray = field(default_factory=lambda: np.tile([0.0, 0.0, 1.0], (6, 1)))
    platform_neutral_axes: FloatArray = field(
        default_factory=lambda: np.tile([0.0, 0.0, 1.0], (6, 1))
    )
    rod_diameter_mm: float = 20.0
    base_ring_radius_mm: float = 0.0
    platform_ring_radius_mm: float = 0.0
    ring_tube_radius_mm: float = 0.0
    strut_sizes: tuple[StrutSize, ...] = ()
    strut_active_sizes: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        for name in ("base_joints_mm", "platform_joints_mm"):
            arr = as_points_mm(getattr(self, name), name)
            if arr.shape != (6, 3):
                raise InvalidInputError(f"{name} must have shape (6, 3), got {arr.shape}")
            arr = arr.copy()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("base_neutral_axes", "platform_neutral_axes"):
            arr = _unit_rows(getattr(self, name), name)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        lo, hi = float(self.rod_length_min_mm), float(self.rod_length_max_mm)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise InvalidInputError(
                f"rod length limits must satisfy 0 < min < max, got min {lo} mm, max {hi} mm"
            )
        h = float(self.hinge_max_rad)
        if not (np.isfinite(h) and 0.0 < h <= np.pi / 2):
            raise InvalidInputError(f"hinge limit must be in (0, 90] deg, got {np.rad2deg(h)} deg")
        if not (np.isfinite(self.rod_diameter_mm) and self.rod_diameter_mm >= 0.0):
            raise InvalidInputError(f"rod diameter must be >= 0 mm, got {self.rod_diameter_mm}")
        for name in ("base_ring_radius_mm", "platform_ring_radius_mm", "ring_tube_radius_mm"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0.0):
                raise InvalidInputError(f"{name} must be finite and >= 0, got {value}")
        object.__setattr__(self, "strut_sizes", tuple(self.strut_sizes))
        object.__setattr__(self, "strut_active_sizes", tuple(self.strut_active_sizes))
        names = [sz.name for sz in self.strut_sizes]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"strut size names must be distinct, got {names}")
        active = self.strut_active_sizes
        if active and (
            len(active) != 6
            or not all(isinstance(k, int) and 0 <= k < len(self.strut_sizes) for k in active)
        ):
            raise InvalidInputError(
                f"strut_active_sizes must be six indices into the {len(self.strut_sizes)} "
                f"strut sizes, got {list(active)}"
            )
        if self.strut_sizes and not active:
            raise InvalidInputError("strut sizes need strut_active_sizes (one per strut)")

    @property
    def rod_length_limits_mm(self) -> tuple[FloatArray, FloatArray]:
        """Per-strut length limits ``(lo, hi)``, ``(6,)`` each, mm.

        The active size's range within the overall rod range when the frame has
        strut sizes, else the overall range for every strut.
        """
        lo = np.full(6, float(self.rod_length_min_mm))
        hi = np.full(6, float(self.rod_length_max_mm))
        for i, k in enumerate(self.strut_active_sizes):
            sz = self.strut_sizes[k]
            lo[i] = max(lo[i], sz.length_min_mm)
            hi[i] = min(hi[i], sz.length_max_mm)
        return lo, hi

    def active_size(self, strut: int) -> StrutSize | None:
        """The size strut ``strut`` (0-based) is mounted in (``None`` without sizes)."""
        if not self.strut_active_sizes:
            return None
        return self.strut_sizes[self.strut_active_sizes[strut]]

    def with_active_sizes(self, active: tuple[int, ...]) -> HexapodGeometry:
        """The same frame with other struts mounted (indices into ``strut_sizes``)."""
        return replace(self, strut_active_sizes=tuple(int(k) for k in active))

    def any_size(self) -> HexapodGeometry:
        """The frame with every strut free to take any length of the overall rod range
        (sizes forgotten): what a prescription that may swap struts is planned in."""
        if not self.strut_sizes:
            return self
        return replace(self, strut_sizes=(), strut_active_sizes=())

    @classmethod
    def from_rings(
        cls,
        base_radius_mm: float = DEFAULT_BASE_RADIUS_MM,
        platform_radius_mm: float = DEFAULT_PLATFORM_RADIUS_MM,
        base_joint_angles_deg: ArrayLike = DEFAULT_BASE_JOINT_ANGLES_DEG,
        platform_joint_angles_deg: ArrayLike = DEFAULT_PLATFORM_JOINT_ANGLES_DEG,
        rod_length_min_mm: float = ROD_LENGTH_MIN_MM,
        rod_length_max_mm: float = ROD_LENGTH_MAX_MM,
        hinge_max_deg: float = HINGE_ANGLE_MAX_DEG,
        rod_diameter_mm: float = 20.0,
        ring_tube_radius_mm: float = 0.0,
    ) -> HexapodGeometry:
        """Joints on two planar rings (z = 0 of each frame) at the given polar angles.

        The rings' centre lines run through the joints; with ``ring_tube_radius_mm > 0``
        they are tori in the collision model.
        """
        if not (base_radius_mm > 0 and platform_radius_mm > 0):
            raise InvalidInputError(
                "ring radii must be > 0 mm, got "
                f"base {base_radius_mm}, platform {platform_radius_mm}"
            )
        b = np.asarray(base_joint_angles_deg, dtype=float)
        p = np.asarray(platform_joint_angles_deg, dtype=float)
        if b.shape != (6,) or p.shape != (6,):
            raise InvalidInputError("joint angle lists must have six entries each")
        return cls(
            base_joints_mm=_ring_points_mm(base_radius_mm, b),
            platform_joints_mm=_ring_points_mm(platform_radius_mm, p),
            rod_length_min_mm=rod_length_min_mm,
            rod_length_max_mm=rod_length_max_mm,
            hinge_max_rad=float(np.deg2rad(hinge_max_deg)),
            rod_diameter_mm=rod_diameter_mm,
            base_ring_radius_mm=base_radius_mm,
            platform_ring_radius_mm=platform_radius_mm,
            ring_tube_radius_mm=ring_tube_radius_mm,
        )

    @property
    def rings_modelled(self) -> bool:
        """Whether the base and moving rings are in the collision model (tori)."""
        return self.ring_tube_radius_mm > 0.0

    @property
    def hinge_max_deg(self) -> float:
        return float(np.rad2deg(self.hinge_max_rad))

    @property
    def characteristic_length_mm(self) -> float:
        """Mean platform joint radius: the length that makes the Jacobian dimensionless."""
        return float(np.mean(np.linalg.norm(self.platform_joints_mm[:, :2], axis=1)))


def default_geometry() -> HexapodGeometry:
    """The documented default hexapod (see module constants)."""
    return HexapodGeometry.from_rings()


def _batch_pose(position_mm: ArrayLike, rotation: ArrayLike) -> tuple[FloatArray, FloatArray]:
    p = np.asarray(position_mm, dtype=float)
    r = np.asarray(rotation, dtype=float)
    if p.shape[-1:] != (3,) or r.shape[-2:] != (3, 3):
        raise InvalidInputError(
            f"positions must be (..., 3) and rotations (..., 3, 3); got {p.shape} and {r.shape}"
        )
    p2 = p.reshape(-1, 3)
    r2 = r.reshape(-1, 3, 3)
    n = max(p2.shape[0], r2.shape[0])
    if p2.shape[0] not in (1, n) or r2.shape[0] not in (1, n):
        raise InvalidInputError(f"{p2.shape[0]} positions do not match {r2.shape[0]} rotations")
    p2 = np.broadcast_to(p2, (n, 3))
    r2 = np.broadcast_to(r2, (n, 3, 3))
    if not (np.all(np.isfinite(p2)) and np.all(np.isfinite(r2))):
        raise InvalidInputError("poses must be finite")
    return p2, r2


def _rotated_n36(rotation: FloatArray, vectors: FloatArray) -> FloatArray:
    """``R_n @ v_k`` for ``N`` rotations and six vectors, in the ``(N, 3, 6)`` layout.

    One ``(3N x 3) @ (3 x 6)`` matrix product: several times faster than a batched einsum.
    """
    n = rotation.shape[0]
    out = np.ascontiguousarray(rotation).reshape(3 * n, 3) @ vectors.T
    return np.asarray(out.reshape(n, 3, 6), dtype=float)


def rod_vectors_mm(
    geometry: HexapodGeometry, position_mm: ArrayLike, rotation: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Rod vectors ``q_i`` and the platform joint offsets ``R p_i``, batched.

    Returns
    -------
    q_mm : (N, 6, 3) float
        Base joint to platform joint, base frame.
    rp_mm : (N, 6, 3) float
        Platform joint relative to the platform origin, base-frame orientation.
    """
    p, r = _batch_pose(position_mm, rotation)
    rp = _rotated_n36(r, geometry.platform_joints_mm).transpose(0, 2, 1)
    q = p[:, None, :] + rp - geometry.base_joints_mm[None, :, :]
    return q, rp


def rod_lengths_mm(
    geometry: HexapodGeometry, position_mm: ArrayLike, rotation: ArrayLike
) -> FloatArray:
    """Inverse kinematics, lengths only: ``(N, 6)`` mm (the fast path)."""
    p, r = _batch_pose(position_mm, rotation)
    q = _rotated_n36(r, geometry.platform_joints_mm)
    q += p[:, :, None]
    q -= geometry.base_joints_mm.T[None, :, :]
    np.square(q, out=q)
    return np.asarray(np.sqrt(q.sum(axis=1)), dtype=float)


@dataclass(frozen=True)
class InverseKinematics:
    """Inverse kinematics of ``N`` poses.

    Attributes
    ----------
    rod_lengths_mm : (N, 6) float
    rod_unit : (N, 6, 3) float
        Unit rod axes ``n_i``, base to platform, base frame.
    base_hinge_rad, platform_hinge_rad : (N, 6) float
        Hinge angles (see module docstring).
    """

    rod_lengths_mm: FloatArray
    rod_unit: FloatArray
    base_hinge_rad: FloatArray
    platform_hinge_rad: FloatArray

    @property
    def hinge_deg(self) -> FloatArray:
        """``(N, 12)``: six base hinges, then six platform hinges, degrees."""
        return deg_from_rad(np.concatenate([self.base_hinge_rad, self.platform_hinge_rad], axis=1))


def inverse_kinematics(
    geometry: HexapodGeometry, position_mm: ArrayLike, rotation: ArrayLike
) -> InverseKinematics:
    """Rod lengths, rod axes and all twelve hinge angles of ``N`` poses (vectorised).

    Parameters
    ----------
    position_mm : (N, 3) or (3,) float
        Platform origin in the base frame.
    rotation : (N, 3, 3) or (3, 3) float
        ``base_R_platform``.
    """
    p, r = _batch_pose(position_mm, rotation)
    q = _rotated_n36(r, geometry.platform_joints_mm)
    q += p[:, :, None]
    q -= geometry.base_joints_mm.T[None, :, :]
    lengths = np.sqrt(np.sum(q * q, axis=1))
    q /= lengths[:, None, :]
    cos_base = np.sum(q * geometry.base_neutral_axes.T[None, :, :], axis=1)
    axes_platform = _rotated_n36(r, geometry.platform_neutral_axes)
    cos_platform = np.sum(q * axes_platform, axis=1)
    return InverseKinematics(
        rod_lengths_mm=lengths,
        rod_unit=q.transpose(0, 2, 1),
        base_hinge_rad=np.arccos(np.clip(cos_base, -1.0, 1.0)),
        platform_hinge_rad=np.arccos(np.clip(cos_platform, -1.0, 1.0)),
    )


class LimitKind(StrEnum):
    ROD_TOO_LONG = "rod_length_max"
    ROD_TOO_SHORT = "rod_length_min"
    BASE_HINGE = "base_hinge_max"
    PLATFORM_HINGE = "platform_hinge_max"


@dataclass(frozen=True)
class LimitViolation:
    """One broken limit. ``rod`` is 1-based (as clinicians and strut labels count)."""

    kind: LimitKind
    rod: int
    value: float
    limit: float
    unit: str

    @property
    def excess(self) -> float:
        """How far past the limit, in ``unit`` (always > 0)."""
        return abs(self.value - self.limit)

    def message(self, where: str = "") -> str:
        suffix = f" at {where}" if where else ""
        if self.kind is LimitKind.ROD_TOO_LONG:
            what = (
                f"rod {self.rod} length {self.value:.1f} mm exceeds the {self.limit:g} mm maximum"
            )
        elif self.kind is LimitKind.ROD_TOO_SHORT:
            what = (
                f"rod {self.rod} length {self.value:.1f} mm is below the {self.limit:g} mm minimum"
            )
        else:
            side = "base" if self.kind is LimitKind.BASE_HINGE else "platform"
            what = (
                f"rod {self.rod} {side} hinge angle {self.value:.1f} deg exceeds the "
                f"{self.limit:g} deg maximum"
            )
        return what + suffix

    def as_dict(self) -> dict[str, object]:
        return {
            "kind": self.kind.value,
            "rod": self.rod,
            "value": self.value,
            "limit": self.limit,
            "unit": self.unit,
            "excess": self.excess,
            "message": self.message(),
        }


def limit_violations(
    geometry: HexapodGeometry,
    rod_lengths_mm: ArrayLike,
    base_hinge_rad: ArrayLike,
    platform_hinge_rad: ArrayLike,
) -> list[LimitViolation]:
    """Every limit one pose breaks (empty list: feasible). Limits are inclusive.

    Parameters
    ----------
    rod_lengths_mm : (6,) float
    base_hinge_rad, platform_hinge_rad : (6,) float
    """
    lengths = np.asarray(rod_lengths_mm, dtype=float).reshape(6)
    hb = np.asarray(base_hinge_rad, dtype=float).reshape(6)
    hp = np.asarray(platform_hinge_rad, dtype=float).reshape(6)
    out: list[LimitViolation] = []
    for i in range(6):
        if lengths[i] > geometry.rod_length_max_mm:
            out.append(
                LimitViolation(
                    LimitKind.ROD_TOO_LONG,
                    i + 1,
                    float(lengths[i]),
                    geometry.rod_length_max_mm,
                    "mm",
                )
            )
        if lengths[i] < geometry.rod_length_min_mm:
            out.append(
                LimitViolation(
                    LimitKind.ROD_TOO_SHORT,
                    i + 1,
                    float(lengths[i]),
                    geometry.rod_length_min_mm,
                    "mm",
                )
            )
    for kind, angles in ((LimitKind.BASE_HINGE, hb), (LimitKind.PLATFORM_HINGE, hp)):
        for i in range(6):
            if angles[i] > geometry.hinge_max_rad:
                out.append(
                    LimitViolation(
                        kind, i + 1, float(np.rad2deg(angles[i])), geometry.hinge_max_deg, "deg"
                    )
                )
    return out


def feasibility_reports(
    geometry: HexapodGeometry, ik: InverseKinematics
) -> list[list[LimitViolation]]:
    """Per pose of a batched IK, the list of broken limits (empty: feasible)."""
    bad = np.flatnonzero(np.logical_not(feasible_mask(geometry, ik)))
    out: list[list[LimitViolation]] = [[] for _ in range(ik.rod_lengths_mm.shape[0])]
    for k in bad:
        out[k] = limit_violations(
            geometry, ik.rod_lengths_mm[k], ik.base_hinge_rad[k], ik.platform_hinge_rad[k]
        )
    return out


def feasible_mask(geometry: HexapodGeometry, ik: InverseKinematics) -> NDArray[np.bool_]:
    """``(N,)`` bool: all rods and hinges within limits (inclusive)."""
    ok = np.all(ik.rod_lengths_mm <= geometry.rod_length_max_mm, axis=1)
    ok &= np.all(ik.rod_lengths_mm >= geometry.rod_length_min_mm, axis=1)
    ok &= np.all(ik.base_hinge_rad <= geometry.hinge_max_rad, axis=1)
    ok &= np.all(ik.platform_hinge_rad <= geometry.hinge_max_rad, axis=1)
    return np.asarray(ok)


def jacobian(geometry: HexapodGeometry, position_mm: ArrayLike, rotation: ArrayLike) -> FloatArray:
    """Rod-length Jacobian ``(N, 6, 6)``: rows ``[n_i^T, (R p_i x n_i)^T]``.

    ``dl = J @ [dp_mm; w_rad]`` with ``w`` the angular step in the base frame.
    """
    q, rp = rod_vectors_mm(geometry, position_mm, rotation)
    unit = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.concatenate([unit, np.cross(rp, unit)], axis=-1)


def condition_number(
    geometry: HexapodGeometry, position_mm: ArrayLike, rotation: ArrayLike
) -> FloatArray:
    """``(N,)`` 2-norm condition number of the dimensionless Jacobian.

    The angular columns are divided by :attr:`HexapodGeometry.characteristic_length_mm`
    so translation and rotation are on one scale; 1 is ideal, infinity is singular.
    """
    j = jacobian(geometry, position_mm, rotation).copy()
    j[..., 3:] /= geometry.characteristic_length_mm
    return np.asarray(np.linalg.cond(j), dtype=float)


def _rotation_from_vector(w: FloatArray) -> FloatArray:
    """Rodrigues: ``(N, 3)`` rotation vectors (rad) -> ``(N, 3, 3)`` matrices."""
    theta = np.linalg.norm(w, axis=1)
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    k = w / safe[:, None]
    kx = np.zeros((w.shape[0], 3, 3))
    kx[:, 0, 1], kx[:, 0, 2] = -k[:, 2], k[:, 1]
    kx[:, 1, 0], kx[:, 1, 2] = k[:, 2], -k[:, 0]
    kx[:, 2, 0], kx[:, 2, 1] = -k[:, 1], k[:, 0]
    s = np.where(small, 0.0, np.sin(theta))[:, None, None]
    c = np.where(small, 0.0, 1.0 - np.cos(theta))[:, None, None]
    eye = np.broadcast_to(np.eye(3), kx.shape)
    out = eye + s * kx + c * (kx @ kx)
    # first order for tiny steps (kx is a unit axis there, so use w directly)
    if np.any(small):
        wx = np.zeros((int(small.sum()), 3, 3))
        ws = w[small]
        wx[:, 0, 1], wx[:, 0, 2] = -ws[:, 2], ws[:, 1]
        wx[:, 1, 0], wx[:, 1, 2] = ws[:, 2], -ws[:, 0]
        wx[:, 2, 0], wx[:, 2, 1] = -ws[:, 1], ws[:, 0]
        out[small] = np.eye(3) + wx
    return np.asarray(out, dtype=float)


def _reorthonormalise(r: FloatArray) -> FloatArray:
    u, _, vt = np.linalg.svd(r)
    return np.asarray(u @ vt, dtype=float)


@dataclass(frozen=True)
class ForwardKinematics:
    """Result of the Newton forward kinematics of ``N`` rod-length sets.

    Attributes
    ----------
    position_mm : (N, 3) float
    rotation : (N, 3, 3) float
    converged : (N,) bool
        ``residual_mm <= tol_mm`` within ``max_iterations``.
    iterations : (N,) int
    residual_mm : (N,) float
        ``max_i |l_i(measured) - l_i(pose)|`` at the returned pose.
    """

    position_mm: FloatArray
    rotation: FloatArray
    converged: np.ndarray
    iterations: np.ndarray
    residual_mm: FloatArray

    @property
    def all_converged(self) -> bool:
        return bool(np.all(self.converged))

    def pose(self, k: int) -> Pose:
        return Pose(self.position_mm[k], self.rotation[k])


FK_TOLERANCE_MM = 1e-10
FK_MAX_ITERATIONS = 50
_MAX_STEP_MM = 50.0
_MAX_STEP_RAD = 0.3


def forward_kinematics(
    geometry: HexapodGeometry,
    rod_lengths_mm: ArrayLike,
    initial_position_mm: ArrayLike,
    initial_rotation: ArrayLike | None = None,
    tol_mm: float = FK_TOLERANCE_MM,
    max_iterations: int = FK_MAX_ITERATIONS,
) -> ForwardKinematics:
    """Pose from six rod lengths by Newton iteration (paper eq. 7-8), batched.

    Parameters
    ----------
    rod_lengths_mm : (N, 6) or (6,) float
        Measured or commanded rod lengths ``q_m``.
    initial_position_mm : (N, 3) or (3,) float
        Initial guess ``l_0`` (position part); warm-start it from a neighbouring pose.
    initial_rotation : (N, 3, 3) or (3, 3) float, optional
        Initial guess (rotation part), identity if omitted.
    tol_mm : float
        Convergence when the largest rod-length residual is at most this.
    max_iterations : int
        Iteration cap; poses that do not converge are reported, not hidden.

    Steps are clipped to 50 mm / 0.3 rad so a poor guess cannot fly off.
    """
    q_m = np.asarray(rod_lengths_mm, dtype=float)
    if q_m.shape[-1:] != (6,) or not np.all(np.isfinite(q_m)) or np.any(q_m <= 0):
        raise InvalidInputError(f"rod_lengths_mm must be positive finite (..., 6), got {q_m.shape}")
    q_m = q_m.reshape(-1, 6)
    n = q_m.shape[0]
    rot0 = np.eye(3) if initial_rotation is None else initial_rotation
    p0, r0 = _batch_pose(initial_position_mm, rot0)
    if p0.shape[0] == 1 and n > 1:
        p0 = np.broadcast_to(p0, (n, 3))
        r0 = np.broadcast_to(r0, (n, 3, 3))
    if p0.shape[0] != n:
        raise InvalidInputError(f"{p0.shape[0]} initial poses for {n} rod-length sets")
    if not (tol_mm > 0 and max_iterations >= 1):
        raise InvalidInputError("tol_mm must be > 0 and max_iterations >= 1")
    pos = np.array(p0, dtype=float)
    rot = np.array(r0, dtype=float)
    iterations = np.zeros(n, dtype=int)
    residual = np.full(n, np.inf)
    active = np.arange(n)
    for _ in range(max_iterations + 1):
        q, rp = rod_vectors_mm(geometry, pos[active], rot[active])
        lengths = np.linalg.norm(q, axis=-1)
        err = q_m[active] - lengths
        res = np.max(np.abs(err), axis=1)
        residual[active] = res
        done = res <= tol_mm
        active = active[~done]
        if active.size == 0 or np.all(iterations[active] >= max_iterations):
            break
        q, rp, lengths, err = q[~done], rp[~done], lengths[~done], err[~done]
        unit = q / lengths[..., None]
        jac = np.concatenate([unit, np.cross(rp, unit)], axis=-1)
        try:
            step = np.linalg.solve(jac, err[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(jac[0], err[0], rcond=None)[0][None, :]  # pragma: no cover
            if jac.shape[0] > 1:  # pragma: no cover - singular batch: fall back pose by pose
                step = np.stack(
                    [np.linalg.lstsq(j, e, rcond=None)[0] for j, e in zip(jac, err, strict=True)]
                )
        dp, w = step[:, :3], step[:, 3:]
        scale = np.minimum(
            1.0,
            np.minimum(
                _MAX_STEP_MM / np.maximum(np.linalg.norm(dp, axis=1), 1e-300),
                _MAX_STEP_RAD / np.maximum(np.linalg.norm(w, axis=1), 1e-300),
            ),
        )
        scale = np.where(np.isfinite(scale), scale, 0.0)
        pos[active] += scale[:, None] * dp
        rot[active] = _rotation_from_vector(scale[:, None] * w) @ rot[active]
        iterations[active] += 1
    rot = _reorthonormalise(rot)
    converged = residual <= tol_mm
    return ForwardKinematics(pos, rot, converged, iterations, residual)


def forward_kinematics_path(
    geometry: HexapodGeometry,
    rod_lengths_mm: ArrayLike,
    initial_position_mm: ArrayLike,
    initial_rotation: ArrayLike | None = None,
    tol_mm: float = FK_TOLERANCE_MM,
    max_iterations: int = FK_MAX_ITERATIONS,
    block: int = 64,
) -> ForwardKinematics:
    """Forward kinematics along a densely sampled trajectory, warm-started sample to sample.

    The path is solved in blocks of ``block`` consecutive samples: each block is
    started from the last converged pose of the previous block, extrapolated
    linearly in position and rotation (constant-velocity guess), so a smooth path
    needs only a few Newton iterations per sample while the work stays batched.

    Parameters
    ----------
    rod_lengths_mm : (N, 6) float
        Rod lengths along the trajectory, in time order.
    initial_position_mm, initial_rotation :
        Guess for the first sample (e.g. the desired start pose).
    """
    q_m = np.asarray(rod_lengths_mm, dtype=float).reshape(-1, 6)
    n = q_m.shape[0]
    if block < 1:
        raise InvalidInputError(f"block must be >= 1, got {block}")
    pos = np.empty((n, 3))
    rot = np.empty((n, 3, 3))
    conv = np.zeros(n, dtype=bool)
    its = np.zeros(n, dtype=int)
    res = np.zeros(n)
    rot0 = np.eye(3) if initial_rotation is None else initial_rotation
    p_prev, r_prev = _batch_pose(initial_position_mm, rot0)
    p_prev, r_prev = p_prev[0].copy(), r_prev[0].copy()
    first = forward_kinematics(geometry, q_m[:1], p_prev, r_prev, tol_mm, max_iterations)
    pos[0], rot[0] = first.position_mm[0], first.rotation[0]
    conv[0], its[0], res[0] = first.converged[0], first.iterations[0], first.residual_mm[0]
    vel_p = np.zeros(3)
    w_prev = np.zeros(3)
    start = 1
    while start < n:
        stop = min(n, start + block)
        k = np.arange(1, stop - start + 1, dtype=float)
        guess_p = pos[start - 1][None, :] + k[:, None] * vel_p[None, :]
        guess_r = _rotation_from_vector(k[:, None] * w_prev[None, :]) @ rot[start - 1]
        fk = forward_kinematics(geometry, q_m[start:stop], guess_p, guess_r, tol_mm, max_iterations)
        pos[start:stop], rot[start:stop] = fk.position_mm, fk.rotation
        conv[start:stop], its[start:stop], res[start:stop] = (
            fk.converged,
            fk.iterations,
            fk.residual_mm,
        )
        last = stop - 1
        vel_p = pos[last] - pos[last - 1]
        d = rot[last] @ rot[last - 1].T
        angle = np.arccos(np.clip((np.trace(d) - 1.0) / 2.0, -1.0, 1.0))
        axis = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
        sin = np.sin(angle)
        w_prev = axis * (angle / (2.0 * sin)) if sin > 1e-12 else axis / 2.0
        start = stop
    return ForwardKinematics(pos, rot, conv, its, res)


@dataclass(frozen=True)
class PoseReport:
    """Kinematics of one pose, as the CLI and API report it."""

    pose: Pose
    rod_lengths_mm: FloatArray
    hinge_deg: FloatArray
    condition_number: float
    violations: list[LimitViolation]

    @property
    def feasible(self) -> bool:
        return not self.violations


def pose_report(geometry: HexapodGeometry, pose: Pose) -> PoseReport:
    """Rod lengths, twelve hinge angles, condition number and limit violations of one pose."""
    ik = inverse_kinematics(geometry, pose.position_mm, pose.rotation)
    return PoseReport(
        pose=pose,
        rod_lengths_mm=ik.rod_lengths_mm[0],
        hinge_deg=ik.hinge_deg[0],
        condition_number=float(condition_number(geometry, pose.position_mm, pose.rotation)[0]),
        violations=limit_violations(
            geometry, ik.rod_lengths_mm[0], ik.base_hinge_rad[0], ik.platform_hinge_rad[0]
        ),
    )


def choose_strut_sizes(
    sizes: tuple[StrutSize, ...],
    start_lengths_mm: ArrayLike,
    goal_lengths_mm: ArrayLike | None = None,
    declared: tuple[int | None, ...] | None = None,
) -> tuple[int, ...]:
    """The size each strut is mounted in: the declared one, else the smallest that fits.

    "Smallest that fits" (to avoid a swap where one size does): among the sizes whose
    range holds the strut's start length *and* its goal length, the one with the
    smallest ``length_max_mm`` (then the narrowest range); when none holds both, the
    smallest that holds the start length (the prescription will then flag a swap).

    Parameters
    ----------
    sizes : tuple of StrutSize
    start_lengths_mm, goal_lengths_mm : (6,) float
        Strut lengths at the start (as mounted) and at the goal, mm.
    declared : tuple of (int or None), optional
        Six entries: an index into ``sizes`` for a declared size, ``None`` to choose.

    Raises
    ------
    InvalidInputError
        A declared size does not hold the strut's start length, or no size does;
        the message names the strut, the length and the range.
    """
    start = np.asarray(start_lengths_mm, dtype=float).reshape(6)
    goal = None if goal_lengths_mm is None else np.asarray(goal_lengths_mm, float).reshape(6)
    if not sizes:
        raise InvalidInputError("choose_strut_sizes needs at least one strut size")
    out: list[int] = []
    for i in range(6):
        k = None if declared is None else declared[i]
        if k is not None:
            sz = sizes[k]
            if not sz.contains(float(start[i])):
                raise InvalidInputError(
                    f"strut {i + 1} length {start[i]:.2f} mm at the start is outside its "
                    f"declared size '{sz.name}' [{sz.length_min_mm:g}, {sz.length_max_mm:g}] mm"
                )
            out.append(k)
            continue
        fits = [j for j, sz in enumerate(sizes) if sz.contains(float(start[i]))]
        if not fits:
            ranges = ", ".join(
                f"'{sz.name}' [{sz.length_min_mm:g}, {sz.length_max_mm:g}]" for sz in sizes
            )
            raise InvalidInputError(
                f"strut {i + 1} length {start[i]:.2f} mm at the start fits no strut size "
                f"({ranges} mm)"
            )
        both = [j for j in fits if goal is not None and sizes[j].contains(float(goal[i]))]

        def key(j: int) -> tuple[float, float]:
            return (sizes[j].length_max_mm, sizes[j].length_max_mm - sizes[j].length_min_mm)

        out.append(min(both or fits, key=key))
    return tuple(out)
