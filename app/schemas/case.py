"""The one JSON shape of a planning case, shared by the CLI and the REST API.

Units at this edge: millimetres and degrees. Euler angles are intrinsic Z-Y-X
(``planning.units.EULER_CONVENTION``): ``[about Z, about Y', about X'']``.
A case may state ``euler_convention``; anything but ``"ZYX"`` is rejected
rather than silently reinterpreted.

Validation happens in two layers, both reported as :class:`FieldProblem`
(field path, value, limit, message):

0. the document (:mod:`app.schemas.limits`): bytes, UTF-8, nesting depth,
   number length, duplicate keys, no NaN/Infinity;
1. shape and ranges (pydantic, strict types: ``true`` is not 1 mm and ``"7.5"``
   is not a number): finite numbers, positive radii, min < max, bounded list
   sizes, unknown fields rejected;
2. reachability: the start and the goal must be *valid states* of the planner
   (:class:`planning.validity.StateValidator` on the case's scene: workspace,
   keep-out spheres for the point and the solid fragment, the proximal bone,
   rods, twelve hinges, rod-rod gaps) and away from a singularity (Jacobian
   condition number at most :data:`CONDITION_NUMBER_SINGULAR`). ``hexaplan
   kinematics``, ``hexaplan plan`` and ``POST /cases`` all call
   :func:`validate_case`, so they give the same verdict. The case's problem is
   built as the planner builds it (:func:`app.services.cases.problem_from_case`):
   with a bone cylinder it docks, so its start and goal may touch the bone.

Margins: every margin is a uniform offset of the solid (rounded edges). A
sphere's ``safety_margin_mm`` grows its radius; the bone's and the fragment's
``safety_distance_mm`` grow the cylinder by that much in every direction, end
faces included. The bone's margin tapers to 0 near the start and the goal (a
reduction starts and ends in contact, :func:`planning.scene.tapered_margin_mm`);
the fragment's does not.

Clinical entry: ``clinical`` (:mod:`app.schemas.clinical`) gives the case in the
frame software's terms; ``start``, ``goal`` and ``workspace`` may then be omitted and
are derived from it (a given one must agree). The dumped case holds both, and
validates again to itself.
"""

from __future__ import annotations

import datetime
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from app.schemas.clinical import MIN_SIZE_MM, ClinicalEntry, DerivationError, derive
from app.schemas.limits import UntrustedInputError, load_json_bytes, read_bounded
from planning.errors import PlanningError
from planning.mesh import MESH_FORMATS, MeshError, TriangleMesh, pose_flag
from planning.pose import Pose, euler_deg_from_matrix, rotation_angle_rad
from planning.robot import (
    DEFAULT_BASE_JOINT_ANGLES_DEG,
    DEFAULT_BASE_RADIUS_MM,
    DEFAULT_PLATFORM_JOINT_ANGLES_DEG,
    DEFAULT_PLATFORM_RADIUS_MM,
    HINGE_ANGLE_MAX_DEG,
    ROD_LENGTH_MAX_MM,
    ROD_LENGTH_MIN_MM,
    HexapodGeometry,
    PoseReport,
    StrutSize,
    pose_report,
)
from planning.treatment import MAX_STRUCTURES, StructureAtRisk, Treatment
from planning.validity import StateCheck, StateValidator

MAX_OBSTACLES = 200
START_DATE_MIN = datetime.date(1900, 1, 1)
"""Earliest ``start_date`` of a fixator case."""
START_DATE_MAX = datetime.date(2199, 12, 31)
"""Latest ``start_date``: every day of the longest prescription (36 500 days) has a date."""
CONDITION_NUMBER_SINGULAR = 1.0e6
"""A start or goal pose whose Jacobian condition number exceeds this (or is not
finite) is singular and rejected; it equals the largest ``condition_number_max``
a plan accepts (:class:`app.schemas.options.PlanOptions`), so no plan could certify it."""
COORD_LIMIT_MM = 1.0e4  # |coordinate| bound: a case is a few hundred mm across

Finite = Annotated[float, Field(allow_inf_nan=False)]
Coord = Annotated[float, Field(allow_inf_nan=False, ge=-COORD_LIMIT_MM, le=COORD_LIMIT_MM)]
PositiveMm = Annotated[float, Field(allow_inf_nan=False, ge=MIN_SIZE_MM, le=COORD_LIMIT_MM)]
NonNegMm = Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=COORD_LIMIT_MM)]
Vec3 = Annotated[list[Coord], Field(min_length=3, max_length=3)]
Angle = Annotated[float, Field(allow_inf_nan=False, ge=-360.0, le=360.0)]
Euler3 = Annotated[list[Angle], Field(min_length=3, max_length=3)]
MeshId = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$")]
MeshFile = Annotated[str, Field(min_length=1, max_length=255)]
POSE_FLAG_MM = 100.0
MeshSource = Callable[[str, str, str], TriangleMesh]
"""``source(field, kind, ref) -> mesh``: ``kind`` is ``"mesh_id"`` or ``"mesh_file"``;
raises :class:`planning.mesh.MeshError` (or ``LookupError`` for an unknown id)."""


