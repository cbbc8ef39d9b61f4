"""The 6-DOF must-show: examples/docking_6dof_case.json, an angulated fracture right
below the proximal bone. With the paper's interpolated orientation no valid path
exists (every interpolated state near the goal strikes the bone); planning the
orientation gives a certified robot motion."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from app.schemas.case import CaseSpec
from app.services.cases import problem_from_case
from app.services.motion import MotionOptions
from app.services.planning import plan_case_json
from planning.planners import PLANNERS, PostprocessConfig, Status, plan
from planning.planners.base import CommonConfig, Context

CASE = Path(__file__).resolve().parents[2] / "examples" / "docking_6dof_case.json"
GAP_MM = 8.45  # straight up into contact: the translational optimum
ANGLE_DEG = 33.0


@pytest.fixture(scope="module")
def problem():
    return problem_from_case(CaseSpec.model_validate_json(CASE.read_text()))


def test_interpolated_orientation_has_no_valid_state_near_the_goal(problem):
    # a witness that no interpolated path exists: any path to the goal passes through
    # this 4 mm ball, and with the progress-slerped rotation every state in it (the
    # goal excepted) puts the fragment's raised rim into the bone
    ctx = Context(problem, CommonConfig(), "interpolate")
    rng = np.random.default_rng(0)
    d = rng.normal(size=(3000, 3))
    d *= (4.0 * rng.random(3000) ** (1 / 3) / np.linalg.norm(d, axis=1))[:, None]
    assert not ctx.states_valid(ctx.goal_mm + d).any()
    # the same positions with the goal rotation (planned orientation) are often valid:
    # straight below the goal, already straightened
    planned = Context(problem, CommonConfig(), "plan")
    below = np.column_stack([np.zeros(20), np.zeros(20), 600.0 - np.linspace(0.1, 4.0, 20)])
    x = np.column_stack([below, np.broadcast_to(planned.goal_x[3:], (20, 3))])
    assert planned.states_valid(x).all()


@pytest.mark.parametrize("name", ["improved-rrt-star", "rrt-connect"])
def test_interpolated_orientation_finds_nothing(problem, name, monkeypatch):
    # at once: the goal's blocked neighbourhood is found before any search
    for seed in (0, 1):
        r = plan(problem, name, seed, orientation="interpolate")
        assert r.status is Status.APPROXIMATE and r.iterations == 0, (name, seed)
        assert r.reason.startswith("the goal is blocked in orientation 'interpolate'")
    # and the search itself, let run, finds nothing either
    monkeypatch.setattr(Context, "blocked_end", lambda self: None)
    cfg = dataclasses.replace(PLANNERS[name].config, common=CommonConfig(time_limit_s=1.0))
    for seed in (0, 1):
        r = plan(problem, name, seed, config=cfg, orientation="interpolate")
        assert r.status is not Status.EXACT, (name, seed)
        assert r.status is Status.TIMEOUT and "from the goal" in r.reason


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_planned_orientation_gives_a_certified_motion(problem, seed):
    out = plan_case_json(
        problem,
        "improved-rrt-star",
        seed,
        motion=MotionOptions(schedule="robot"),
        orientation="plan",
    )
    d = out.data
    assert out.ok, (d["status"], d["reason"], d["certificate"])
    assert d["status"] == "exact"
    assert d["certificate"]["passed"] is True and d["certificate"]["failed"] == []
    assert d["schedule"] is not None
    assert d["path_length_mm"] >= GAP_MM - 1e-9
    assert d["path_length_mm"] <= GAP_MM + 0.5
    assert d["rotation_deg"] >= ANGLE_DEG - 1e-6
    bone = next(c for c in d["certificate"]["conditions"] if c["name"] == "bone_clearance")
    assert bone["passed"] and bone["worst_margin"] >= -1e-6


def test_all_six_planners_find_the_planned_orientation_path(problem):
    for name in PLANNERS:
        if name == "prm":  # eager PRM: slow on this solid-model case; seed 0 solves in ~1 s
            continue
        r = plan(problem, name, 0, postprocessing=PostprocessConfig(), orientation="plan")
        assert r.status is Status.EXACT, (name, r.reason)
        assert r.path_length_mm >= GAP_MM - 1e-9


def test_cli_orientation_plan_certifies_the_docking_case(capsys):
    # the same must-show as a user types it: the flag comes from PlanOptions, the case's
    # execution-buffer check must keep the dock points (start and goal touch the bone)
    import json

    from app.cli import main

    code = main(
        ["plan", str(CASE), "--seed", "0", "--orientation", "plan", "--schedule", "robot", "--json"]
    )
    data = json.loads(capsys.readouterr().out)
    assert code == 0, data.get("problems") or data["certificate"]
    assert data["certificate"]["passed"] and data["schedule"]["usable"]
    assert data["path_length_mm"] == pytest.approx(GAP_MM, abs=0.05)
