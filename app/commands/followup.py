"""``hexaplan follow-up CASE PLAN_JSON --day D --readings R1 .. R6 --measured-position X Y Z
--measured-euler A B C [--out-case PATH] [--force] [--json] [plan options]``.

Residual correction at a follow-up (the CLI twin of ``POST /plans/{id}/follow-ups``):
CASE is the case the previous plan was made from, PLAN_JSON that plan's JSON
(``hexaplan plan --schedule fixator --json`` output, or ``GET /plans/{id}``); for a
second follow-up, CASE is the first one's ``--out-case`` and PLAN_JSON its ``--json``
output (days then count on from the first mounting). From the
day, the six strut readings and the fragment pose measured on the new radiographs it
computes the frame's pose (forward kinematics), the mounting error and the corrected
goal, re-plans with the same checks and prints the continued prescription (the old
rows up to the day, then the new ones numbered on). ``--out-case`` writes the new case
version (the measured start and the ``follow_up`` record): the next follow-up starts
from it. Plan options default to the previous prescription's (schedule fixator, its
rate, sessions a day and graduation); flags replace them.

Exit codes as ``hexaplan plan``: 0 certified and usable, 1 not, 2 invalid input (a day
beyond the prescription, readings out of range or without a forward-kinematics
solution, a measured pose the planner refuses), each problem naming field, value and limit.
"""

from __future__ import annotations

import argparse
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
from app.commands.options_cli import add_model_arguments, given_fields

PLAN_MAX_BYTES = 200_000_000
"""Largest plan JSON read (a fixator plan with its trajectory arrays is a few MB)."""
FIELD_FLAGS = {
    "day": "--day",
    "strut_readings_mm": "--readings",
    "measured_pose": "--measured-position/--measured-euler",
}


def _flag(field: str) -> str:
    for name, flag in FIELD_FLAGS.items():
        if field == name or field.startswith(name + "[") or field.startswith(name + "."):
            return flag + field[len(name) :]
    return field


def _previous_options(plan: dict[str, Any]) -> dict[str, Any]:
    """The options the previous plan was made with (stored ones, else its prescription's)."""
    if isinstance(plan.get("options"), dict):
        return dict(plan["options"])
    sched = plan.get("schedule") or {}
    out: dict[str, Any] = {"schedule": "fixator", "seed": int(plan.get("requested_seed") or 0)}
    for key in ("rate_mm_per_day", "adjustments_per_day", "graduation_mm"):
        if key in sched:
            out[key] = sched[key]
    return out