def _above_min(v: float, info: ValidationInfo) -> float:
    """A ``*max*`` field validated against its ``*min*`` twin (declared before it)."""
    assert info.field_name is not None
    lo_name = info.field_name.replace("max", "min")
    lo = info.data.get(lo_name)
    if lo is not None and not v - lo >= MIN_SIZE_MM:
        raise ValueError(
            f"{info.field_name} {v} must be above {lo_name} {lo} (by at least {MIN_SIZE_MM:g} mm)"
        )
    return v


class _Strict(BaseModel):
    # strict: a JSON true is not 1 mm and "7.5" is not a number (ints are accepted as floats)
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class PoseSpec(_Strict):
    """A fragment pose: position of the reference point (mm) and Euler angles (deg, ZYX)."""

    position_mm: Vec3
    euler_deg: Euler3 = Field(
        description="intrinsic Z-Y-X Euler angles in degrees: [about Z, about Y', about X'']"
    )

    @field_validator("euler_deg")
    @classmethod
    def _away_from_gimbal_lock(cls, v: list[float]) -> list[float]:
        # |Y'| = 90 deg is the Z-Y-X singularity: the angles no longer name one rotation uniquely.
        if abs(abs(v[1]) - 90.0) < 1e-6 or abs(abs(v[1]) - 270.0) < 1e-6:
            raise ValueError(
                f"euler_deg[1] = {v[1]} deg is at the Z-Y-X gimbal lock (+-90 deg); "
                "give the rotation with Y' strictly between -90 and 90 deg"
            )
        return v

    def to_pose(self) -> Pose:
        return Pose.from_euler_deg(self.position_mm, self.euler_deg)


class SphereObstacle(_Strict):
    """Keep-out sphere around soft tissue, a nerve or a vessel."""

    name: str = Field(default="", max_length=80)
    center_mm: Vec3
    radius_mm: PositiveMm
    safety_margin_mm: NonNegMm = 0.0

    @property
    def effective_radius_mm(self) -> float:
        """Radius plus safety margin: the paper's a_safe."""
        return self.radius_mm + self.safety_margin_mm


class BoneCylinder(_Strict):
    """Proximal bone as a cylinder along the base z axis (paper eq. 1).

    Every margin is a uniform offset of the solid (rounded edges): the safety
    distance grows the side and both end faces alike.
    """

    center_xy_mm: Annotated[list[Coord], Field(min_length=2, max_length=2)]
    radius_mm: PositiveMm = Field(description="true bone radius, mm (without the safety distance)")
    z_min_mm: Coord
    z_max_mm: Coord
    safety_distance_mm: NonNegMm = Field(
        default=0.0,
        description="uniform offset of the bone solid, mm (rounded edges; end faces grow as "
        "much as the side); it tapers to 0 near the start and goal, where a reduction "
        "touches the bone, and holds in full everywhere else",
    )
    mesh_id: MeshId | None = Field(
        default=None,
        description="an uploaded mesh (POST /api/v1/meshes) that IS the bone in every "
        "collision check: coordinates in mm, base frame; the cylinder then only declares "
        f"where the bone is (a mesh centroid over {POSE_FLAG_MM:g} mm from its centre is "
        "flagged)",
    )
    mesh_file: MeshFile | None = Field(
        default=None,
        description="CLI: an STL/PLY/OBJ file (mm, base frame), relative to the case file; "
        "same meaning as mesh_id",
    )
    _mesh: TriangleMesh | None = PrivateAttr(default=None)

    _z_range = field_validator("z_max_mm")(_above_min)


class Workspace(_Strict):
    """Axis-aligned box (base frame) the fragment reference point must stay in."""

    low_mm: Vec3
    high_mm: Vec3

    @field_validator("high_mm")
    @classmethod
    def _ordered(cls, v: list[float], info: ValidationInfo) -> list[float]:
        low = info.data.get("low_mm")
        for axis, lo, hi in zip("xyz", low or [], v, strict=False):
            if not lo < hi:
                raise ValueError(f"high_mm {axis} = {hi} must be above low_mm {axis} = {lo}")
        return v


class FragmentSpec(_Strict):
    """Distal fragment as a cylinder fixed to the platform (solid collision model).

    Every margin is a uniform offset of the solid (rounded edges).
    """

    radius_mm: PositiveMm = 12.0
    length_mm: PositiveMm = 60.0
    safety_distance_mm: NonNegMm = Field(
        default=0.0,
        description="uniform offset of the fragment solid, mm (rounded edges), held against "
        "every obstacle: spheres, rods, rings and the bone (not tapered at the start and "
        "goal, so a docking case needs 0 here and its margin on the bone)",
    )
    mesh_id: MeshId | None = Field(
        default=None,
        description="an uploaded mesh (POST /api/v1/meshes) that IS the fragment in every "
        "collision check: coordinates in mm, platform frame (the reference point, the "
        "fracture end, at the origin); radius_mm and length_mm are then ignored (a mesh "
        f"centroid over {POSE_FLAG_MM:g} mm from the reference point is flagged)",
    )
    mesh_file: MeshFile | None = Field(
        default=None,
        description="CLI: an STL/PLY/OBJ file (mm, platform frame), relative to the case "
        "file; same meaning as mesh_id",
    )
    _mesh: TriangleMesh | None = PrivateAttr(default=None)


