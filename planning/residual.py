"""Residual correction at a follow-up: the frame's actual pose, the mounting error, the new goal.

A hexapod fixator's first prescription assumes the fragment sits on the moving ring
as measured at mounting. It rarely does exactly (mounting and radiographic
measurement errors): after the first schedule a residual deformity is common. At a
follow-up the clinician reads the six struts and measures the fragment on new
radiographs; this module turns that into the corrected goal and the problem to
re-plan, and continues the prescription's day numbering.

Model
-----
Frames as in :mod:`planning.robot`: base frame on the reference ring, platform
frame on the moving ring. Poses are ``base_T_x`` (position mm, rotation).

* ``P = FK(readings)``: the moving ring's actual pose, forward kinematics (Newton,
  :func:`planning.robot.forward_kinematics`) of the strut readings in the *ring*
  geometry (platform joints in the platform frame).
* ``A``: the fragment's actual pose, measured on the radiographs, in the case's pose
  terms (the reference point and axes the case's start and goal describe).
* ``M = P^-1 A``: the mounting, the fragment relative to the moving ring. The first
  plan assumed the nominal ``M0`` (identity for a case without a follow-up: the
  platform frame *is* the fragment frame there); ``M != M0`` is the mounting error.
* The corrected ring goal is ``P_goal = A_goal M^-1`` (``A_goal`` the case's fragment
  goal): with the ring at ``P_goal`` the fragment is at ``A_goal``.

Re-planning is done in the fragment's own terms, which is the same motion of the
struts: the platform joints are re-expressed in the fragment frame
(:func:`geometry_with_mounting`, ``p_i' = M^-1 p_i``), so a fragment pose ``A`` gives
the strut lengths of the ring pose ``A M^-1``. The problem's start is ``A``, its
goal ``A_goal``; the ring's poses are ``P`` and ``P_goal``. Planning the fragment
(rather than the ring) keeps every scene part where it belongs: the fragment
cylinder, the reference point against the keep-out spheres and the workspace, and
the docking contact with the bone are the fragment's, so the corrected goal docks
exactly as the case's goal does. The moving ring's own collision model (a torus
centred on the platform origin) cannot follow the offset yet: a mounting other than
the identity with rings modelled is refused (:func:`geometry_with_mounting`).

Day numbering
-------------
The follow-up is on day ``d`` of the old prescription (after that day's sessions;
0 = as mounted). :func:`continue_prescription` keeps the old rows up to day ``d`` as
history and numbers the new prescription's day ``k`` as day ``d + k``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planning.errors import InvalidInputError
from planning.pose import Pose, rotation_angle_rad
from planning.robot import (
    HexapodGeometry,
    forward_kinematics,
    inverse_kinematics,
    limit_violations,
    rod_lengths_mm,
)
from planning.units import FloatArray, deg_from_rad

FK_ACCEPT_RESIDUAL_MM = 1e-6
"""Forward kinematics of the readings is accepted when every strut length is met to this."""
IDENTITY_TOLERANCE_MM = 1e-9
"""A mounting within this (mm, and rad) of the identity is the identity."""


class FollowUpInputError(InvalidInputError):
    """A follow-up input is refused; names the field, the value and the limit.

    Attributes
    ----------
    field : str
        E.g. ``"strut_readings_mm[3]"`` (0-based, like every array index in JSON).
    value, limit : object
        The offending value and the limit it breaks (``None`` when there is none).
    """

    def __init__(self, field: str, message: str, value: object = None, limit: object = None):
        super().__init__(f"{field}: {message}")
        self.field, self.message, self.value, self.limit = field, message, value, limit


# --------------------------------------------------------------------------------------
# pose algebra
# --------------------------------------------------------------------------------------


def compose(a: Pose, b: Pose) -> Pose:
    """``a b``: the pose ``b`` (given in ``a``'s frame) in ``a``'s parent frame."""
    return Pose(a.position_mm + a.rotation @ b.position_mm, a.rotation @ b.rotation)


def inverse(a: Pose) -> Pose:
    """``a^-1``."""
    rt = a.rotation.T
    return Pose(-(rt @ a.position_mm), rt)


def relative(a: Pose, b: Pose) -> Pose:
    """``a^-1 b``: ``b`` in ``a``'s frame."""
    return compose(inverse(a), b)


def pose_error(a: Pose, b: Pose) -> tuple[float, float]:
    """Translation (mm) and rotation (deg) between two poses."""
    mm = float(np.linalg.norm(a.position_mm - b.position_mm))
    deg = float(deg_from_rad(rotation_angle_rad(a.rotation, b.rotation)))
    return mm, deg


def is_identity(m: Pose, tol: float = IDENTITY_TOLERANCE_MM) -> bool:
    """``m`` is the identity to ``tol`` (mm for the translation, rad for the rotation)."""
    return bool(
        np.linalg.norm(m.position_mm) <= tol
        and float(rotation_angle_rad(np.eye(3), m.rotation)) <= tol
    )


# --------------------------------------------------------------------------------------
# the geometry in the fragment frame
# --------------------------------------------------------------------------------------


def geometry_with_mounting(geometry: HexapodGeometry, platform_T_fragment: Pose) -> HexapodGeometry:
    """The hexapod with its platform joints expressed in the fragment frame.

    Parameters
    ----------
    geometry : HexapodGeometry
        The ring geometry: platform joints ``p_i`` and neutral axes ``c_i`` in the
        platform (moving ring) frame.
    platform_T_fragment : Pose
        The mounting ``M``: the fragment frame in the platform frame.

    Returns
    -------
    HexapodGeometry
        Platform joints ``M^-1 p_i`` and neutral axes ``R_M^T c_i``: for any fragment
        pose ``A`` its rod lengths and hinge angles are those of the ring at ``A M^-1``.
        The identity returns ``geometry`` itself.

    Raises
    ------
    InvalidInputError
        Rings in the collision model (``ring_tube_radius_mm > 0``) with a mounting
        other than the identity: the moving ring's torus is centred on the platform
        origin and cannot be offset.
    """
    if is_identity(platform_T_fragment):
        return geometry
    if geometry.rings_modelled:
        raise InvalidInputError(
            "a mounting correction cannot be applied with the rings in the collision model "
            f"(ring_tube_radius_mm = {geometry.ring_tube_radius_mm:g} > 0): the moving ring's "
            "torus is centred on the platform origin; set ring_tube_radius_mm to 0"
        )
    inv = inverse(platform_T_fragment)
    joints = geometry.platform_joints_mm @ inv.rotation.T + inv.position_mm[None, :]
    axes = geometry.platform_neutral_axes @ inv.rotation.T
    # every other field (limits, rings, strut sizes) carries over unchanged
    return dataclasses.replace(geometry, platform_joints_mm=joints, platform_neutral_axes=axes)


# --------------------------------------------------------------------------------------
# the frame's pose from the readings
# --------------------------------------------------------------------------------------


def check_readings(geometry: HexapodGeometry, readings_mm: ArrayLike) -> FloatArray:
    """Six finite strut readings within the strut range, as a ``(6,)`` array (mm).

    Raises
    ------
    FollowUpInputError
        Naming ``strut_readings_mm[i]``, the value and the range limit.
    """
    arr = np.asarray(readings_mm, dtype=float)
    if arr.shape != (6,):
        raise FollowUpInputError(
            "strut_readings_mm", f"six readings are needed, got shape {arr.shape}", None, 6
        )
    lo, hi = geometry.rod_length_min_mm, geometry.rod_length_max_mm
    for i, x in enumerate(arr):
        if not np.isfinite(x):
            raise FollowUpInputError(
                f"strut_readings_mm[{i}]", f"strut {i + 1} reading must be finite", str(x), None
            )
        if x < lo:
            raise FollowUpInputError(
                f"strut_readings_mm[{i}]",
                f"strut {i + 1} reading {x:g} mm is below the strut's {lo:g} mm minimum",
                float(x),
                lo,
            )
        if x > hi:
            raise FollowUpInputError(
                f"strut_readings_mm[{i}]",
                f"strut {i + 1} reading {x:g} mm exceeds the strut's {hi:g} mm maximum",
                float(x),
                hi,
            )
    return arr


def pose_from_readings(
    geometry: HexapodGeometry, readings_mm: ArrayLike, guesses: Iterable[Pose]
) -> Pose:
    """The pose the strut readings put the platform at (forward kinematics, Newton).

    Newton is started from each guess in turn (e.g. the pose the prescription
    expected that day, then the case's start and goal); the first converged pose
    within the robot's limits is returned. A hexapod has several assembly modes: the
    guesses pick the one the frame is in.

    Parameters
    ----------
    geometry : HexapodGeometry
        Platform joints in the frame whose pose is wanted (the ring geometry for the
        ring's pose ``P``; :func:`geometry_with_mounting` for the fragment's).
    readings_mm : (6,) float
        Strut lengths, joint centre to joint centre, mm.
    guesses : iterable of Pose

    Raises
    ------
    FollowUpInputError
        A reading out of range, or no guess converges to a pose whose hinges are in
        range (``strut_readings_mm``: the readings have no forward-kinematics solution
        near the frame's expected pose).
    """
    q = check_readings(geometry, readings_mm)
    starts = list(guesses)
    if not starts:
        raise InvalidInputError("pose_from_readings needs at least one initial guess")
    best_residual = float("inf")
    hinge_message = ""
    for guess in starts:
        fk = forward_kinematics(geometry, q, guess.position_mm, guess.rotation)
        res = float(fk.residual_mm[0])
        best_residual = min(best_residual, res)
        if not res <= FK_ACCEPT_RESIDUAL_MM:
            continue
        pose = fk.pose(0)
        ik = inverse_kinematics(geometry, pose.position_mm, pose.rotation)
        bad = limit_violations(
            geometry, ik.rod_lengths_mm[0], ik.base_hinge_rad[0], ik.platform_hinge_rad[0]
        )
        if not bad:
            return pose
        hinge_message = bad[0].message("the pose these readings give")
    why = (
        hinge_message
        if hinge_message
        else f"Newton did not converge from {len(starts)} start pose(s) (best residual "
        f"{best_residual:.3g} mm, accepted at {FK_ACCEPT_RESIDUAL_MM:g} mm)"
    )
    raise FollowUpInputError(
        "strut_readings_mm",
        f"the readings give no reachable frame pose near the expected one: {why}",
        [float(x) for x in q],
        FK_ACCEPT_RESIDUAL_MM,
    )


# --------------------------------------------------------------------------------------
# the correction
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ResidualCorrection:
    """What a follow-up's readings and radiographs say, and the corrected goal.

    Attributes
    ----------
    readings_mm : (6,) float
        The strut readings entered.
    platform_pose : Pose
        ``P = FK(readings)``, the moving ring in the base frame.
    measured_fragment : Pose
        ``A``, the fragment measured on the radiographs (base frame).
    predicted_fragment : Pose
        Where the previous mounting ``M0`` put the fragment: ``P M0``.
    previous_mounting, mounting : Pose
        ``M0`` and ``M = P^-1 A`` (fragment in the platform frame).
    fragment_goal : Pose
        ``A_goal``, the case's goal (unchanged).
    platform_goal : Pose
        ``P_goal = A_goal M^-1``.
    geometry : HexapodGeometry
        The ring geometry in the fragment frame (:func:`geometry_with_mounting`): plan
        from ``measured_fragment`` to ``fragment_goal`` with it.
    goal_readings_mm : (6,) float
        Strut lengths at the corrected goal (unrounded).
    uncorrected_goal_error_mm, uncorrected_goal_error_deg : float
        Where finishing the old plan would leave the fragment: ``P_goal_old M`` against
        ``A_goal`` with ``P_goal_old = A_goal M0^-1``.
    """

    readings_mm: FloatArray
    platform_pose: Pose
    measured_fragment: Pose
    predicted_fragment: Pose
    previous_mounting: Pose
    mounting: Pose
    fragment_goal: Pose
    platform_goal: Pose
    geometry: HexapodGeometry
    goal_readings_mm: FloatArray
    uncorrected_goal_error_mm: float
    uncorrected_goal_error_deg: float

    @property
    def residual_mm(self) -> float:
        """Measured against predicted fragment position, mm."""
        return pose_error(self.measured_fragment, self.predicted_fragment)[0]

    @property
    def residual_deg(self) -> float:
        """Measured against predicted fragment rotation, deg."""
        return pose_error(self.measured_fragment, self.predicted_fragment)[1]


def residual_correction(
    ring_geometry: HexapodGeometry,
    readings_mm: ArrayLike,
    measured_fragment: Pose,
    fragment_goal: Pose,
    previous_mounting: Pose | None = None,
    guesses: Sequence[Pose] = (),
) -> ResidualCorrection:
    """The corrected goal from a follow-up's strut readings and measured fragment pose.

    Parameters
    ----------
    ring_geometry : HexapodGeometry
        Platform joints in the moving ring's frame (no mounting applied).
    readings_mm : (6,) float
        The six strut readings, mm.
    measured_fragment : Pose
        ``A``: the fragment's pose on the new radiographs, in the case's pose terms.
    fragment_goal : Pose
        ``A_goal``: the case's goal.
    previous_mounting : Pose, optional
        ``M0`` the last plan assumed (identity by default).
    guesses : sequence of Pose
        Fragment poses to start forward kinematics from (the pose the prescription
        expected that day first); the measured pose is always tried too.

    Raises
    ------
    FollowUpInputError
        Readings out of range or without a forward-kinematics solution.
    """
    m0 = previous_mounting if previous_mounting is not None else Pose(np.zeros(3))
    q = check_readings(ring_geometry, readings_mm)
    # guesses are fragment poses; the ring sits at A M0^-1 (the mounting the frame assumes)
    ring_guesses = [compose(g, inverse(m0)) for g in (*guesses, measured_fragment)]
    p = pose_from_readings(ring_geometry, q, ring_guesses)
    m = relative(p, measured_fragment)
    p_goal = compose(fragment_goal, inverse(m))
    geometry = geometry_with_mounting(ring_geometry, m)
    goal_lengths = rod_lengths_mm(ring_geometry, p_goal.position_mm, p_goal.rotation)[0]
    old_end = compose(compose(fragment_goal, inverse(m0)), m)
    err_mm, err_deg = pose_error(old_end, fragment_goal)
    return ResidualCorrection(
        readings_mm=q,
        platform_pose=p,
        measured_fragment=measured_fragment,
        predicted_fragment=compose(p, m0),
        previous_mounting=m0,
        mounting=m,
        fragment_goal=fragment_goal,
        platform_goal=p_goal,
        geometry=geometry,
        goal_readings_mm=np.asarray(goal_lengths, dtype=float),
        uncorrected_goal_error_mm=err_mm,
        uncorrected_goal_error_deg=err_deg,
    )


# --------------------------------------------------------------------------------------
# the prescription, continued
# --------------------------------------------------------------------------------------


def prescription_days(schedule: Mapping[str, Any]) -> int:
    """The last day of a prescription (``total_days`` of a fixator schedule's JSON)."""
    rows = schedule.get("rows") or []
    days = [int(r["day"]) for r in rows]
    return max([int(schedule.get("total_days") or 0), *days])


def readings_on_day(schedule: Mapping[str, Any], day: int) -> FloatArray:
    """The readings a prescription sets by the end of ``day`` (day 0: as mounted), mm.

    ``schedule`` is a fixator prescription's JSON or a continued one
    (:func:`continue_prescription`, days counted from the first mounting): a follow-up of
    a continued prescription is on or after its own follow-up day.

    Raises
    ------
    FollowUpInputError
        ``day`` before the prescription's first day or beyond its last (field ``day``).
    """
    last = prescription_days(schedule)
    first = int(schedule.get("follow_up_day") or 0)
    if not isinstance(day, int) or day < first or day > last:
        raise FollowUpInputError(
            "day",
            f"follow-up day {day} is outside the prescription, which runs from day {first} to "
            f"day {last}",
            day,
            last if isinstance(day, int) and day > last else first,
        )
    rows = [r for r in schedule.get("rows") or [] if int(r["day"]) <= day]
    if not rows:
        raise FollowUpInputError("day", "the prescription has no rows", day, last)
    return np.asarray(rows[-1]["readings_mm"], dtype=float)


def continue_prescription(
    previous: Mapping[str, Any],
    new: Mapping[str, Any],
    follow_up_day: int,
    readings_mm: ArrayLike,
) -> dict[str, Any]:
    """The old prescription up to the follow-up day, then the new one, numbered on.

    Parameters
    ----------
    previous : mapping
        The previous plan's fixator schedule JSON (``rows`` with ``day``, ...), or the
        continued prescription of a previous follow-up (all its rows up to the day become
        history).
    new : mapping
        The re-plan's fixator schedule JSON (its days start at 1 after its day-0 row).
    follow_up_day : int
        Day of the old prescription the follow-up is on (after that day's sessions).
    readings_mm : (6,) float
        The readings entered at the follow-up.

    Returns
    -------
    dict
        ``rows``: the old rows of days ``<= follow_up_day`` (``phase: "history"``), a
        ``phase: "follow-up"`` row with the entered readings on the follow-up day, and
        the new rows after day 0 with ``day`` = follow-up day + their own day
        (``phase: "correction"``, ``prescription_day`` their own number);
        ``first_day``, ``last_day``, ``follow_up_day``, ``total_days`` (the continued
        prescription's last day) and ``correction_days``.
    """
    d = int(follow_up_day)
    history = [
        {**r, "phase": "history", "prescription_day": r.get("prescription_day", r["day"])}
        for r in previous.get("rows") or []
        if int(r["day"]) <= d
    ]
    q = np.asarray(readings_mm, dtype=float)
    follow = {
        "day": d,
        "session": 0,
        "order": "",
        "readings_mm": np.round(q, 4).tolist(),
        "phase": "follow-up",
        "prescription_day": 0,
        "held": True,
    }
    correction = [
        {**r, "day": d + int(r["day"]), "phase": "correction", "prescription_day": r["day"]}
        for r in new.get("rows") or []
        if int(r["day"]) > 0
    ]
    new_days = int(new.get("total_days") or 0)
    return {
        "follow_up_day": d,
        "first_day": d + 1,
        "last_day": d + new_days,
        "total_days": d + new_days,
        "correction_days": new_days,
        "rows": [*history, follow, *correction],
    }
