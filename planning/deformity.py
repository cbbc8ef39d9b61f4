"""Clinicians' deformity and mounting parameters <-> the planner's start and goal poses.

Frame software for hexapod fixators (Taylor Spatial Frame and its peers) takes the
deformity as six numbers read off two orthogonal radiographs, and the frame's
mounting as four; this module converts them to the robot's poses and back, exactly.
Pure numpy; degrees and mm at the public edges (the parameter dataclasses), radians
inside.

Frames (figure in words)
------------------------
* ``B`` -- the robot's base frame: the proximal ring, ``z`` along its normal toward
  the distal ring. ``P`` -- the platform frame: the distal ring, origin at its centre
  (the fragment reference point of the case). A pose is ``base_T_platform``.
* The **reference ring** is the ring on the reference fragment: ``B`` when the
  proximal fragment is the reference, ``P`` when the distal one is. The other ring
  and its fragment are **moving**.
* The **anatomical frame** ``A`` is fixed to the reference ring::

      z_A  along the ring axis, from the reference ring toward the moving ring
      y_A  anterior
      x_A  = y_A x z_A   (right-handed)

  For a proximal reference, ``z_A = z_B``; for a distal one ``z_A = -z_P``. With a
  rotary offset of 0 the anterior direction is the reference ring's own ``+y`` axis;
  ``rotary_offset_deg`` turns it about ``z_A`` (right-hand rule). In matrices:
  ``ref_R_A = F @ Rz(rotary_offset)`` with ``F = I`` (proximal reference) or
  ``F = Ry(180 deg)`` (distal reference).
  ``x_A`` then points **medially** on a right limb with a proximal reference (and on
  a left limb with a distal one) and **laterally** otherwise: ``lateral = l * x_A``
  with ``l = -1`` for (right, proximal) and (left, distal), ``+1`` for the others
  (:func:`lateral_sign`). That is the only place the side enters.
* The **origin** ``O`` (virtual hinge) is a point on the reference fragment, at the
  mounting offsets from the reference ring's centre, with the axes of ``A``.

Deformity model
---------------
The moving fragment's deformed position is its corrected (reduced) position moved by
the rigid transform ``D = (R, t)`` expressed in ``O``: a point at ``x`` (in ``O``)
when corrected is at ``R x + t`` when deformed. So ``t`` is where the
*corresponding point* (the moving-fragment point that meets the origin once
corrected) sits now, and ``R`` is the moving fragment's orientation relative to the
reference fragment. In the reference ring frame, with ``C = ref_T_O``::

    ref_T_moving(deformed) = C @ D @ inv(C) @ ref_T_moving(corrected)

and ``ref_T_moving`` is the pose itself (proximal reference) or its inverse
(distal reference).

Projected angles -> one rotation. The moving fragment's axis ``d = R e_z`` (in ``A``)
is seen in the AP radiograph (coronal plane) at ``tan(ap) = d_medial / d_z`` and in
the lateral radiograph (sagittal plane) at ``tan(lat) = d_anterior / d_z``, so
``d ~ (tan ap, tan lat, 1)`` in (medial, anterior, axial) terms. The true angulation
is ``theta`` with ``tan^2 theta = tan^2 ap + tan^2 lat`` and the plane of angulation
is at ``atan2(tan lat, tan ap)`` from the medial direction toward the anterior one
(the oblique-plane relations of deformity analysis). ``R = Rmin(e_z -> d) @
Rz(l * axial_rotation)``: first the axial rotation about the fragment's own axis,
then the smallest rotation tilting ``e_z`` onto ``d``. This inverts exactly for
``d_z > 0`` (both projected angles inside (-90, 90) deg).

Sign conventions (the dataclass fields; clinical labels in brackets)
-------------------------------------------------------------------
Positive means the moving fragment tilts or moves **medially** (AP view),
**anteriorly** (lateral view), rotates **internally**, or is **long**:

==========================  =====================  =====================
field                       positive               negative
==========================  =====================  =====================
``ap_angulation_deg``       varus (tilts medially)  valgus (laterally)
``ap_translation_mm``       medial                 lateral
``lateral_angulation_deg``  recurvatum (tilts      procurvatum (tilts
                            anteriorly, apex       posteriorly, apex
                            posterior)             anterior)
``lateral_translation_mm``  anterior               posterior
``axial_rotation_deg``      internal               external
``axial_translation_mm``    long (distracted)      short (overlapping)
==========================  =====================  =====================

Angulation names are those of the apex, so they mean the same deformity whichever
fragment is the reference; translations and the rotation describe the *moving*
fragment relative to the reference one. Mounting: ``ap_offset_mm`` is the origin's
medial (+) / lateral (-) offset from the reference ring's centre (measured on the AP
radiograph), ``lateral_offset_mm`` its anterior (+) / posterior (-) offset (lateral
radiograph), ``axial_offset_mm`` its offset along ``z_A`` (+ toward the moving ring).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from planning.errors import InvalidInputError, KinematicsError
from planning.pose import Pose, rotation_angle_rad
from planning.robot import HexapodGeometry, forward_kinematics
from planning.units import FloatArray, deg_from_rad, rad_from_deg

Side = Literal["left", "right"]
Reference = Literal["proximal", "distal"]

ANGULATION_LIMIT_DEG = 90.0
"""Projected angulations must lie strictly inside +-90 deg (the axis must point
toward the moving ring for the two views to define it)."""
MISMATCH_TOLERANCE_MM = 1.0
"""Default tolerance of :func:`check_mounting` on the corresponding point (mm):
about the precision of a translation read off a radiograph."""
MISMATCH_TOLERANCE_DEG = 1.0
"""Default tolerance of :func:`check_mounting` on the fragment's orientation (deg)."""