Label = Annotated[str, Field(max_length=40)]


class StrutSizeSpec(_Strict):
    """One strut size of the frame (e.g. Taylor-frame "short"): length range, scale, colour."""

    name: Annotated[str, Field(min_length=1, max_length=40)]
    length_min_mm: PositiveMm = Field(description="shortest length, joint centre to centre, mm")
    length_max_mm: PositiveMm = Field(description="longest length, joint centre to centre, mm")
    graduation_mm: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=5.0)] | None = Field(
        default=None,
        description="scale step of this size, mm (readings are multiples of it); "
        "null: the plan's graduation_mm",
    )
    colour: Label = ""

    _range = field_validator("length_max_mm")(_above_min)

    def to_size(self) -> StrutSize:
        return StrutSize(
            self.name, self.length_min_mm, self.length_max_mm, self.graduation_mm, self.colour
        )


class StructureAtRiskSpec(_Strict):
    """A nerve or vessel whose travel per day is limited (``planning.treatment``).

    ``location = "fragment"``: ``point_mm`` is fixed to the moving fragment, in the
    fragment (platform) frame. ``"soft_tissue"``: ``point_mm`` is in the base frame at
    the start pose and follows the fragment's motion by the fraction ``weight``
    (0: stays with the reference fragment, 1: moves with the moving fragment).
    """

    name: Annotated[str, Field(min_length=1, max_length=80)]
    location: Literal["fragment", "soft_tissue"] = "fragment"
    point_mm: Vec3
    weight: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=1.0)] | None = Field(
        default=None,
        description="attachment to the moving fragment in [0, 1]: soft tissue only "
        "(default 0.5); a fragment point moves with it (1)",
    )
    rate_mm_per_day: Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=10.0)] = Field(
        description="largest travel of the point in a day, mm/day (measured like the "
        "fragment's rate: over every checked single-strut state of the day)"
    )

    @field_validator("weight")
    @classmethod
    def _weight(cls, v: float | None, info: ValidationInfo) -> float | None:
        if v is not None and info.data.get("location") == "fragment" and v != 1.0:
            raise ValueError(f"a point on the fragment moves with it: weight is 1, got {v}")
        return v

    def to_structure(self) -> StructureAtRisk:
        w = 1.0 if self.location == "fragment" else (0.5 if self.weight is None else self.weight)
        return StructureAtRisk(
            self.name, np.asarray(self.point_mm, float), self.rate_mm_per_day, self.location, w
        )


class RobotSpec(_Strict):
    """Hexapod geometry: joints on two rings, rod and hinge limits."""

    base_radius_mm: PositiveMm = DEFAULT_BASE_RADIUS_MM
    platform_radius_mm: PositiveMm = DEFAULT_PLATFORM_RADIUS_MM
    base_joint_angles_deg: Annotated[list[Angle], Field(min_length=6, max_length=6)] = Field(
        default_factory=lambda: list(DEFAULT_BASE_JOINT_ANGLES_DEG)
    )
    platform_joint_angles_deg: Annotated[list[Angle], Field(min_length=6, max_length=6)] = Field(
        default_factory=lambda: list(DEFAULT_PLATFORM_JOINT_ANGLES_DEG)
    )
    rod_length_min_mm: PositiveMm = ROD_LENGTH_MIN_MM
    rod_length_max_mm: PositiveMm = ROD_LENGTH_MAX_MM
    hinge_angle_max_deg: Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=90.0)] = (
        HINGE_ANGLE_MAX_DEG
    )
    rod_diameter_mm: NonNegMm = 20.0
    ring_tube_radius_mm: NonNegMm = Field(
        default=0.0,
        description="half the cross-section of the base and moving rings, mm: each ring is a "
        "torus of this tube radius around the circle through its joints (base_radius_mm, "
        "platform_radius_mm); 0 (default) leaves the rings out of the collision model",
    )

    strut_sizes: Annotated[list[StrutSizeSpec], Field(max_length=12)] = Field(
        default_factory=list,
        description="strut sizes of a frame (empty: one size, rod_length_min_mm..max_mm); "
        "a fixator prescription that takes a strut out of its size flags a swap",
    )
    strut_start_sizes: (
        Annotated[
            list[Annotated[str, Field(max_length=40)] | None], Field(min_length=6, max_length=6)
        ]
        | None
    ) = Field(
        default=None,
        description="size name each strut 1..6 is mounted in (null entries, or no list: the "
        "smallest size holding the strut's start and goal lengths, else its start length)",
    )

    @field_validator("strut_sizes")
    @classmethod
    def _distinct_sizes(cls, v: list[StrutSizeSpec]) -> list[StrutSizeSpec]:
        names = [sz.name for sz in v]
        if len(set(names)) != len(names):
            raise ValueError(f"strut size names must be distinct, got {names}")
        return v

    @field_validator("strut_start_sizes")
    @classmethod
    def _known_sizes(
        cls, v: list[str | None] | None, info: ValidationInfo
    ) -> list[str | None] | None:
        if v is None:
            return v
        names = [sz.name for sz in info.data.get("strut_sizes") or []]
        for i, name in enumerate(v):
            if name is not None and name not in names:
                raise ValueError(
                    f"strut {i + 1} start size {name!r} is not one of the strut sizes {names}"
                )
        return v

    _lengths = field_validator("rod_length_max_mm")(_above_min)

    def to_geometry(self) -> HexapodGeometry:
        return HexapodGeometry.from_rings(
            base_radius_mm=self.base_radius_mm,
            platform_radius_mm=self.platform_radius_mm,
            base_joint_angles_deg=self.base_joint_angles_deg,
            platform_joint_angles_deg=self.platform_joint_angles_deg,
            rod_length_min_mm=self.rod_length_min_mm,
            rod_length_max_mm=self.rod_length_max_mm,
            hinge_max_deg=self.hinge_angle_max_deg,
            rod_diameter_mm=self.rod_diameter_mm,
            ring_tube_radius_mm=self.ring_tube_radius_mm,
        )

    def declared_start_sizes(self) -> tuple[int | None, ...] | None:
        """Indices into ``strut_sizes`` of the declared start sizes (``None``: choose)."""
        if self.strut_start_sizes is None:
            return None
        names = [sz.name for sz in self.strut_sizes]
        return tuple(None if n is None else names.index(n) for n in self.strut_start_sizes)


