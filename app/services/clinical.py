"""Plan results in clinical terms: the ``clinical`` and ``deformity_track`` blocks.

For a case with a clinical entry (:mod:`app.schemas.clinical`) the plan JSON gets two
more keys (no existing key changes):

``clinical``
    the entry as signed numbers and as labels, the true angulation and its plane, how
    the start was made (``start_from``: ``struts`` or ``radiographs``), the derived
    poses, and ``mounting_check``: the struts as mounted (forward kinematics) against
    the radiographs, with ``within_tolerance`` and a message; ``null`` when only one of
    the two was entered.
``deformity_track``
    the deformity remaining (moving fragment relative to the reference, about the
    origin, :mod:`planning.deformity` signs) per fixator day (the readings after the
    day's last session, through forward kinematics: what the frame really does), per
    robot time step (the forward kinematics of the fitted rods), or per path waypoint
    when no usable schedule was made. Columnar arrays, 4 decimals.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.schemas.case import CaseSpec
from app.schemas.clinical import derive
from planning.deformity import LABELS, DeformityParameters, MountingCheck, deformity_arrays
from planning.errors import PlanningError
from planning.pose import Pose, euler_deg_from_matrix, matrix_from_euler_deg
from planning.robot import forward_kinematics_path

TRACK_KEYS = (
    "ap_angulation_deg",
    "ap_translation_mm",
    "lateral_angulation_deg",
    "lateral_translation_mm",
    "axial_rotation_deg",
    "axial_translation_mm",
    "true_angulation_deg",
    "plane_deg",
)
SIGN_CONVENTION = {
    **{k: f"+ {pos}, - {neg}" for k, (pos, neg) in LABELS.items()},
    "true_angulation_deg": "magnitude of the 3D angulation (tan^2 = tan^2 ap + tan^2 lateral)",
    "plane_deg": "direction of the tilt, deg from medial toward anterior",
}


def _pose_json(pose: Pose) -> dict[str, list[float]]:
    return {
        "position_mm": [round(float(x), 6) for x in pose.position_mm],
        "euler_deg": [round(float(x), 6) for x in euler_deg_from_matrix(pose.rotation)],
    }


def deformity_json(d: DeformityParameters) -> dict[str, Any]:
    """Signed numbers, labels, true angulation and plane of one deformity."""
    return {
        "signed": {k: round(float(getattr(d, k)), 6) for k in LABELS},
        "labelled": {
            k: {"value": round(float(v["value"]), 6), "label": v["label"]}
            for k, v in d.labelled().items()
        },
        "true_angulation_deg": round(d.true_angulation_deg, 6),
        "plane_deg": round(d.plane_deg, 6) if d.true_angulation_deg > 0 else None,
    }


def mounting_check_json(check: MountingCheck) -> dict[str, Any]:
    return {
        "within_tolerance": check.within_tolerance,
        "message": check.message(),
        "position_error_mm": round(check.position_error_mm, 6),
        "rotation_error_deg": round(check.rotation_error_deg, 6),
        "tolerance_mm": check.tolerance_mm,
        "tolerance_deg": check.tolerance_deg,
        "struts_start": _pose_json(check.actual_start),
        "radiographic_start": _pose_json(check.radiographic_start),
        "strut_deformity": deformity_json(check.strut_deformity),
        "fk_residual_mm": check.fk_residual_mm,
    }


def clinical_json(case: CaseSpec) -> dict[str, Any]:
    """The ``clinical`` block of a case with a clinical entry."""
    entry = case.clinical
    assert entry is not None
    derived = derive(entry, case.robot.to_geometry())
    m = entry.mounting_parameters()
    check = derived.check
    why_unchecked = None
    if check is None:
        why_unchecked = (
            "not checked: no strut lengths as mounted (frame.strut_lengths_mm)"
            if entry.frame.strut_lengths_mm is None
            else "not checked: no corrected ring separation (frame.corrected_separation_mm)"
        )
    return {
        "side": entry.side,
        "reference": entry.reference,
        "deformity": deformity_json(entry.deformity_parameters()),
        "mounting": {
            "ap_offset_mm": m.ap_offset_mm,
            "lateral_offset_mm": m.lateral_offset_mm,
            "axial_offset_mm": m.axial_offset_mm,
            "rotary_offset_deg": m.rotary_offset_deg,
        },
        "start_from": derived.start_from,
        "start": _pose_json(derived.start),
        "goal": _pose_json(derived.goal),
        "mounting_check": None if check is None else mounting_check_json(check),
        "mounting_check_note": why_unchecked,
        "sign_convention": SIGN_CONVENTION,
    }


def _fixator_poses(case: CaseSpec, schedule: dict[str, Any]) -> tuple[list[int], Any, Any] | None:
    """Day numbers and the frame pose after each day's last session (FK of the readings)."""
    rows = schedule.get("rows") or []
    last: dict[int, list[float]] = {}
    for row in rows:  # rows are in time order; the last one of a day wins
        last[int(row["day"])] = row["readings_mm"]
    if not last:
        return None
    days = sorted(last)
    readings = np.asarray([last[d] for d in days], dtype=float)
    start = case.start.to_pose()
    fk = forward_kinematics_path(
        case.robot.to_geometry(), readings, start.position_mm, start.rotation
    )
    if not fk.all_converged:
        return None
    return days, fk.position_mm, fk.rotation


