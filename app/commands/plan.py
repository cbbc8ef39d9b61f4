"""``hexaplan plan CASE.json [--json] [--force] [--schedule-csv PATH] [plan options]``.

The plan options are the fields of :class:`app.schemas.options.PlanOptions`,
derived into flags by :mod:`app.commands.options_cli` (``v_max_mm_s`` ->
``--v-max-mm-s``) and validated by the model itself, exactly as the REST body.
Before any planning: the options, the output path, the case (the same
validation as ``kinematics`` and ``POST /cases``) and the sizes the motion will
produce (:meth:`PlanOptions.size_problems`) are checked; any problem exits 2.
With ``--smooth`` or ``--schedule`` the exit code is 1 unless the path was found
*and* the motion certified. Text mode ends with one verdict line:
``CERTIFIED ...`` or ``NOT CERTIFIED: why``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from app.commands.common import (
    EXIT_INVALID,
    EXIT_NOT_FOUND,
    EXIT_OK,
    dumps,
    load_case_or_report,
    report_problems,
)
from app.commands.options_cli import add_model_arguments, flag_name, model_from_args

MODEL_FLAGS_TITLE = "plan options (the fields of PlanOptions; the REST body has the same names)"


def _path_lines(data: dict[str, Any]) -> list[str]:
    raw = data["raw"]
    lines = [
        f"path length {data['path_length_mm']:.4f} mm, rotation {data['rotation_deg']:.3f} deg"
        + (
            f" (post-processed; raw {raw['path_length_mm']:.4f} mm)"
            if data["postprocessed"] and raw["path_length_mm"] is not None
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
    return lines


def _motion_lines(data: dict[str, Any]) -> list[str]:
    lines = []
    sm, traj, sched = data.get("smoothed"), data.get("trajectory"), data.get("schedule")
    if sm:
        lines.append(
            f"smoothed: {sm.get('path_length_mm', float('nan')):.4f} mm "
            f"(clearance buffer {data.get('clearance_buffer_mm', 0):g} mm)"
        )
    if traj:
        dev = traj.get("fk_max_deviation_mm")
        lines.append(
            f"trajectory ({traj['fit']}): {traj['duration_s']:.3f} s, FK deviation "
            + (f"{dev:.4f} mm" if dev is not None else "n/a")
        )
    if sched and sched.get("usable"):
        if sched["kind"] == "robot":
            lines.append(
                f"robot schedule: {sched['n_samples']} samples at {sched['sample_rate_hz']:g} Hz"
            )
        else:
            lines.append(
                f"fixator prescription: {sched['total_days']} days, "
                f"{sched['total_sessions']} sessions ({sched['held_sessions']} held), "
                f"max day travel {max(sched['day_travel_mm'], default=0.0):.3f} mm"
            )
    return lines


def _clinical_lines(data: dict[str, Any]) -> list[str]:
    """The mounting check and the deformity left at the end, for a clinical case."""
    clinical, track = data.get("clinical"), data.get("deformity_track")
    if not clinical:
        return []
    check = clinical.get("mounting_check")
    lines = [f"mounting check: {check['message'] if check else clinical['mounting_check_note']}"]
    if track and track.get("final"):
        left = [
            f"{v['value']:.3f} {v['label']}"
            for v in track["final"]["labelled"].values()
            if v["label"] != "none" and v["value"] >= 5e-4
        ]
        lines.append(f"deformity left at the end ({track['kind']}): " + (", ".join(left) or "none"))
    return lines


def verdict(data: dict[str, Any], motion: bool, ok: bool) -> str:
    """The one verdict line of a plan: ``CERTIFIED ...`` or ``NOT CERTIFIED: why``."""
    if not motion:
        if data["status"] != "exact":
            return f"NOT CERTIFIED: no path ({data['status']}: {data['reason']})"
        return (
            "NOT CERTIFIED: a path only (status exact); --smooth or --schedule fits, times "
            "and certifies a motion"
        )
    cert = data.get("certificate") or {}
    sched = data.get("schedule")
    if ok:
        if sched and sched.get("kind") == "fixator":
            return (
                f"CERTIFIED: fixator prescription of {sched['total_days']} days, final error "
                f"{sched['final_position_error_mm']:.3f} mm / "
                f"{sched['final_rotation_error_deg']:.3f} deg"
            )
        traj = data.get("trajectory") or {}
        return f"CERTIFIED: robot motion of {traj.get('duration_s', 0.0):.3f} s"
    if cert.get("reason"):
        return f"NOT CERTIFIED: {cert['reason']}"
    if not cert.get("passed", False):
        failed = ", ".join(cert.get("failed") or []) or "unknown condition"
        return f"NOT CERTIFIED: the certificate failed ({failed})"
    why = (sched or {}).get("reason", "the schedule is not usable")
    if sched and sched.get("kind") == "fixator" and "total_days" in sched:
        why += (
            f" ({sched['total_days']} days, final error "
            f"{sched.get('final_position_error_mm', float('nan')):.3f} mm)"
        )
    return f"NOT CERTIFIED: {why}"


def text_report(data: dict[str, Any], motion: bool, ok: bool) -> str:
    """Human-readable plan; the last line is :func:`verdict`."""
    head = f"planner {data['planner']} (seed {data['seed']}): "
    if motion and data["status"] == "exact" and not ok:
        head += "a path was planned, but the motion is not certified (see the last line)"
    else:
        head += f"{data['status']} - {data['reason']}"
    lines = [head]
    if data["path_length_mm"] is not None:
        lines += _path_lines(data)
    if motion:
        lines += _motion_lines(data)
    lines += _clinical_lines(data)
    lines.append(verdict(data, motion, ok))
    return "\n".join(lines)


def _csv_target(args: argparse.Namespace, schedule: str | None) -> Path | dict[str, Any] | None:
    """The checked ``--schedule-csv`` target, ``None`` without one, or the problem with it."""
    if args.schedule_csv is None:
        return None
    from app.commands.output import OutputPathError, check_output_path

    if schedule is None:
        return {
            "field": "--schedule-csv",
            "message": "needs --schedule robot or --schedule fixator",
            "value": args.schedule_csv,
            "limit": None,
        }
    try:
        return check_output_path(args.schedule_csv, "--schedule-csv", args.force)
    except OutputPathError as err:
        return err.as_problem()


def _write_csv(data: dict[str, Any], path: Path, force: bool) -> bool:
    """Write the usable schedule atomically; ``False`` (after saying why) if it failed."""
    from app.commands.output import write_atomic
    from app.reports import schedule_csv_text

    text = schedule_csv_text(data.get("schedule"))
    if text is None:
        print(
            f"hexaplan: note: --schedule-csv {path} not written: the schedule is not usable "
            "(see the verdict)",
            file=sys.stderr,
        )
        return True
    try:
        write_atomic(path, text, force=force)
    except OSError as err:
        problem = {
            "field": "--schedule-csv",
            "message": f"could not be written: {err.strerror or err}",
            "value": str(path),
            "limit": None,
        }
        report_problems([problem], False, "output not written")
        return False
    return True


def run(args: argparse.Namespace) -> int:
    from app.schemas.options import PlanOptions

    options, problems = model_from_args(PlanOptions, args)
    if options is None:
        return report_problems(problems, args.json, "invalid options")
    csv_path = _csv_target(args, options.schedule)
    if isinstance(csv_path, dict):
        return report_problems([csv_path], args.json, "invalid output path")
    # the same validation as `kinematics` and POST /cases: an unreachable start is invalid input
    case = load_case_or_report(args.case, args.json)
    if case is None:
        return EXIT_INVALID
    sizes = options.size_problems(case)
    if sizes:
        for p in sizes:
            p["field"] = flag_name(p["field"])
        return report_problems(sizes, args.json, "invalid options")

    from app.services.cases import problem_from_case
    from app.services.planning import plan_with_options

    outcome = plan_with_options(problem_from_case(case), options, case)
    code = EXIT_OK if outcome.ok else EXIT_NOT_FOUND
    if csv_path is not None and not _write_csv(outcome.data, csv_path, args.force):
        code = EXIT_INVALID
    data = outcome.data
    print(dumps(data) if args.json else text_report(data, options.motion_requested, outcome.ok))
    return code


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from app.schemas.options import PlanOptions

    p = sub.add_parser("plan", help="plan a path with one planner", description=__doc__)
    p.add_argument("case", help="case JSON file (see examples/paper_case.json)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument(
        "--schedule-csv",
        default=None,
        metavar="PATH",
        help="also write the schedule as CSV to PATH (only when it is usable; atomically)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing --schedule-csv file")
    add_model_arguments(p.add_argument_group(MODEL_FLAGS_TITLE), PlanOptions)
    p.set_defaults(func=run)
