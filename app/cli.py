"""The ``hexaplan`` command line.

``hexaplan kinematics CASE.json [--json]``: rod lengths, hinge angles, condition
number and feasibility at the case's start and goal poses.

Exit codes: 0 success, 2 invalid input (the problems are printed, one per
line, naming the field, the value and the limit).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from app.reports import kinematics_json
from app.schemas.case import CaseSpec, CaseValidationError, load_case

EXIT_INVALID = 2


def _print_problems(err: CaseValidationError, as_json: bool) -> None:
    if as_json:
        print(
            json.dumps(
                {"error": "invalid case", "problems": [p.model_dump() for p in err.problems]}
            )
        )
    for p in err.problems:
        print(f"error: {p.field}: {p.message}", file=sys.stderr)


def _kinematics_table(data: dict[str, Any]) -> str:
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


def _load(path: str, as_json: bool, check_reachability: bool = True) -> CaseSpec | None:
    try:
        return load_case(path)
    except FileNotFoundError:
        print(f"error: case file {path} not found", file=sys.stderr)
    except CaseValidationError as err:
        _print_problems(err, as_json)
    return None


def cmd_kinematics(args: argparse.Namespace) -> int:
    case = _load(args.case, args.json)
    if case is None:
        return EXIT_INVALID
    data = kinematics_json(case.robot.to_geometry(), case.start.to_pose(), case.goal.to_pose())
    print(json.dumps(data, indent=2) if args.json else _kinematics_table(data))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hexaplan", description="Preoperative path planning for hexapod orthopedic robots"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    k = sub.add_parser("kinematics", help="rods, hinges and feasibility at start and goal")
    k.add_argument("case", help="case JSON file (see examples/paper_case.json)")
    k.add_argument("--json", action="store_true", help="print JSON instead of a table")
    k.set_defaults(func=cmd_kinematics)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