def _text(data: dict[str, Any], ok: bool) -> str:
    c = data["correction"]
    lines = [
        f"follow-up on day {data['day']}: readings "
        + ", ".join(f"{x:g}" for x in c["strut_readings_mm"])
        + " mm",
        f"residual (measured vs predicted fragment): {c['residual_mm']:.3f} mm, "
        f"{c['residual_deg']:.3f} deg; mounting change {c['mounting_change_mm']:.3f} mm, "
        f"{c['mounting_change_deg']:.3f} deg",
    ]
    rx = data.get("prescription")
    if rx is not None:
        lines.append(
            f"continued prescription: days {rx['first_day']}-{rx['last_day']} "
            f"({rx['correction_days']} days of correction), final error "
            f"{rx['final_position_error_mm']:.3f} mm / {rx['final_rotation_error_deg']:.3f} deg"
        )
        for row in rx["rows"]:
            if row["phase"] == "history":
                continue
            readings = " ".join(f"{x:7.1f}" for x in row["readings_mm"])
            lines.append(f"  day {row['day']:>4} {row['order'] or '-':>12}  {readings}")
    verdict = data["plan"].get("verdict_reason", "")
    lines.append(f"CERTIFIED: {verdict}" if ok else f"NOT CERTIFIED: {verdict}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import json

    from pydantic import ValidationError

    from app.commands.output import OutputPathError, check_output_path, write_atomic
    from app.schemas.followup_api import FollowUpRequest
    from app.schemas.limits import UntrustedInputError, load_json_bytes, read_bounded
    from app.services.cases import problem_from_case
    from app.services.followup import (
        FollowUpRefused,
        continued_prescription,
        correction_json,
        draft_follow_up,
        previous_prescription,
    )
    from app.services.planning import plan_with_options

    out_path: Path | None = None
    if args.out_case is not None:
        try:
            out_path = check_output_path(args.out_case, "--out-case", args.force)
        except OutputPathError as err:
            return report_problems([err.as_problem()], args.json, "invalid output path")
    case = load_case_or_report(args.case, args.json)
    if case is None:
        return EXIT_INVALID
    try:
        raw = read_bounded(args.plan_json, max_bytes=PLAN_MAX_BYTES, field="plan_json")
        plan = load_json_bytes(raw, max_bytes=PLAN_MAX_BYTES, field="plan_json")
    except FileNotFoundError:
        problem = {"field": "plan_json", "message": "file not found", "value": args.plan_json}
        return report_problems([problem], args.json, "invalid plan")
    except UntrustedInputError as err:
        return report_problems([err.as_dict()], args.json, "invalid plan")
    if not isinstance(plan, dict):
        problem = {"field": "plan_json", "message": "not a plan JSON object", "value": None}
        return report_problems([problem], args.json, "invalid plan")
    try:
        request = FollowUpRequest.model_validate(
            {
                "day": args.day,
                "strut_readings_mm": args.readings,
                "measured_pose": {
                    "position_mm": args.measured_position,
                    "euler_deg": args.measured_euler,
                },
                "options": given_fields(args) or None,
            }
        )
    except ValidationError as err:
        problems = [
            {
                "field": _flag(".".join(str(p) for p in e["loc"])),
                "message": str(e["msg"]),
                "value": json.loads(json.dumps(e.get("input"), default=str)),
                "limit": None,
            }
            for e in err.errors(include_url=False)
        ]
        return report_problems(problems, args.json, "invalid follow-up")
    try:
        if plan.get("kind") == "follow-up":  # the output of an earlier `follow-up --json`
            schedule = plan.get("prescription")
            if not isinstance(schedule, dict):
                raise FollowUpRefused(409, "the earlier follow-up has no usable prescription")
            plan = plan["plan"]
        else:
            schedule = previous_prescription(plan, str(args.plan_json))
        draft = draft_follow_up(
            case,
            schedule,
            _previous_options(plan),
            str(plan.get("id") or Path(args.plan_json).name),
            int(plan.get("case_version") or 1),
            request,
        )
    except FollowUpRefused as err:
        problems = [{**p.model_dump(), "field": _flag(p.field)} for p in err.problems]
        if not problems:
            problems = [{"field": "plan_json", "message": err.error, "value": args.plan_json}]
        return report_problems(problems, args.json, err.error)
    if out_path is not None:
        write_atomic(out_path, dumps(draft.case.model_dump(mode="json")) + "\n", force=args.force)
    outcome = plan_with_options(problem_from_case(draft.case), draft.options)
    prescription, why = continued_prescription(schedule, outcome.data, draft.record)
    data = {
        "kind": "follow-up",
        "day": request.day,
        "previous_plan": draft.record.previous_plan_id,
        "correction": correction_json(draft.record),
        "prescription": prescription,
        "prescription_reason": why,
        "plan": outcome.data,
    }
    ok = outcome.ok and prescription is not None
    print(dumps(data) if args.json else _text(data, ok))
    return EXIT_OK if ok else EXIT_NOT_FOUND


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from app.schemas.options import PlanOptions

    p = sub.add_parser(
        "follow-up",
        help="residual correction: readings + measured fragment -> continued prescription",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("case", help="the case JSON the previous plan was made from")
    p.add_argument("plan_json", help="the previous plan's JSON (with its fixator prescription)")
    p.add_argument("--day", type=int, required=True, help="day of the prescription (0 = mounted)")
    p.add_argument(
        "--readings", type=float, nargs=6, required=True, metavar="MM", help="struts 1-6, mm"
    )
    p.add_argument(
        "--measured-position",
        type=float,
        nargs=3,
        required=True,
        metavar="MM",
        help="the fragment's reference point on the follow-up radiographs, mm (case terms)",
    )
    p.add_argument(
        "--measured-euler",
        type=float,
        nargs=3,
        required=True,
        metavar="DEG",
        help="the fragment's rotation on the follow-up radiographs, ZYX deg (case terms)",
    )
    p.add_argument("--out-case", default=None, metavar="PATH", help="write the new case version")
    p.add_argument("--force", action="store_true", help="replace an existing --out-case file")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    add_model_arguments(
        p.add_argument_group("plan options (default: the previous prescription's)"), PlanOptions
    )
    p.set_defaults(func=run)