def deformity_track_json(case: CaseSpec, data: dict[str, Any]) -> dict[str, Any]:
    """The ``deformity_track`` block for a plan JSON ``data`` of ``case``."""
    entry = case.clinical
    assert entry is not None
    sched = data.get("schedule") or {}
    traj = data.get("trajectory") or {}
    kind, index_name, index, positions, rotations = "path", "waypoint", None, None, None
    if sched.get("usable") and sched.get("kind") == "fixator":
        got = _fixator_poses(case, sched)
        if got is not None:
            kind, index_name = "fixator", "day"
            index, positions, rotations = got
    elif sched.get("usable") and sched.get("kind") == "robot" and traj.get("fk_position_mm"):
        kind, index_name, index = "robot", "t_s", traj["t_s"]
        positions = np.asarray(traj["fk_position_mm"], dtype=float)
        rotations = matrix_from_euler_deg(np.asarray(traj["fk_euler_deg"], dtype=float))
    if positions is None:
        wp = data.get("waypoints") or {}
        if not wp.get("position_mm"):
            return {"kind": None, "note": "no path: nothing to track"}
        positions = np.asarray(wp["position_mm"], dtype=float)
        rotations = matrix_from_euler_deg(np.asarray(wp["euler_deg"], dtype=float))
        index = list(range(len(positions)))
    assert rotations is not None
    try:
        arrays = deformity_arrays(
            positions,
            rotations,
            case.goal.to_pose(),
            entry.mounting_parameters(),
            side=entry.side,
            reference=entry.reference,
        )
    except PlanningError as err:  # a pose the two views cannot describe: say so, keep the plan
        return {"kind": None, "note": f"no deformity track: {err}"}
    out: dict[str, Any] = {
        "kind": kind,
        "index": index_name,
        index_name: index,
        **{k: np.round(arrays[k], 4).tolist() for k in TRACK_KEYS},
    }
    final_rot = float(arrays["axial_rotation_deg"][-1])
    final = DeformityParameters(
        **{k: float(arrays[k][-1]) for k in LABELS if k != "axial_rotation_deg"},
        axial_rotation_deg=180.0 if final_rot <= -180.0 else final_rot,
    )
    out["final"] = deformity_json(final)
    out["sign_convention"] = SIGN_CONVENTION
    out["note"] = {
        "fixator": "remaining deformity after each day's last session (day 0: as mounted), "
        "from the prescribed readings through forward kinematics",
        "robot": "remaining deformity at each time step of the robot schedule, from the "
        "forward kinematics of the fitted rods",
        "path": "remaining deformity at each waypoint of the planned path (no usable "
        "schedule was made)",
    }[kind]
    return out


def clinical_blocks(case: CaseSpec | None, data: dict[str, Any]) -> dict[str, Any]:
    """``{"clinical": ..., "deformity_track": ...}`` for a clinical case, else ``{}``."""
    if case is None or case.clinical is None:
        return {}
    return {"clinical": clinical_json(case), "deformity_track": deformity_track_json(case, data)}
