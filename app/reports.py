"""Plain-JSON views of core results (mm and degrees), shared by the CLI and the API."""

from __future__ import annotations

from typing import Any

import numpy as np

from planning.pose import Pose
from planning.robot import HexapodGeometry, PoseReport, pose_report
from planning.schedule import prescription_csv
from planning.units import EULER_CONVENTION

HINGE_ORDER = [f"base {i}" for i in range(1, 7)] + [f"platform {i}" for i in range(1, 7)]


def rounded(x: Any, nd: int = 6) -> Any:
    """A float array (any shape) as nested lists rounded to ``nd`` decimals, for JSON."""
    return np.round(np.asarray(x, dtype=float), nd).tolist()


_r = rounded


def geometry_json(geometry: HexapodGeometry) -> dict[str, Any]:
    return {
        "base_joints_mm": _r(geometry.base_joints_mm),
        "platform_joints_mm": _r(geometry.platform_joints_mm),
        "euler_convention": EULER_CONVENTION,
        "euler_note": "intrinsic Z-Y-X: euler_deg = [about Z, about Y', about X'']",
        "rod_length_min_mm": geometry.rod_length_min_mm,
        "rod_length_max_mm": geometry.rod_length_max_mm,
        "hinge_angle_max_deg": round(geometry.hinge_max_deg, 9),
        "rod_diameter_mm": geometry.rod_diameter_mm,
        "hinge_order": HINGE_ORDER,
    }


def pose_report_json(report: PoseReport, where: str) -> dict[str, Any]:
    return {
        "position_mm": _r(report.pose.position_mm),
        "euler_deg": _r(report.pose.euler_deg),
        "euler_convention": EULER_CONVENTION,
        "rod_lengths_mm": _r(report.rod_lengths_mm),
        "hinge_angles_deg": _r(report.hinge_deg),
        "condition_number": round(report.condition_number, 6),
        "feasible": report.feasible,
        "violations": [{**v.as_dict(), "message": v.message(where)} for v in report.violations],
    }


def kinematics_json(geometry: HexapodGeometry, start: Pose, goal: Pose) -> dict[str, Any]:
    return {
        "geometry": geometry_json(geometry),
        "start": pose_report_json(pose_report(geometry, start), "the start pose"),
        "goal": pose_report_json(pose_report(geometry, goal), "the goal pose"),
    }


def schedule_csv_text(schedule: dict[str, Any] | None) -> str | None:
    """A usable schedule (the plan JSON's ``schedule``) as CSV text; ``None`` if not usable.

    Robot: ``t_s``, six rod lengths (mm), velocities (mm/s), accelerations
    (mm/s^2). Fixator: the prescription as the patient turns it, the columns of
    :meth:`planning.schedule.FixatorSchedule.to_csv` (a day-0 row of the readings as
    mounted, then per day and session the strut order, each strut's reading after the
    session, worst clearance, travel, rotation, the pose reached and flags, then
    date, the pace limit of the day, strut swaps, strut sizes and colours).
    """
    if not schedule or not schedule.get("usable"):
        return None
    if schedule["kind"] == "robot":
        header = (
            ["t_s"]
            + [f"rod{i}_mm" for i in range(1, 7)]
            + [f"rod{i}_v_mm_s" for i in range(1, 7)]
            + [f"rod{i}_a_mm_s2" for i in range(1, 7)]
        )
        rows = [
            [t, *ls, *vs, *acc]
            for t, ls, vs, acc in zip(
                schedule["t_s"],
                schedule["rod_lengths_mm"],
                schedule["rod_velocities_mm_s"],
                schedule["rod_accelerations_mm_s2"],
                strict=True,
            )
        ]
    else:
        return _fixator_csv_text(schedule)
    body = "\n".join(",".join(str(x) for x in row) for row in rows)
    return ",".join(header) + "\n" + body + "\n"


def _fixator_csv_text(schedule: dict[str, Any]) -> str:
    """The fixator prescription JSON as the CSV of ``FixatorSchedule.to_csv`` (same text:
    one writer, :func:`planning.schedule.prescription_csv`)."""
    return prescription_csv(schedule)


def prescription_text(schedule: dict[str, Any]) -> str | None:
    """The print view of a usable fixator prescription: one line per session, as a
    clinician reads it on paper (day, date, strut 1-6 readings under their numbers and
    colours, order of turning, flags such as a strut swap); ``None`` if not usable.

    Columns: ``Day``, ``Date`` (empty without a start date), six readings (mm, as set on
    the strut's scale), ``Order``, ``Flags``. Day 0 is the readings at mounting.
    """
    if not schedule or not schedule.get("usable") or schedule.get("kind") != "fixator":
        return None
    colours = schedule.get("strut_colours") or [""] * 6
    heads = [f"{i} {c}".strip() for i, c in enumerate(colours, start=1)]
    table = [["Day", "Date", *heads, "Order", "Flags"]]
    for r in schedule["rows"]:
        day = (
            str(r["day"])
            if schedule.get("adjustments_per_day", 1) == 1
            else (f"{r['day']}.{r['session']}" if r["day"] else "0")
        )
        table.append(
            [
                day,
                r.get("date") or "",
                *[
                    f"{float(x):.1f}"
                    if float(x) * 10 == round(float(x) * 10)
                    else f"{float(x):.2f}"
                    for x in r["readings_mm"]
                ],
                r["order"],
                ", ".join(r.get("flags") or []),
            ]
        )
    widths = [max(len(row[k]) for row in table) for k in range(len(table[0]))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
        for row in table
    ]
    foot = []
    if schedule.get("duration_set_by"):
        foot.append(f"Duration set by {schedule['duration_set_by']}.")
    foot += [w["message"] for w in schedule.get("swaps") or []]
    if schedule.get("final_readings_note"):
        foot.append(f"Final readings: {schedule['final_readings_note']}.")
    return "\n".join(lines + (["", *foot] if foot else [])) + "\n"