class FollowUpRecord(_Strict):
    """A follow-up this case version was made from (residual correction, ``planning.residual``).

    The clinician's inputs (``day``, ``strut_readings_mm``, ``measured_pose`` = the case's
    ``start``) and what was derived from them: the mounting ``M = P^-1 A`` (the fragment
    in the moving ring's frame), the ring's actual pose ``P = FK(readings)`` and its
    corrected goal ``P_goal = A_goal M^-1``. With a follow-up the case's poses stay the
    fragment's and the robot's platform joints are taken in the fragment frame
    (``planning.residual.geometry_with_mounting``), so the struts move the ring from ``P``
    to ``P_goal``.
    """

    previous_plan_id: str = Field(min_length=1, max_length=64)
    previous_case_version: Annotated[int, Field(ge=1, le=10**9)]
    day: Annotated[int, Field(ge=0, le=36500)] = Field(
        description="treatment day of the follow-up, counted from the first mounting (after "
        "that day's sessions; 0 = as mounted)"
    )
    strut_readings_mm: Annotated[list[PositiveMm], Field(min_length=6, max_length=6)]
    expected_readings_mm: Annotated[list[PositiveMm], Field(min_length=6, max_length=6)] = Field(
        description="the readings the previous prescription set by that day"
    )
    measured_pose: PoseSpec = Field(description="the fragment on the follow-up radiographs")
    predicted_pose: PoseSpec = Field(
        description="where the previous mounting put the fragment with these readings"
    )
    mounting: PoseSpec = Field(
        description="the fragment's pose in the moving ring's frame (M = P^-1 A)"
    )
    previous_mounting: PoseSpec = Field(description="the mounting the previous plan assumed")
    platform_pose: PoseSpec = Field(description="the moving ring now, P = FK(readings)")
    platform_goal: PoseSpec = Field(description="the moving ring's corrected goal A_goal M^-1")