LABELS: dict[str, tuple[str, str]] = {
    "ap_angulation_deg": ("varus", "valgus"),
    "ap_translation_mm": ("medial", "lateral"),
    "lateral_angulation_deg": ("recurvatum", "procurvatum"),
    "lateral_translation_mm": ("anterior", "posterior"),
    "axial_rotation_deg": ("internal", "external"),
    "axial_translation_mm": ("long", "short"),
}
"""Clinical label of a positive and of a negative value of each deformity field."""


def _check_finite(owner: str, name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v):
        raise InvalidInputError(f"{owner}.{name} must be finite, got {value}")
    return v


@dataclass(frozen=True)
class DeformityParameters:
    """The moving fragment relative to the reference fragment, about the origin.

    Signs in the module docstring (positive: varus, medial, recurvatum, anterior,
    internal, long). Angulations are the projected angles of the two radiographs.
    """

    ap_angulation_deg: float = 0.0
    ap_translation_mm: float = 0.0
    lateral_angulation_deg: float = 0.0
    lateral_translation_mm: float = 0.0
    axial_rotation_deg: float = 0.0
    axial_translation_mm: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(
                self, f.name, _check_finite("deformity", f.name, getattr(self, f.name))
            )
        for name in ("ap_angulation_deg", "lateral_angulation_deg"):
            v = getattr(self, name)
            if not abs(v) < ANGULATION_LIMIT_DEG:
                raise InvalidInputError(
                    f"deformity.{name} = {v} deg: a projected angulation must lie strictly "
                    f"inside +-{ANGULATION_LIMIT_DEG:g} deg"
                )
        if not -180.0 < self.axial_rotation_deg <= 180.0:
            raise InvalidInputError(
                f"deformity.axial_rotation_deg = {self.axial_rotation_deg} deg must lie in "
                "(-180, 180] deg"
            )

    @property
    def true_angulation_deg(self) -> float:
        """Magnitude of the 3D angulation: ``tan^2 = tan^2 ap + tan^2 lat``."""
        t_ap = np.tan(rad_from_deg(self.ap_angulation_deg))
        t_lat = np.tan(rad_from_deg(self.lateral_angulation_deg))
        return float(deg_from_rad(np.arctan(np.hypot(t_ap, t_lat))))

    @property
    def plane_deg(self) -> float:
        """Plane of angulation: direction of the tilt, deg from medial toward anterior."""
        t_ap = np.tan(rad_from_deg(self.ap_angulation_deg))
        t_lat = np.tan(rad_from_deg(self.lateral_angulation_deg))
        return float(deg_from_rad(np.arctan2(t_lat, t_ap)))

    def labelled(self) -> dict[str, dict[str, float | str]]:
        """Each field as ``{"value": |x|, "label": ...}``; ``"none"`` below 1e-9 (deg or mm)."""
        out: dict[str, dict[str, float | str]] = {}
        for name, (pos, neg) in LABELS.items():
            v = float(getattr(self, name))
            label = "none" if abs(v) < 1e-9 else (pos if v > 0 else neg)
            out[name.rsplit("_", 1)[0]] = {
                "value": 0.0 if label == "none" else abs(v),
                "label": label,
            }
        return out

    def as_array(self) -> FloatArray:
        """``(6,)`` in field order."""
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=float)


