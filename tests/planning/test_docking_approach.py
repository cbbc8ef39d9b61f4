"""Improved RRT* plans a docked 6-DOF goal via its approach pose
(:func:`planning.planners.improved_rrt_star.docking_approach`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from app.commands.bench_suite import load_scenario
from planning.planners import PLANNERS, Status, plan
from planning.planners.base import CommonConfig, Context
from planning.planners.improved_rrt_star import docking_approach

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


@pytest.fixture(scope="module")
def dock():
    return load_scenario(SUITE / "sixdof_dock.json")


def test_approach_pose_is_back_along_the_normal_with_the_goal_rotation(dock):
    ctx = Context(dock.problem, CommonConfig(), "plan")
    w = docking_approach(ctx, 4.0)
    assert w is not None
    # the goal's fragment end face sits on the bone's lower face: back off straight down
    np.testing.assert_allclose(w[:3], ctx.goal_mm + np.array([0.0, 0.0, -4.0]), atol=1e-6)
    assert np.array_equal(w[3:], ctx.goal_x[3:])
    assert ctx.states_valid(w[None])[0]
    assert ctx.motions_valid(w, ctx.goal_x)[0]


def test_no_approach_pose_when_not_applicable(dock):
    assert docking_approach(Context(dock.problem, CommonConfig(), "interpolate"), 4.0) is None
    assert docking_approach(Context(dock.problem, CommonConfig(), "plan"), 0.0) is None
    paper = load_scenario(SUITE / "paper.json")  # goal not in bone contact
    assert docking_approach(Context(paper.problem, CommonConfig(), "plan"), 4.0) is None
    # outside the workspace box (z from 540): no approach pose
    ctx = Context(dock.problem, CommonConfig(), "plan")
    assert docking_approach(ctx, 60.0 - 1e-9) is not None
    assert docking_approach(ctx, 60.0 + 1e-6) is None


def test_steer_to_a_given_goal_turns_first_then_arrives(dock):
    ctx = Context(dock.problem, CommonConfig(), "plan")
    g = docking_approach(ctx, 4.0)
    assert g is not None
    x = np.array(ctx.start_x)
    for _ in range(200):
        y = ctx.steer_to_goal(x, 2.0, g)
        assert float(np.linalg.norm(y - x)) <= 2.0 + 1e-9
        # rotation first: the position moves only once the rotation part is the goal's
        if not np.array_equal(x[3:], g[3:]):
            assert np.array_equal(y[:3], x[:3])
        x = y
        if np.array_equal(x, g):
            break
    assert np.array_equal(x, g)


def test_improved_rrt_star_docks_straight_from_the_approach_pose(dock):
    ctx = Context(dock.problem, CommonConfig(), "plan")
    w = docking_approach(ctx, 4.0)
    cfg = dataclasses.replace(
        PLANNERS["improved-rrt-star"].config, common=CommonConfig(time_limit_s=30.0)
    )
    r = plan(dock.problem, "improved-rrt-star", 3, config=cfg, orientation="plan")
    assert r.status is Status.EXACT, r.reason
    assert r.raw is not None and r.raw.configurations is not None
    x = r.raw.configurations
    assert np.array_equal(x[-1], ctx.goal_x)
    assert np.array_equal(x[-2], w)  # the final raw edge is the docking translation
    assert r.raw.path_length_mm >= dock.lower_mm
    # and without the approach pose the loop is the one before (it plans to the goal)
    cfg0 = dataclasses.replace(cfg, dock_approach_mm=0.0, attempt_max=50)
    r0 = plan(dock.problem, "improved-rrt-star", 3, config=cfg0, orientation="plan")
    assert r0.raw is not None and r0.raw.configurations is not None
    assert not any(np.array_equal(c, w) for c in r0.raw.configurations)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sixdof_dock_is_solved_within_600_iterations(dock, seed):
    # before the approach pose and the 6-D exploration after a stall, seeds 0 and 2
    # timed out at 10 s (~1300 iterations) with the tree jammed beside the bone
    cfg = dataclasses.replace(
        PLANNERS["improved-rrt-star"].config,
        attempt_max=600,
        common=CommonConfig(time_limit_s=60.0),
    )
    r = plan(dock.problem, "improved-rrt-star", seed, config=cfg, orientation="plan")
    assert r.status is Status.EXACT, r.reason
    assert r.raw is not None and r.raw.path_length_mm >= dock.lower_mm
