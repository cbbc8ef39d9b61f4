"""``hexaplan plan CASE.json --planner NAME --seed N [--json] [--raw] [--edges]
[--smooth] [--schedule robot|fixator] ...``.

With ``--smooth`` or ``--schedule`` the planned path is smoothed, timed, fitted,
verified by forward kinematics and certified (:mod:`app.services.motion`); the
exit code is 1 unless the path was found *and* the motion certified.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from app.commands.common import EXIT_INVALID, load_case_or_report
from app.services.cases import problem_from_case
from app.services.motion import (
    add_motion_arguments,
    motion_options_from_args,
    motion_requested,
    write_schedule_csv,
)
from app.services.planning import plan_case_json
from planning.planners import PLANNER_NAMES, PostprocessConfig

EXIT_NOT_FOUND = 1


def _text(data: dict[str, Any]) -> str:
    lines = [
        f"planner {data['planner']} (seed {data['seed']}): {data['status']} - {data['reason']}",
    ]
    if data["path_length_mm"] is not None:
        raw = data["raw"]
        lines += [
            f"path length {data['path_length_mm']:.4f} mm, rotation {data['rotation_deg']:.3f} deg"
            + (
                f" (post-processed; raw {raw['path_length_mm']:.4f} mm)"
                if data["postprocessed"]
                else ""
            ),
            f"nodes: path {data['path_nodes']}, total {data['total_nodes']}, "
            f"utilization {data['node_utilization_pct']:.2f} %",
            f"time {data['time_s']:.4f} s (plan {data['plan_time_s']:.4f} s); "
            f"{data['states_checked']} states, {data['motions_checked']} motions checked",
            "waypoints (x, y, z mm | about Z, Y', X'' deg):",
        ]
        wp = data["waypoints"]
        for p, e in zip(wp["position_mm"], wp["euler_deg"], strict=True):
            lines.append(
                "  " + " ".join(f"{x:9.3f}" for x in p) + " | " + " ".join(f"{x:8.3f}" for x in e)
            )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    # reachability of start and goal is left to the planner: INVALID_START / INVALID_GOAL
    case = load_case_or_report(args.case, args.json, reachability=False)
    if case is None:
        return EXIT_INVALID
    options = motion_options_from_args(args) if motion_requested(args) else None
    outcome = plan_case_json(
        problem_from_case(case),
        args.planner,
        args.seed,
        PostprocessConfig(enabled=not args.raw),
        options,
        include_edges=args.edges,
    )
    if options is not None:
        write_schedule_csv(outcome.data, args.schedule_csv)
    print(json.dumps(outcome.data, indent=2) if args.json else _text(outcome.data))
    return 0 if outcome.ok else EXIT_NOT_FOUND


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("plan", help="plan a path with one planner")
    p.add_argument("case", help="case JSON file (see examples/paper_case.json)")
    p.add_argument("--planner", choices=PLANNER_NAMES, default="improved-rrt-star")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same result)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument(
        "--raw", action="store_true", help="skip the post-processing (raw planner path only)"
    )
    p.add_argument("--edges", action="store_true", help="include the tree/roadmap edges")
    add_motion_arguments(p)
    p.set_defaults(func=run)