@dataclass(frozen=True)
class MountingParameters:
    """Where the origin sits relative to the reference ring, and the ring's rotary offset.

    ``ap_offset_mm``: medial (+) / lateral (-); ``lateral_offset_mm``: anterior (+) /
    posterior (-); ``axial_offset_mm``: along the ring axis, + toward the moving ring;
    ``rotary_offset_deg``: the anterior direction is the reference ring's ``+y`` axis
    turned by this about ``z_A`` (right-hand rule).
    """

    ap_offset_mm: float = 0.0
    lateral_offset_mm: float = 0.0
    axial_offset_mm: float = 0.0
    rotary_offset_deg: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(
                self, f.name, _check_finite("mounting", f.name, getattr(self, f.name))
            )


def _check_side_reference(side: str, reference: str) -> None:
    if side not in ("left", "right"):
        raise InvalidInputError(f"side must be 'left' or 'right', got {side!r}")
    if reference not in ("proximal", "distal"):
        raise InvalidInputError(f"reference must be 'proximal' or 'distal', got {reference!r}")


def lateral_sign(side: Side, reference: Reference) -> float:
    """``l`` with ``lateral = l * x_A``: -1 for (right, proximal) and (left, distal), else +1."""
    _check_side_reference(side, reference)
    return -1.0 if (side == "right") == (reference == "proximal") else 1.0