class CaseSpec(_Strict):
    """A planning case: where the distal fragment is, where it must go, what to avoid."""

    name: str = Field(default="case", min_length=1, max_length=120)
    description: str = Field(default="", max_length=2000)
    euler_convention: Literal["ZYX"] = Field(
        default="ZYX",
        description="intrinsic Z-Y-X, scipy Rotation.from_euler spelling; the only one accepted",
    )
    start: PoseSpec = Field(
        description="distal fragment pose now (the start); derived when `clinical` is given"
    )
    goal: PoseSpec = Field(
        description="target pose: reduced onto the proximal fragment; derived when "
        "`clinical` is given"
    )
    obstacles: Annotated[list[SphereObstacle], Field(max_length=MAX_OBSTACLES)] = Field(
        default_factory=list
    )
    bone_cylinder: BoneCylinder | None = None
    workspace: Workspace
    goal_tolerance_mm: Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=50.0)] = 1.0
    fragment: FragmentSpec | None = None
    robot: RobotSpec = Field(default_factory=RobotSpec)
    follow_up: FollowUpRecord | None = Field(
        default=None,
        description="set on a case version made by a follow-up (POST /plans/{id}/follow-ups): "
        "its inputs and the mounting correction the robot geometry then carries",
    )
    structures_at_risk: Annotated[list[StructureAtRiskSpec], Field(max_length=MAX_STRUCTURES)] = (
        Field(
            default_factory=list,
            description="nerves or vessels whose travel per day the fixator prescription "
            "keeps within their rate, alongside the fragment's rate",
        )
    )
    start_date: datetime.date | None = Field(
        default=None,
        description="date of day 0 (the readings as mounted), ISO 8601 (YYYY-MM-DD): the "
        "prescription then dates every day",
    )
    strut_colours: Annotated[list[Label], Field(min_length=6, max_length=6)] | None = Field(
        default=None, description="colour labels of struts 1..6 for the prescription"
    )

    @field_validator("start_date", mode="before")
    @classmethod
    def _iso_date(cls, v: Any) -> Any:
        # strict mode takes no string for a date: read ISO 8601 (YYYY-MM-DD) here
        if isinstance(v, str):
            try:
                return datetime.date.fromisoformat(v)
            except ValueError:
                raise ValueError(f"start_date {v!r} is not an ISO date (YYYY-MM-DD)") from None
        return v

    @field_validator("start_date")
    @classmethod
    def _plausible_date(cls, v: datetime.date | None) -> datetime.date | None:
        # every prescription day must have a date (up to 36 500 days after day 0): a
        # start_date of 9999-12-31 passed and the fixator job then failed with an
        # OverflowError
        if v is not None and not START_DATE_MIN <= v <= START_DATE_MAX:
            raise ValueError(
                f"start_date {v.isoformat()} is outside [{START_DATE_MIN.isoformat()}, "
                f"{START_DATE_MAX.isoformat()}]"
            )
        return v

    @field_validator("structures_at_risk")
    @classmethod
    def _distinct_structures(cls, v: list[StructureAtRiskSpec]) -> list[StructureAtRiskSpec]:
        names = [st.name for st in v]
        if len(set(names)) != len(names):
            raise ValueError(f"structures at risk need distinct names, got {names}")
        return v

    def treatment(self) -> Treatment:
        """The clinical data of the case for the prescription (:mod:`planning.treatment`)."""
        return Treatment(
            structures_at_risk=tuple(st.to_structure() for st in self.structures_at_risk),
            start_date=self.start_date,
            strut_colours=tuple(self.strut_colours or ()),
        )

    clinical: ClinicalEntry | None = Field(
        default=None,
        description="the case in clinical terms (deformity, mounting and frame parameters, "
        "app/schemas/clinical.py); when given, start, goal and workspace may be omitted and "
        "are derived (the stored case keeps this entry and the derived poses)",
    )

    @model_validator(mode="before")
    @classmethod
    def _derive_from_clinical(cls, data: Any) -> Any:
        # fills start / goal / workspace (and ring radii from the frame) when a clinical
        # entry stands in for them; whatever is wrong is reported by the field validation
        # (a placeholder pose never survives it: _clinical_agrees re-derives and refuses)
        if not isinstance(data, dict) or data.get("clinical") is None:
            return data
        return _with_clinical_derivation(data)

    @field_validator("clinical")
    @classmethod
    def _clinical_agrees(cls, v: ClinicalEntry | None, info: ValidationInfo) -> Any:
        if v is None:
            return v
        robot, start, goal = (info.data.get(k) for k in ("robot", "start", "goal"))
        if robot is None or start is None or goal is None:
            return v  # their own problems are reported
        f = v.frame
        for name, diameter, radius_name in (
            ("proximal_ring_diameter_mm", f.proximal_ring_diameter_mm, "base_radius_mm"),
            ("distal_ring_diameter_mm", f.distal_ring_diameter_mm, "platform_radius_mm"),
        ):
            radius = float(getattr(robot, radius_name))
            if diameter is not None and abs(2.0 * radius - diameter) > 1e-9:
                raise ValueError(
                    f"frame.{name} = {diameter:g} mm disagrees with robot.{radius_name} = "
                    f"{radius:g} mm (joint circle diameter {2.0 * radius:g} mm); leave "
                    f"robot.{radius_name} out to take it from the frame"
                )
        try:
            derived = derive(v, robot.to_geometry())
        except DerivationError as err:
            raise ValueError(str(err)) from None
        checked = [("start", start, derived.start), ("goal", goal, derived.goal)]
        if info.data.get("follow_up") is not None:
            # a follow-up version starts where the radiographs measured the fragment, not
            # where the entry (the deformity at mounting) put it; its goal is the entry's
            checked = checked[1:]
        for name, given, pose in checked:
            entered = given.to_pose()
            dp = float(np.linalg.norm(entered.position_mm - pose.position_mm))
            da = math.degrees(float(rotation_angle_rad(entered.rotation, pose.rotation)))
            if dp > CLINICAL_POSE_AGREEMENT_MM or da > CLINICAL_POSE_AGREEMENT_DEG:
                raise ValueError(
                    f"{name} disagrees with the {name} derived from the clinical entry by "
                    f"{dp:.4g} mm / {da:.4g} deg ({derived.start_from}); omit {name} to "
                    "derive it"
                )
        return v


