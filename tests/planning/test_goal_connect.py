"""Improved RRT*'s two 6-DOF additions: goal connect (:func:`planning.planners.rrt_star._connect`)
and the blocked goal weight (``ImprovedRRTStarConfig.blocked_xi_factor``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from app.commands.bench_suite import load_scenario
from planning.planners import PostprocessConfig, Status, plan
from planning.planners.base import CommonConfig, Context, Tree
from planning.planners.improved_rrt_star import ImprovedRRTStarConfig, docking_approach
from planning.planners.rrt_star import _connect

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"
DEFAULT = ImprovedRRTStarConfig()
LITERAL = dataclasses.replace(DEFAULT, goal_connect_steps=0, blocked_xi_factor=1.0)
BLOCKED_ONLY = dataclasses.replace(DEFAULT, goal_connect_steps=0)


@pytest.fixture(scope="module")
def dock():
    return load_scenario(SUITE / "sixdof_dock.json")


def test_connect_adds_the_valid_prefix_of_the_goal_steps(dock):
    ctx = Context(dock.problem, CommonConfig(), "plan")
    goal = docking_approach(ctx, 4.0)
    assert goal is not None
    for x0, steps in (
        (ctx.start_x, 8),  # jammed beside the bone: the rotation steps hit it soon
        (goal + np.array([6.0, 0.0, -3.0, 2.0, -1.0, 1.5]), 8),  # clear below the bone
        (goal + np.array([6.0, 0.0, -3.0, 2.0, -1.0, 1.5]), 40),  # reaches the goal
    ):
        tree = Tree(ctx, np.asarray(x0, dtype=float))
        last, x = _connect(ctx, tree, 0, goal, 2.0, steps)
        assert np.array_equal(tree.pos[last], x)
        # the nodes form a chain from the root, each motion valid, costs exact
        for i in range(1, tree.n):
            assert tree.parent[i] == i - 1
            a, b = tree.pos[i - 1], tree.pos[i]
            assert float(np.linalg.norm(b - a)) <= 2.0 + 1e-9
            assert ctx.motions_valid(a, b)[0]
            assert tree.cost[i] == pytest.approx(tree.cost[i - 1] + float(ctx.metric(a, b)))
        assert tree.n - 1 <= steps
        # the prefix is maximal: the next goal step from the end is blocked or absent
        nxt = ctx.steer_to_goal(x, 2.0, goal)
        if tree.n - 1 < steps and not np.array_equal(nxt, x):
            assert not ctx.motions_valid(x, nxt)[0]
    # with steps enough from the clear pose the chain ends on the goal itself
    assert np.array_equal(x, goal)


def test_connect_with_zero_steps_or_at_the_goal_adds_nothing(dock):
    ctx = Context(dock.problem, CommonConfig(), "plan")
    tree = Tree(ctx, ctx.goal_x)
    last, x = _connect(ctx, tree, 0, ctx.goal_x, 2.0, 8)
    assert (last, tree.n) == (0, 1) and np.array_equal(x, ctx.goal_x)
    tree = Tree(ctx, ctx.start_x)
    assert _connect(ctx, tree, 0, ctx.goal_x, 2.0, 0)[0] == 0 and tree.n == 1


def test_interpolate_mode_is_the_papers_loop_whatever_the_settings():
    paper = load_scenario(SUITE / "paper.json")
    other = dataclasses.replace(DEFAULT, goal_connect_steps=50, blocked_xi_factor=0.1)
    for seed in (0, 3):
        a = plan(paper.problem, "improved-rrt-star", seed, config=LITERAL)
        b = plan(paper.problem, "improved-rrt-star", seed, config=other)
        assert np.array_equal(np.asarray(a.path.positions_mm), np.asarray(b.path.positions_mm))
        assert (a.iterations, a.states_checked) == (b.iterations, b.states_checked)


def test_the_jammed_dock_needs_fewer_iterations_and_stays_valid(dock):
    """Seeds 0-3 of sixdof_dock: the literal loop needs 150-200 iterations to leave the
    start beside the bone; the blocked goal weight fewer, with goal connect too (the
    default: 8 steps) a few dozen; every plan exact and valid."""
    assert DEFAULT.goal_connect_steps == 8 and DEFAULT.blocked_xi_factor == 0.5
    ctx = Context(dock.problem, CommonConfig(), "plan")
    for seed in range(4):
        runs = [
            plan(dock.problem, "improved-rrt-star", seed, config=c, orientation="plan")
            for c in (LITERAL, BLOCKED_ONLY, DEFAULT)
        ]
        for r in runs:
            assert r.status is Status.EXACT
            x = np.asarray(r.path.configurations)
            assert np.array_equal(x[0], ctx.start_x) and np.array_equal(x[-1], ctx.goal_x)
            assert ctx.motions_valid(x[:-1], x[1:]).all()
        literal, blocked, connected = (r.iterations for r in runs)
        assert blocked < 0.8 * literal
        assert connected < 0.5 * literal


def test_post_processed_dock_plans_stay_exact(dock):
    for seed in (0, 1):
        r = plan(
            dock.problem,
            "improved-rrt-star",
            seed,
            orientation="plan",
            postprocessing=PostprocessConfig(),
        )
        assert r.status is Status.EXACT
        assert r.path.path_length_mm > 0.0


@pytest.mark.parametrize(
    "field,value",
    [
        ("goal_connect_steps", -1),
        ("goal_connect_steps", 1001),
        ("blocked_xi_factor", 0.0),
        ("blocked_xi_factor", 1.5),
    ],
)
def test_settings_out_of_range_are_refused(field, value):
    with pytest.raises(Exception, match=field):
        dataclasses.replace(DEFAULT, **{field: value})