def _rz(angle_rad: float) -> FloatArray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _homogeneous(rotation: ArrayLike, position: ArrayLike) -> FloatArray:
    r = np.asarray(rotation, dtype=float)
    p = np.asarray(position, dtype=float)
    out = np.zeros((*r.shape[:-2], 4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = p
    out[..., 3, 3] = 1.0
    return out


def _inverse(t: FloatArray) -> FloatArray:
    r = np.swapaxes(t[..., :3, :3], -1, -2)
    return _homogeneous(r, -(r @ t[..., :3, 3:])[..., 0])


def _min_rotation(d: FloatArray) -> FloatArray:
    """``(..., 3, 3)`` smallest rotation taking ``e_z`` to the unit vectors ``d`` (d_z > -1).

    Rodrigues with ``k = e_z x d``: ``R = I + [k]x + [k]x^2 / (1 + d_z)``.
    """
    a, b, c = d[..., 0], d[..., 1], d[..., 2]
    f = 1.0 / (1.0 + c)
    out = np.empty((*d.shape[:-1], 3, 3))
    out[..., 0, 0] = 1.0 - a * a * f
    out[..., 0, 1] = -a * b * f
    out[..., 0, 2] = a
    out[..., 1, 0] = -a * b * f
    out[..., 1, 1] = 1.0 - b * b * f
    out[..., 1, 2] = b
    out[..., 2, 0] = -a
    out[..., 2, 1] = -b
    out[..., 2, 2] = c
    return out


def origin_frame(mounting: MountingParameters, side: Side, reference: Reference) -> FloatArray:
    """``(4, 4)`` ``ref_T_O``: the origin with the anatomical axes, in the reference ring frame."""
    ell = lateral_sign(side, reference)
    flip = np.eye(3) if reference == "proximal" else np.diag([-1.0, 1.0, -1.0])  # Ry(180 deg)
    ref_r_a = flip @ _rz(float(rad_from_deg(mounting.rotary_offset_deg)))
    o_a = np.array(
        [-ell * mounting.ap_offset_mm, mounting.lateral_offset_mm, mounting.axial_offset_mm]
    )
    return _homogeneous(ref_r_a, ref_r_a @ o_a)


def deformity_transform(
    deformity: DeformityParameters, side: Side, reference: Reference
) -> FloatArray:
    """``(4, 4)`` ``D`` in the origin frame: corrected -> deformed moving fragment."""
    ell = lateral_sign(side, reference)
    t_ap = np.tan(rad_from_deg(deformity.ap_angulation_deg))
    t_lat = np.tan(rad_from_deg(deformity.lateral_angulation_deg))
    d = np.array([-ell * t_ap, t_lat, 1.0])
    d /= np.linalg.norm(d)
    r = _min_rotation(d) @ _rz(ell * float(rad_from_deg(deformity.axial_rotation_deg)))
    t = np.array(
        [
            -ell * deformity.ap_translation_mm,
            deformity.lateral_translation_mm,
            deformity.axial_translation_mm,
        ]
    )
    return _homogeneous(r, t)


def _ref_t_moving(
    positions_mm: FloatArray, rotations: FloatArray, reference: Reference
) -> FloatArray:
    t = _homogeneous(rotations, positions_mm)
    return t if reference == "proximal" else _inverse(t)


def _pose_from_ref_t_moving(t: FloatArray, reference: Reference) -> Pose:
    m = t if reference == "proximal" else _inverse(t)
    return Pose(m[:3, 3], m[:3, :3])


def poses_from_deformity(
    deformity: DeformityParameters,
    mounting: MountingParameters,
    *,
    side: Side,
    reference: Reference,
    goal: Pose | None = None,
    start: Pose | None = None,
) -> tuple[Pose, Pose]:
    """Start and goal poses (``base_T_platform``) of a deformity; give exactly one of them.

    Parameters
    ----------
    goal : Pose, optional
        The corrected pose (e.g. the neutral frame, :func:`neutral_pose`); the start is
        the deformity applied to it about the origin.
    start : Pose, optional
        The frame's actual pose now (e.g. forward kinematics of the struts as
        mounted); the goal is the correction applied to it about the origin (what
        frame software does with the strut readings).

    Returns
    -------
    start, goal : Pose
    """
    if (goal is None) == (start is None):
        raise InvalidInputError("give exactly one of goal (corrected pose) and start (actual pose)")
    c = origin_frame(mounting, side, reference)
    d = deformity_transform(deformity, side, reference)
    if goal is not None:
        corrected = _ref_t_moving(goal.position_mm, goal.rotation, reference)
        deformed = c @ d @ _inverse(c) @ corrected
        return _pose_from_ref_t_moving(deformed, reference), goal
    assert start is not None
    deformed = _ref_t_moving(start.position_mm, start.rotation, reference)
    corrected = c @ _inverse(d) @ _inverse(c) @ deformed
    return start, _pose_from_ref_t_moving(corrected, reference)


def deformity_arrays(
    positions_mm: ArrayLike,
    rotations: ArrayLike,
    goal: Pose,
    mounting: MountingParameters,
    *,
    side: Side,
    reference: Reference,
) -> dict[str, FloatArray]:
    """The remaining deformity at ``N`` poses relative to the corrected ``goal``, batched.

    Parameters
    ----------
    positions_mm : (N, 3) float
        Platform positions in the base frame.
    rotations : (N, 3, 3) float
        ``base_R_platform``.

    Returns
    -------
    dict of (N,) float
        The six fields of :class:`DeformityParameters` plus ``true_angulation_deg`` and
        ``plane_deg``.

    Raises
    ------
    InvalidInputError
        A pose whose moving-fragment axis does not point toward the moving ring
        (a projected angulation of 90 deg or more).
    """
    p = np.asarray(positions_mm, dtype=float).reshape(-1, 3)
    r = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    if p.shape[0] != r.shape[0] or not (np.all(np.isfinite(p)) and np.all(np.isfinite(r))):
        raise InvalidInputError(
            f"positions_mm {p.shape} and rotations {r.shape} must be finite and of one length"
        )
    ell = lateral_sign(side, reference)
    c = origin_frame(mounting, side, reference)
    corrected = _ref_t_moving(goal.position_mm, goal.rotation, reference)
    deformed = _ref_t_moving(p, r, reference)
    d = _inverse(c) @ deformed @ _inverse(corrected) @ c  # (N, 4, 4)
    axis = d[:, :3, 2]
    if np.any(axis[:, 2] <= 0.0):
        k = int(np.argmax(axis[:, 2] <= 0.0))
        raise InvalidInputError(
            f"pose {k}: the moving fragment's axis is tilted "
            f"{float(deg_from_rad(np.arccos(np.clip(axis[k, 2], -1, 1)))):.3f} deg from the "
            f"reference axis, at or beyond the {ANGULATION_LIMIT_DEG:g} deg the two views "
            "can describe"
        )
    med, ant, ax = -ell * axis[:, 0], axis[:, 1], axis[:, 2]
    twist = np.swapaxes(_min_rotation(axis), -1, -2) @ d[:, :3, :3]
    rot = ell * np.arctan2(twist[:, 1, 0], twist[:, 0, 0])
    t = d[:, :3, 3]
    return {
        "ap_angulation_deg": deg_from_rad(np.arctan2(med, ax)),
        "ap_translation_mm": -ell * t[:, 0],
        "lateral_angulation_deg": deg_from_rad(np.arctan2(ant, ax)),
        "lateral_translation_mm": t[:, 1].copy(),
        "axial_rotation_deg": deg_from_rad(rot),
        "axial_translation_mm": t[:, 2].copy(),
        "true_angulation_deg": deg_from_rad(np.arctan2(np.hypot(med, ant), ax)),
        "plane_deg": deg_from_rad(np.arctan2(ant, med)),
    }


def deformity_from_pose(
    start: Pose,
    goal: Pose,
    mounting: MountingParameters,
    *,
    side: Side,
    reference: Reference,
) -> DeformityParameters:
    """The deformity that takes the corrected ``goal`` to ``start`` (the inverse of
    :func:`poses_from_deformity`); at an intermediate pose, the deformity remaining."""
    arr = deformity_arrays(
        start.position_mm[None],
        start.rotation[None],
        goal,
        mounting,
        side=side,
        reference=reference,
    )
    rot = float(arr["axial_rotation_deg"][0])
    return DeformityParameters(
        ap_angulation_deg=float(arr["ap_angulation_deg"][0]),
        ap_translation_mm=float(arr["ap_translation_mm"][0]),
        lateral_angulation_deg=float(arr["lateral_angulation_deg"][0]),
        lateral_translation_mm=float(arr["lateral_translation_mm"][0]),
        axial_rotation_deg=180.0 if rot <= -180.0 else rot,
        axial_translation_mm=float(arr["axial_translation_mm"][0]),
    )


def neutral_pose(separation_mm: float) -> Pose:
    """The neutral frame: rings parallel and coaxial, ``separation_mm`` apart (platform at
    ``(0, 0, separation_mm)``, no rotation)."""
    s = float(separation_mm)
    if not (np.isfinite(s) and s > 0.0):
        raise InvalidInputError(f"ring separation must be > 0 mm, got {separation_mm}")
    return Pose(np.array([0.0, 0.0, s]), np.eye(3))


@dataclass(frozen=True)
class MountingCheck:
    """Struts as mounted (forward kinematics) against the radiographic start pose.

    Attributes
    ----------
    actual_start : Pose
        Forward kinematics of the mounted strut lengths.
    radiographic_start : Pose
        The deformity applied to the corrected pose.
    position_error_mm : float
        Distance between the corresponding point where the radiographs put it and
        where the struts put it.
    rotation_error_deg : float
        Angle between the moving fragment's two orientations.
    strut_deformity : DeformityParameters
        The deformity the struts imply (actual start against the same corrected pose).
    fk_residual_mm : float
        Largest strut-length residual of the forward kinematics.
    """

    actual_start: Pose
    radiographic_start: Pose
    position_error_mm: float
    rotation_error_deg: float
    tolerance_mm: float
    tolerance_deg: float
    strut_deformity: DeformityParameters
    fk_residual_mm: float

    @property
    def within_tolerance(self) -> bool:
        return (
            self.position_error_mm <= self.tolerance_mm
            and self.rotation_error_deg <= self.tolerance_deg
        )

    def message(self) -> str:
        verdict = "within" if self.within_tolerance else "BEYOND"
        return (
            f"the mounted struts place the moving fragment {self.position_error_mm:.3f} mm / "
            f"{self.rotation_error_deg:.3f} deg from where the radiographs put it, {verdict} the "
            f"tolerance of {self.tolerance_mm:g} mm / {self.tolerance_deg:g} deg"
        )


def check_mounting(
    geometry: HexapodGeometry,
    strut_lengths_mm: ArrayLike,
    deformity: DeformityParameters,
    mounting: MountingParameters,
    *,
    side: Side,
    reference: Reference,
    goal: Pose,
    tolerance_mm: float = MISMATCH_TOLERANCE_MM,
    tolerance_deg: float = MISMATCH_TOLERANCE_DEG,
) -> MountingCheck:
    """Compare the frame's actual pose (forward kinematics of the struts as mounted) with
    the start pose the radiographs give (the deformity applied to the corrected ``goal``).

    Parameters
    ----------
    strut_lengths_mm : (6,) float
        Strut lengths as mounted, joint centre to joint centre, struts 1-6.
    goal : Pose
        The corrected pose the deformity is measured from (e.g. :func:`neutral_pose`).

    Raises
    ------
    KinematicsError
        The forward kinematics does not converge: no frame has these struts.
    """
    if not (tolerance_mm >= 0.0 and tolerance_deg >= 0.0):
        raise InvalidInputError(
            f"tolerances must be >= 0, got {tolerance_mm} mm, {tolerance_deg} deg"
        )
    radio, _ = poses_from_deformity(deformity, mounting, side=side, reference=reference, goal=goal)
    fk = forward_kinematics(geometry, strut_lengths_mm, radio.position_mm, radio.rotation)
    if not fk.all_converged:
        raise KinematicsError(
            f"the mounted strut lengths give no frame pose: forward kinematics did not "
            f"converge (residual {float(fk.residual_mm[0]):.3g} mm after "
            f"{int(fk.iterations[0])} iterations, started from the radiographic pose)"
        )
    actual = fk.pose(0)
    c = origin_frame(mounting, side, reference)
    d = deformity_transform(deformity, side, reference)
    point = (c @ d[:, 3])[:3]  # the corresponding point (reference frame), per radiographs
    m_radio = _ref_t_moving(radio.position_mm, radio.rotation, reference)
    m_actual = _ref_t_moving(actual.position_mm, actual.rotation, reference)
    e = m_actual @ _inverse(m_radio)
    moved = e[:3, :3] @ point + e[:3, 3]
    return MountingCheck(
        actual_start=actual,
        radiographic_start=radio,
        position_error_mm=float(np.linalg.norm(moved - point)),
        rotation_error_deg=float(deg_from_rad(rotation_angle_rad(np.eye(3), e[:3, :3]))),
        tolerance_mm=float(tolerance_mm),
        tolerance_deg=float(tolerance_deg),
        strut_deformity=deformity_from_pose(actual, goal, mounting, side=side, reference=reference),
        fk_residual_mm=float(fk.residual_mm[0]),
    )