CLINICAL_POSE_AGREEMENT_MM = 1e-6
CLINICAL_POSE_AGREEMENT_DEG = 1e-6
DERIVED_WORKSPACE_MARGIN_MM = 40.0
"""A case with a clinical entry and no workspace gets the box around its derived start
and goal grown by this much on every side."""
_PLACEHOLDER_POSE = {"position_mm": [0.0, 0.0, 0.0], "euler_deg": [0.0, 0.0, 0.0]}


def _pose_json(pose: Pose) -> dict[str, list[float]]:
    return {
        "position_mm": [float(x) for x in pose.position_mm],
        "euler_deg": [float(x) for x in euler_deg_from_matrix(pose.rotation)],
    }


def _with_clinical_derivation(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with the start, goal, workspace and ring radii a clinical entry gives."""
    out = dict(data)
    derived = None
    try:
        entry = ClinicalEntry.model_validate(out["clinical"], strict=True)
        robot = out.get("robot", {})
        if isinstance(robot, dict):
            robot = dict(robot)
            f = entry.frame
            if f.proximal_ring_diameter_mm is not None and "base_radius_mm" not in robot:
                robot["base_radius_mm"] = f.proximal_ring_diameter_mm / 2.0
            if f.distal_ring_diameter_mm is not None and "platform_radius_mm" not in robot:
                robot["platform_radius_mm"] = f.distal_ring_diameter_mm / 2.0
            out["robot"] = robot
        geometry = RobotSpec.model_validate(robot, strict=True).to_geometry()
        derived = derive(entry, geometry)
    except (ValidationError, ValueError, PlanningError):
        derived = None
    for key in ("start", "goal"):
        if key not in out:
            pose = None if derived is None else getattr(derived, key)
            out[key] = dict(_PLACEHOLDER_POSE) if pose is None else _pose_json(pose)
    if "workspace" not in out and derived is not None:
        ends = np.stack([derived.start.position_mm, derived.goal.position_mm])
        out["workspace"] = {
            "low_mm": [float(x) for x in ends.min(axis=0) - DERIVED_WORKSPACE_MARGIN_MM],
            "high_mm": [float(x) for x in ends.max(axis=0) + DERIVED_WORKSPACE_MARGIN_MM],
        }
    elif "workspace" not in out:
        # no derivation: the clinical entry's (or the robot's) own problem says why; a
        # "workspace: Field required" beside it named a field the clinician never types
        out["workspace"] = {"low_mm": [-1.0, -1.0, -1.0], "high_mm": [1.0, 1.0, 1.0]}
    return out


class FieldProblem(BaseModel):
    """One reason a case is rejected: which field, what value, which limit."""

    field: str
    message: str
    value: Any = None
    limit: Any = None


class CaseValidationError(ValueError):
    """A case failed validation; ``problems`` lists every reason."""

    def __init__(self, problems: list[FieldProblem]):
        self.problems = problems
        super().__init__("; ".join(f"{p.field}: {p.message}" for p in problems))


def _loc(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


_LIMIT_KEYS = ("gt", "ge", "lt", "le", "min_length", "max_length", "expected")


def _problems_from_pydantic(err: ValidationError) -> list[FieldProblem]:
    out = []
    for e in err.errors(include_url=False):
        ctx = e.get("ctx") or {}
        limit = next((ctx[k] for k in _LIMIT_KEYS if k in ctx), None)
        value = e.get("input")
        if isinstance(value, float) and not math.isfinite(value):
            value = str(value)
        if isinstance(value, dict | list) and len(json.dumps(value, default=str)) > 200:
            value = None
        out.append(
            FieldProblem(
                field=_loc(tuple(e["loc"])) or "case",
                message=str(e["msg"]).removeprefix("Value error, "),
                value=value,
                limit=limit if limit is None or isinstance(limit, int | float) else str(limit),
            )
        )
    return out


def _robot_problems(
    report: PoseReport, check: StateCheck, field: str, where: str, rod_diameter_mm: float
) -> list[FieldProblem]:
    """Rods, hinges, rod-rod gaps and the singularity bound at one pose."""
    from planning.collision import ROD_PAIRS

    c = check
    problems: list[FieldProblem] = []
    for v in report.violations:
        sub = "rod_lengths" if v.unit == "mm" else "hinge_angles"
        problems.append(
            FieldProblem(
                field=f"{field}.{sub}[{v.rod}]",
                message=v.message(where),
                value=round(v.value, 3),
                limit=v.limit,
            )
        )
    for (i, j), gap in zip(ROD_PAIRS, c.rod_gap_mm[0], strict=True):
        if gap < 0.0:  # touching is clear (inclusive, like the planner)
            problems.append(
                FieldProblem(
                    field=field,
                    message=f"at {where} rods {i + 1} and {j + 1} touch: capsule gap "
                    f"{gap:.3f} mm with rod diameter {rod_diameter_mm:g} mm",
                    value=round(float(gap), 3),
                    limit=0.0,
                )
            )
    cond = report.condition_number
    if not (math.isfinite(cond) and cond <= CONDITION_NUMBER_SINGULAR):
        problems.append(
            FieldProblem(
                field=field,
                message=f"the robot is singular at {where}: Jacobian condition number "
                f"{cond:.3g} exceeds {CONDITION_NUMBER_SINGULAR:g}",
                value=round(cond, 3) if math.isfinite(cond) else str(cond),
                limit=CONDITION_NUMBER_SINGULAR,
            )
        )
    return problems


def _space_problems(
    case: CaseSpec, validator: StateValidator, check: StateCheck, field: str, spec: PoseSpec
) -> list[FieldProblem]:
    """Workspace, the reference point against the spheres, and every other collision rule of
    the planner at one pose (offset bone, solid fragment, rods and rings)."""
    c = check
    where = "the start pose" if field == "start" else "the goal pose"
    problems: list[FieldProblem] = []
    p = np.asarray(spec.position_mm)
    for axis, lo, hi, x in zip(
        "xyz", case.workspace.low_mm, case.workspace.high_mm, p, strict=True
    ):
        if not lo <= x <= hi:
            problems.append(
                FieldProblem(
                    field=f"{field}.position_mm",
                    message=f"{where} {axis} = {x} mm lies outside the workspace [{lo}, {hi}] mm",
                    value=float(x),
                    limit=[lo, hi],
                )
            )
    for k, ob in enumerate(case.obstacles):
        label = f" ({ob.name})" if ob.name else ""
        d = float(np.linalg.norm(p - np.asarray(ob.center_mm)))
        if c.sphere_clearance_mm[0, k] < 0.0:  # touching is clear (inclusive, like the planner)
            problems.append(
                FieldProblem(
                    field=f"{field}.position_mm",
                    message=(
                        f"{where} is {d:.2f} mm from the centre of obstacle {k}{label}, "
                        f"inside its keep-out radius {ob.effective_radius_mm:g} mm "
                        "(radius + safety margin)"
                    ),
                    value=round(d, 3),
                    limit=ob.effective_radius_mm,
                )
            )
    for message in validator.collision_reasons(c, f" at {where}", point_spheres=False):
        problems.append(
            FieldProblem(
                field=f"{field}.position_mm",
                message=message,
                value=[float(x) for x in p],
                limit=0.0,
            )
        )
    return problems


def _pose_problems(
    case: CaseSpec, validator: StateValidator, field: str, spec: PoseSpec
) -> list[FieldProblem]:
    """Every reason the planner's state validator (and the singularity bound) refuses a pose."""
    where = "the start pose" if field == "start" else "the goal pose"
    geometry = validator.scene.geometry
    pose = spec.to_pose()
    c = validator.check(pose.position_mm, pose.rotation)
    report = pose_report(geometry, pose)
    problems = _robot_problems(report, c, field, where, geometry.rod_diameter_mm)
    problems += _space_problems(case, validator, c, field, spec)
    if not bool(c.valid[0]) and not problems:
        # a condition the validator knows and this mapping does not (yet): its own words
        reasons = validator.reasons(pose, where)
        problems.extend(FieldProblem(field=field, message=m) for m in reasons)
    return problems


def reachability_problems(case: CaseSpec) -> list[FieldProblem]:
    """Why the start or the goal is not a valid state of the planner (empty: both valid).

    The planner's own :class:`~planning.validity.StateValidator` on the case's
    scene decides, so a case accepted here never plans to ``invalid_start``.
    """
    from app.services.cases import geometry_from_case, problem_from_case

    try:
        geometry_from_case(case)
    except PlanningError as err:  # strut sizes: the start length of a strut fits none
        return [
            FieldProblem(
                field="robot.strut_sizes",
                message=str(err),
                limit=[[sz.length_min_mm, sz.length_max_mm] for sz in case.robot.strut_sizes],
            )
        ]
    try:
        validator = StateValidator(problem_from_case(case).scene)
    except PlanningError as err:
        return [FieldProblem(field="case", message=f"the scene cannot be built: {err}")]
    problems: list[FieldProblem] = []
    for field in ("start", "goal"):
        problems += _pose_problems(case, validator, field, getattr(case, field))
    if case.clinical is not None:  # say where a pose the clinician did not type came from
        how = "struts as mounted" if case.clinical.frame.strut_lengths_mm else "radiographs"
        for p in problems:
            if p.field.startswith(("start", "goal")):
                p.message += f" (pose derived from the clinical entry: {how})"
    return problems


def _mesh_parts(case: CaseSpec) -> list[tuple[str, BoneCylinder | FragmentSpec]]:
    parts: list[tuple[str, BoneCylinder | FragmentSpec]] = []
    if case.bone_cylinder is not None:
        parts.append(("bone_cylinder", case.bone_cylinder))
    if case.fragment is not None:
        parts.append(("fragment", case.fragment))
    return parts


def attach_meshes(case: CaseSpec, source: MeshSource | None) -> list[FieldProblem]:
    """Load the meshes a case refers to (``mesh_id`` / ``mesh_file``) into it.

    Returns the problems (empty: every referenced mesh is loaded); a case with no
    mesh reference needs no source.
    """
    problems: list[FieldProblem] = []
    for name, part in _mesh_parts(case):
        refs = [(k, getattr(part, k)) for k in ("mesh_id", "mesh_file") if getattr(part, k)]
        if len(refs) > 1:
            problems.append(
                FieldProblem(
                    field=f"{name}.mesh_id",
                    message=f"{name} gives both mesh_id and mesh_file: give one",
                    value=[r for _, r in refs],
                    limit="one of mesh_id, mesh_file",
                )
            )
            continue
        if not refs:
            continue
        kind, ref = refs[0]
        field = f"{name}.{kind}"
        if source is None:
            where = "the REST API (POST /api/v1/meshes)" if kind == "mesh_id" else "a case file"
            problems.append(
                FieldProblem(
                    field=field,
                    message=f"{field} {ref!r} cannot be resolved here: it is only read from "
                    f"{where}",
                    value=ref,
                )
            )
            continue
        try:
            part._mesh = source(field, kind, ref)
        except MeshError as err:
            problems.append(
                FieldProblem(field=field, message=err.message, value=err.value, limit=err.limit)
            )
        except LookupError:
            problems.append(
                FieldProblem(field=field, message=f"{field}: no mesh {ref!r} is stored", value=ref)
            )
    return problems


def mesh_warnings(case: CaseSpec) -> list[str]:
    """A sentence per loaded mesh whose centroid lies far from its declared position."""
    out: list[str] = []
    bone = case.bone_cylinder
    if bone is not None and bone._mesh is not None:
        centre = [*bone.center_xy_mm, 0.5 * (bone.z_min_mm + bone.z_max_mm)]
        flag = pose_flag(bone._mesh, centre, "bone_cylinder")
        if flag:
            out.append(flag)
    frag = case.fragment
    if frag is not None and frag._mesh is not None:
        flag = pose_flag(frag._mesh, [0.0, 0.0, 0.0], "fragment (platform frame)")
        if flag:
            out.append(flag)
    return out


def file_mesh_source(case_path: str | Path) -> MeshSource:
    """Mesh files named relative to a case file (format from the file's suffix)."""
    from planning.mesh import MAX_MESH_BYTES, load_mesh

    root = Path(case_path).resolve().parent

    def source(field: str, kind: str, ref: str) -> TriangleMesh:
        if kind != "mesh_file":
            raise MeshError(field, f"{field} {ref!r}: a case file names meshes by mesh_file", ref)
        path = root / ref
        suffix = path.suffix.lower().lstrip(".")
        if suffix not in MESH_FORMATS:
            raise MeshError(
                field,
                f"{field} {ref!r}: unsupported mesh format {suffix!r}",
                ref,
                list(MESH_FORMATS),
            )
        try:
            raw = read_bounded(path, MAX_MESH_BYTES, field)
        except FileNotFoundError:
            raise MeshError(field, f"{field}: no such file {str(path)!r}", ref) from None
        except UntrustedInputError as err:
            raise MeshError(field, err.as_dict()["message"], ref, MAX_MESH_BYTES) from None
        return load_mesh(raw, suffix, name=Path(ref).name, field_name=field)

    return source


def validate_case(
    data: Any, reachability: bool = True, meshes: MeshSource | None = None
) -> CaseSpec:
    """Parse and validate a case; raise :class:`CaseValidationError` listing every problem.

    ``reachability=False`` checks shapes and ranges only (a planner then reports an
    unreachable start or goal as its status, with the reason). ``meshes`` resolves
    the case's ``mesh_id`` / ``mesh_file`` references (:func:`attach_meshes`).
    """
    try:
        case = CaseSpec.model_validate(data)
    except ValidationError as err:
        raise CaseValidationError(_problems_from_pydantic(err)) from None
    mesh_problems = attach_meshes(case, meshes)
    if mesh_problems:
        raise CaseValidationError(mesh_problems)
    if not reachability:
        return case
    problems = reachability_problems(case)
    if problems:
        raise CaseValidationError(problems)
    return case


def load_case_bytes(
    raw: bytes, reachability: bool = True, meshes: MeshSource | None = None
) -> CaseSpec:
    """Validate an untrusted case document (limits, then :func:`validate_case`)."""
    try:
        data = load_json_bytes(raw)
    except UntrustedInputError as err:
        raise CaseValidationError([FieldProblem(**err.as_dict())]) from None
    return validate_case(data, reachability, meshes)


def load_case(path: str | Path, reachability: bool = True) -> CaseSpec:
    """Read a case JSON file with the limits of :mod:`app.schemas.limits` and validate it.

    Raises
    ------
    FileNotFoundError
        No such file.
    CaseValidationError
        Anything else: not a regular file, too large, not UTF-8, too deep, a
        number too long, not valid JSON, or any schema or reachability problem.
    """
    try:
        raw = read_bounded(path)
    except UntrustedInputError as err:
        raise CaseValidationError([FieldProblem(**err.as_dict())]) from None
    return load_case_bytes(raw, reachability, file_mesh_source(path))
