"""The clinical entry of a case: deformity, mounting and frame parameters.

Instead of base-frame poses, a case may give what the frame software of hexapod
fixators takes (Taylor Spatial Frame and its peers): the deformity read off two
orthogonal radiographs, where the origin (virtual hinge) sits relative to the
reference ring, and the frame as mounted. :func:`derive` turns it into the start and
goal poses with :mod:`planning.deformity` (conventions, frames and signs there).

Every deformity and mounting value is entered either as a signed number (key with
its unit: ``"ap_angulation_deg": 10``; positive = varus, medial, recurvatum,
anterior, internal, long) or with its clinical label (``"ap_angulation": {"deg": 10,
"label": "varus"}``), never both. ``axial_offset`` takes the labels ``proximal`` /
``distal`` (which one is toward the moving ring depends on ``reference``).

Poses: with ``frame.strut_lengths_mm`` the start is the frame's actual pose (forward
kinematics of the struts) and the goal the correction of the deformity applied to it
(as frame software does); with ``frame.corrected_separation_mm`` too, the struts are
checked against the radiographs (:func:`planning.deformity.check_mounting`). Without
struts, the goal is the neutral frame at ``corrected_separation_mm`` and the start
the deformity applied to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from planning.deformity import (
    MISMATCH_TOLERANCE_DEG,
    MISMATCH_TOLERANCE_MM,
    DeformityParameters,
    MountingCheck,
    MountingParameters,
    check_mounting,
    neutral_pose,
    poses_from_deformity,
)
from planning.errors import PlanningError
from planning.pose import Pose
from planning.robot import HexapodGeometry, forward_kinematics

LIMIT_MM = 1.0e4
Angle90 = Annotated[float, Field(allow_inf_nan=False, gt=-90.0, lt=90.0)]
Mm = Annotated[float, Field(allow_inf_nan=False, ge=-LIMIT_MM, le=LIMIT_MM)]
AbsAngle90 = Annotated[float, Field(allow_inf_nan=False, ge=0.0, lt=90.0)]
AbsMm = Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=LIMIT_MM)]
MIN_SIZE_MM = 0.01
"""Smallest size (radius, length, diameter, rod limit) and extent (max above min) a case may
give, mm (here and in :mod:`app.schemas.case`): nothing in a reduction is smaller, and a
fragment or bone of 1e-300 mm passed and made the certificate's geometry divide by zero
(NaN margins, a full recovery ladder of refusals)."""
PositiveMm = Annotated[float, Field(allow_inf_nan=False, ge=MIN_SIZE_MM, le=LIMIT_MM)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class _Labelled(_Strict):
    def signed(self, positive: str) -> float:
        """The value with the sign of the convention (``positive`` label = +)."""
        value = float(getattr(self, "deg", getattr(self, "mm", 0.0)))
        return value if getattr(self, "label") == positive else -value  # noqa: B009


class ApAngulation(_Labelled):
    deg: AbsAngle90
    label: Literal["varus", "valgus"]


class LateralAngulation(_Labelled):
    deg: AbsAngle90
    label: Literal["procurvatum", "recurvatum"]


class AxialRotation(_Labelled):
    deg: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=180.0)]
    label: Literal["internal", "external"]


class MedialLateral(_Labelled):
    mm: AbsMm
    label: Literal["medial", "lateral"]


class AnteriorPosterior(_Labelled):
    mm: AbsMm
    label: Literal["anterior", "posterior"]


class AxialTranslation(_Labelled):
    mm: AbsMm
    label: Literal["long", "short"]


class AxialOffset(_Labelled):
    mm: AbsMm
    label: Literal["proximal", "distal"]


def _pick(
    model: BaseModel, signed: str, labelled: str, positive: str, default: float = 0.0
) -> float:
    number = getattr(model, signed)
    entry = getattr(model, labelled)
    if entry is not None:
        return float(entry.signed(positive))
    return default if number is None else float(number)


def _one_of_each(model: BaseModel, pairs: tuple[tuple[str, str], ...]) -> None:
    for signed, labelled in pairs:
        if getattr(model, signed) is not None and getattr(model, labelled) is not None:
            raise ValueError(
                f"give {signed} (a signed number) or {labelled} (value and label), not both"
            )


class DeformityEntry(_Strict):
    """The six deformity parameters of the moving fragment (omitted = 0)."""

    ap_angulation_deg: Angle90 | None = Field(
        default=None, description="AP view angulation, deg: + varus, - valgus"
    )
    ap_angulation: ApAngulation | None = None
    ap_translation_mm: Mm | None = Field(
        default=None, description="AP view translation, mm: + medial, - lateral"
    )
    ap_translation: MedialLateral | None = None
    lateral_angulation_deg: Angle90 | None = Field(
        default=None,
        description="lateral view angulation, deg: + recurvatum (apex posterior), "
        "- procurvatum (apex anterior)",
    )
    lateral_angulation: LateralAngulation | None = None
    lateral_translation_mm: Mm | None = Field(
        default=None, description="lateral view translation, mm: + anterior, - posterior"
    )
    lateral_translation: AnteriorPosterior | None = None
    axial_rotation_deg: Annotated[float, Field(allow_inf_nan=False, gt=-180.0, le=180.0)] | None = (
        Field(default=None, description="axial rotation, deg: + internal, - external")
    )
    axial_rotation: AxialRotation | None = None
    axial_translation_mm: Mm | None = Field(
        default=None, description="axial translation, mm: + long (distracted), - short"
    )
    axial_translation: AxialTranslation | None = None

    @model_validator(mode="after")
    def _not_both(self) -> DeformityEntry:
        _one_of_each(
            self,
            tuple(
                (f"{k}_{u}", k)
                for k, u in (
                    ("ap_angulation", "deg"),
                    ("ap_translation", "mm"),
                    ("lateral_angulation", "deg"),
                    ("lateral_translation", "mm"),
                    ("axial_rotation", "deg"),
                    ("axial_translation", "mm"),
                )
            ),
        )
        return self

    def parameters(self) -> DeformityParameters:
        rot = _pick(self, "axial_rotation_deg", "axial_rotation", "internal")
        return DeformityParameters(
            ap_angulation_deg=_pick(self, "ap_angulation_deg", "ap_angulation", "varus"),
            ap_translation_mm=_pick(self, "ap_translation_mm", "ap_translation", "medial"),
            lateral_angulation_deg=_pick(
                self, "lateral_angulation_deg", "lateral_angulation", "recurvatum"
            ),
            lateral_translation_mm=_pick(
                self, "lateral_translation_mm", "lateral_translation", "anterior"
            ),
            axial_rotation_deg=180.0 if rot == -180.0 else rot,
            axial_translation_mm=_pick(self, "axial_translation_mm", "axial_translation", "long"),
        )


class MountingEntry(_Strict):
    """Where the origin sits relative to the reference ring's centre; the ring's rotary offset."""

    ap_offset_mm: Mm | None = Field(
        default=None, description="origin medial (+) / lateral (-) of the ring centre, AP view"
    )
    ap_offset: MedialLateral | None = None
    lateral_offset_mm: Mm | None = Field(
        default=None,
        description="origin anterior (+) / posterior (-) of the ring centre, lateral view",
    )
    lateral_offset: AnteriorPosterior | None = None
    axial_offset_mm: Mm | None = Field(
        default=None, description="origin along the ring axis, mm, + toward the moving ring"
    )
    axial_offset: AxialOffset | None = None
    rotary_offset_deg: Annotated[float, Field(allow_inf_nan=False, ge=-180.0, le=180.0)] = Field(
        default=0.0,
        description="the anterior direction is the reference ring's +y axis turned by this "
        "about the ring axis pointing toward the moving ring (right-hand rule), deg",
    )

    @model_validator(mode="after")
    def _not_both(self) -> MountingEntry:
        _one_of_each(
            self,
            (
                ("ap_offset_mm", "ap_offset"),
                ("lateral_offset_mm", "lateral_offset"),
                ("axial_offset_mm", "axial_offset"),
            ),
        )
        return self

    def parameters(self, reference: Literal["proximal", "distal"]) -> MountingParameters:
        toward_moving = "distal" if reference == "proximal" else "proximal"
        return MountingParameters(
            ap_offset_mm=_pick(self, "ap_offset_mm", "ap_offset", "medial"),
            lateral_offset_mm=_pick(self, "lateral_offset_mm", "lateral_offset", "anterior"),
            axial_offset_mm=_pick(self, "axial_offset_mm", "axial_offset", toward_moving),
            rotary_offset_deg=self.rotary_offset_deg,
        )


class FrameEntry(_Strict):
    """The frame: ring sizes, the struts as mounted, the corrected (neutral) ring separation."""

    proximal_ring_diameter_mm: PositiveMm | None = Field(
        default=None,
        description="diameter of the circle through the proximal ring's strut joints, mm "
        "(= 2 x robot.base_radius_mm; sets it when the robot leaves it out)",
    )
    distal_ring_diameter_mm: PositiveMm | None = Field(
        default=None,
        description="diameter of the circle through the distal ring's strut joints, mm "
        "(= 2 x robot.platform_radius_mm)",
    )
    strut_lengths_mm: Annotated[list[PositiveMm], Field(min_length=6, max_length=6)] | None = Field(
        default=None,
        description="struts 1-6 as mounted, joint centre to joint centre, mm: the start is "
        "the frame pose they give (forward kinematics)",
    )
    corrected_separation_mm: PositiveMm | None = Field(
        default=None,
        description="ring separation of the neutral frame (rings parallel and coaxial) the "
        "correction is expected to end in, mm; checks the struts against the radiographs",
    )

    @model_validator(mode="after")
    def _enough(self) -> FrameEntry:
        if self.strut_lengths_mm is None and self.corrected_separation_mm is None:
            raise ValueError(
                "give strut_lengths_mm (the struts as mounted) or corrected_separation_mm "
                "(the neutral frame the correction ends in), or both"
            )
        return self


class ClinicalEntry(_Strict):
    """The case in clinical terms; see the module docstring and :mod:`planning.deformity`."""

    side: Literal["left", "right"]
    reference: Literal["proximal", "distal"] = Field(
        default="proximal", description="the fragment (and ring) the deformity is measured from"
    )
    deformity: DeformityEntry = Field(default_factory=DeformityEntry)
    mounting: MountingEntry = Field(default_factory=MountingEntry)
    frame: FrameEntry
    mismatch_tolerance_mm: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=100.0)] = (
        MISMATCH_TOLERANCE_MM
    )
    mismatch_tolerance_deg: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=90.0)] = (
        MISMATCH_TOLERANCE_DEG
    )

    def deformity_parameters(self) -> DeformityParameters:
        return self.deformity.parameters()

    def mounting_parameters(self) -> MountingParameters:
        return self.mounting.parameters(self.reference)


@dataclass(frozen=True)
class Derivation:
    """The poses a clinical entry gives, and how.

    ``start_from`` is ``"struts"`` (forward kinematics of the struts as mounted) or
    ``"radiographs"`` (the deformity applied to the neutral frame); ``check`` compares
    the two when both can be made.
    """

    start: Pose
    goal: Pose
    start_from: str
    check: MountingCheck | None


class DerivationError(ValueError):
    """The clinical entry gives no poses; ``field`` names the entry that is at fault."""

    def __init__(self, field: str, message: str, value: object = None) -> None:
        self.field, self.value = field, value
        super().__init__(f"{field}: {message}")


def _struts_guess(geometry: HexapodGeometry, struts: np.ndarray) -> Pose:
    """A neutral pose whose struts are as long as the mounted ones on average (FK start)."""
    horizontal = geometry.platform_joints_mm[:, :2] - geometry.base_joints_mm[:, :2]
    h2 = float(np.mean(struts**2) - np.mean(np.sum(horizontal**2, axis=1)))
    return neutral_pose(float(np.sqrt(max(h2, 1.0))))


def derive(entry: ClinicalEntry, geometry: HexapodGeometry) -> Derivation:
    """Start and goal poses of a clinical entry on the frame ``geometry``.

    Raises
    ------
    DerivationError
        The struts give no frame pose (forward kinematics does not converge), or the
        deformity cannot be applied.
    """
    d = entry.deformity_parameters()
    m = entry.mounting_parameters()
    side, ref = entry.side, entry.reference
    frame = entry.frame
    try:
        if frame.strut_lengths_mm is None:
            assert frame.corrected_separation_mm is not None  # FrameEntry._enough
            start, goal = poses_from_deformity(
                d, m, side=side, reference=ref, goal=neutral_pose(frame.corrected_separation_mm)
            )
            return Derivation(start, goal, "radiographs", None)
        struts = np.asarray(frame.strut_lengths_mm, dtype=float)
        check = None
        if frame.corrected_separation_mm is not None:
            check = check_mounting(
                geometry, struts, d, m, side=side, reference=ref,
                goal=neutral_pose(frame.corrected_separation_mm),
                tolerance_mm=entry.mismatch_tolerance_mm,
                tolerance_deg=entry.mismatch_tolerance_deg,
            )  # fmt: skip
            actual = check.actual_start
        else:
            guess = _struts_guess(geometry, struts)
            fk = forward_kinematics(geometry, struts, guess.position_mm, guess.rotation)
            if not fk.all_converged:
                raise DerivationError(
                    "clinical.frame.strut_lengths_mm",
                    "the mounted strut lengths give no frame pose: forward kinematics did not "
                    f"converge (residual {float(fk.residual_mm[0]):.3g} mm)",
                    list(frame.strut_lengths_mm),
                )
            actual = fk.pose(0)
        start, goal = poses_from_deformity(d, m, side=side, reference=ref, start=actual)
        return Derivation(start, goal, "struts", check)
    except DerivationError:
        raise
    except PlanningError as err:
        field = "clinical.frame.strut_lengths_mm" if frame.strut_lengths_mm else "clinical"
        raise DerivationError(field, str(err), None) from None
