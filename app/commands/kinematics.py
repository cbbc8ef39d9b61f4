"""``hexaplan kinematics CASE.json [--json]``.

The case goes through the one validation (:func:`app.schemas.case.validate_case`):
a start or goal that ``plan`` would refuse (a rod or hinge past its limit, inside
a keep-out sphere or the bone, rods touching, a singular robot) exits 2 here too.
"""

from __future__ import annotations

import argparse
from typing import Any

from app.commands.common import EXIT_INVALID, dumps, load_case_or_report


def _table(data: dict[str, Any]) -> str:
    g = data["geometry"]
    lines = [
        f"Euler convention {g['euler_convention']} ({g['euler_note']})",
        f"limits: rods {g['rod_length_min_mm']:g}-{g['rod_length_max_mm']:g} mm, "
        f"hinges <= {g['hinge_angle_max_deg']:g} deg",
        "",
    ]
    for key in ("start", "goal"):
        r = data[key]
        pos = ", ".join(f"{x:.3f}" for x in r["position_mm"])
        eul = ", ".join(f"{x:.3f}" for x in r["euler_deg"])
        lines.append(f"{key}: position [{pos}] mm, euler [{eul}] deg")
        lines.append("  rod   length_mm   base_hinge_deg   platform_hinge_deg")
        for i in range(6):
            lines.append(
                f"  {i + 1:>3}   {r['rod_lengths_mm'][i]:9.3f}   {r['hinge_angles_deg'][i]:14.2f}"
                f"   {r['hinge_angles_deg'][i + 6]:18.2f}"
            )
        lines.append(f"  condition number {r['condition_number']:.3f}")
        lines.append("  feasible" if r["feasible"] else "  NOT FEASIBLE:")
        lines.extend(f"    - {v['message']}" for v in r["violations"])
        lines.append("")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    # the same validation as `plan` and POST /cases: start and goal must be valid states
    case = load_case_or_report(args.case, args.json)
    if case is None:
        return EXIT_INVALID
    from app.reports import kinematics_json

    data = kinematics_json(case.robot.to_geometry(), case.start.to_pose(), case.goal.to_pose())
    print(dumps(data) if args.json else _table(data))
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    k = sub.add_parser("kinematics", help="rods, hinges and feasibility at start and goal")
    k.add_argument("case", help="case JSON file (see examples/paper_case.json)")
    k.add_argument("--json", action="store_true", help="print JSON instead of a table")
    k.set_defaults(func=run)
