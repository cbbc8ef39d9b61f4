"""The planners' configuration space (:mod:`planning.planners.base`): both orientation
modes, the 6-D metric and chart, validity of every returned edge, exact ends, and
bit-identical results of the paper's mode against the position-only planners."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from planning.errors import InvalidInputError
from planning.planners import PLANNER_NAMES, PostprocessConfig, Status, plan
from planning.planners.base import CommonConfig, Context, unit_ball_volume
from planning.pose import Pose
from planning.scene import Box, PlanningProblem, Scene, Sphere
from planning.validity import StateValidator

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "planners_interpolate.json"
START = Pose.from_euler_deg([10, 10, 560], [12, 15, 10])
GOAL = Pose.from_euler_deg([0, 0, 600], [0, 0, 0])
OPTIMUM_MM = 45.10678  # tangent-arc-tangent around the sphere (shared/cases/paper.json)


def paper_problem() -> PlanningProblem:
    scene = Scene(
        workspace=Box(np.array([-35.0, -35, 540]), np.array([45.0, 45, 620])),
        spheres=(Sphere(np.array([5.0, 5, 580]), 7.5, "keep-out"),),
    )
    return PlanningProblem(scene, START, GOAL)


PROBLEM = paper_problem()


def chart_recheck(scene: Scene, ctx: Context, x: np.ndarray, step_mm: float = 0.05) -> None:
    """Dense re-check of configuration edges, rotations rebuilt here with scipy."""
    sv = StateValidator(scene)
    r_mm = ctx.rotation_metric_mm_per_rad
    for k in range(x.shape[0] - 1):
        a, b = x[k], x[k + 1]
        length = float(np.linalg.norm(b - a))
        n = max(2, int(np.ceil(length / step_mm)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        xs = a + t * (b - a)
        rel = Rotation.from_rotvec(xs[:, 3:] / r_mm).as_matrix()
        rot = START.rotation[None] @ rel
        pos = xs[:, :3]
        for sphere in scene.spheres:
            d = np.linalg.norm(pos - sphere.center_mm, axis=1)
            assert d.min() > sphere.radius_mm, f"edge {k} enters the sphere"
        check = sv.check(pos, rot)
        assert check.valid.all(), f"edge {k} invalid at t = {t[~check.valid][0]}"


def test_interpolate_mode_reproduces_the_position_only_planners_exactly():
    golden = json.loads(GOLDEN.read_text())["results"]
    for key, want in golden.items():
        name, seed = key.split("/")
        r = plan(PROBLEM, name, int(seed), postprocessing=PostprocessConfig())
        assert r.status.value == want["status"], key
        assert r.total_nodes == want["total_nodes"] and r.iterations == want["iterations"], key
        assert r.path_nodes == want["path_nodes"], key
        assert r.raw.path_length_mm == want["raw_length_mm"], key
        assert r.raw.rotation_deg == want["raw_rotation_deg"], key
        np.testing.assert_array_equal(r.raw.positions_mm, np.array(want["raw_positions_mm"]))
        # post-processing (via-point alternatives) may only shorten the old result
        assert r.path_length_mm <= want["path_length_mm"] + 1e-12, key
        assert r.path_length_mm >= OPTIMUM_MM, key


@pytest.mark.parametrize("orientation", ["interpolate", "plan"])
@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_every_returned_edge_passes_the_validator_and_ends_are_exact(name, orientation):
    ctx = Context(PROBLEM, CommonConfig(), orientation)
    for seed in (3, 4):
        r = plan(PROBLEM, name, seed, postprocessing=PostprocessConfig(), orientation=orientation)
        assert r.status is Status.EXACT, (name, orientation, seed, r.reason)
        for path in (r.raw, r.path):
            x = path.configurations
            assert x is not None and x.shape == (path.nodes, ctx.dim)
            assert ctx.motions_valid(x[:-1], x[1:]).all()
            np.testing.assert_array_equal(path.positions_mm[0], START.position_mm)
            np.testing.assert_array_equal(path.positions_mm[-1], GOAL.position_mm)
            np.testing.assert_array_equal(path.rotations[0], START.rotation)
            np.testing.assert_array_equal(path.rotations[-1], GOAL.rotation)
            assert path.path_length_mm >= OPTIMUM_MM - 1e-9
            if orientation == "plan":
                chart_recheck(PROBLEM.scene, ctx, x)


@settings(max_examples=12)
@given(seed=st.integers(0, 10_000), name=st.sampled_from(["improved-rrt-star", "rrt-connect"]))
def test_property_planned_orientation_paths_are_valid_and_exact_at_the_ends(seed, name):
    ctx = Context(PROBLEM, CommonConfig(), "plan")
    r = plan(PROBLEM, name, seed, postprocessing=PostprocessConfig(), orientation="plan")
    assert r.status is Status.EXACT, r.reason
    x = r.path.configurations
    assert ctx.motions_valid(x[:-1], x[1:]).all()
    np.testing.assert_array_equal(x[0], ctx.start_x)
    np.testing.assert_array_equal(x[-1], ctx.goal_x)
    np.testing.assert_array_equal(r.path.rotations[-1], GOAL.rotation)
    # reported length: translational, the rotation beside it
    p = r.path.positions_mm
    assert r.path_length_mm == pytest.approx(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    assert r.rotation_deg >= np.rad2deg(ctx.theta) - 1e-9


vec6 = st.lists(
    st.floats(-40.0, 40.0, allow_nan=False).map(lambda v: round(v, 6)), min_size=6, max_size=6
)


@given(a=vec6, b=vec6, c=vec6)
def test_property_6d_distance_is_a_metric(a, b, c):
    ctx = Context(PROBLEM, CommonConfig(), "plan")
    x, y, z = (np.array(v) for v in (a, b, c))
    dxy = float(ctx.metric(x, y))
    assert dxy >= 0.0 and float(ctx.metric(x, x)) == 0.0
    assert dxy == float(ctx.metric(y, x))
    assert float(ctx.metric(x, z)) <= dxy + float(ctx.metric(y, z)) + 1e-9
    if not np.array_equal(x, y):
        assert dxy > 0.0


rotvec = st.lists(st.floats(-1.7, 1.7, allow_nan=False), min_size=3, max_size=3)


@given(v0=rotvec, v1=rotvec)
def test_property_chart_motion_turns_at_most_the_rotation_vector_change(v0, v1):
    # the validator is told |dv| / r as a motion's angle: the arc swept must not exceed it
    a, b = np.array(v0), np.array(v1)
    t = np.linspace(0.0, 1.0, 400)[:, None]
    rots = Rotation.from_rotvec(a + t * (b - a))
    swept = float((rots[:-1].inv() * rots[1:]).magnitude().sum())
    assert swept <= float(np.linalg.norm(b - a)) * (1.0 + 1e-9) + 1e-12


def test_configuration_space_of_the_planned_mode():
    ctx = Context(PROBLEM, CommonConfig(), "plan")
    assert ctx.dim == 6 and ctx.rotation_metric_mm_per_rad == 10.0  # no fragment: default
    np.testing.assert_array_equal(ctx.start_x[3:], 0.0)
    assert np.linalg.norm(ctx.goal_x[3:]) == pytest.approx(10.0 * ctx.theta)
    _, r = ctx.poses(np.stack([ctx.start_x, ctx.goal_x]))
    np.testing.assert_array_equal(r[0], START.rotation)
    np.testing.assert_array_equal(r[1], GOAL.rotation)
    rng = np.random.default_rng(0)
    s = ctx.sample_uniform(rng, 500)
    assert s.shape == (500, 6)
    assert np.all(s >= ctx.low_x) and np.all(s <= ctx.high_x)
    assert np.all(np.linalg.norm(s[:, 3:], axis=1) / 10.0 < np.pi)
    # configurations on the interpolated orientation map back to the coupled poses
    q = ctx.configurations(np.array([[5.0, 5.0, 570.0]]))
    lam = Context(PROBLEM, CommonConfig()).progress(q[:, :3])
    _, rq = ctx.poses(q)
    np.testing.assert_allclose(
        rq[0], Context(PROBLEM, CommonConfig()).rotations(lam)[0], atol=1e-12
    )
    c = CommonConfig(rotation_metric_mm_per_rad=25.0)
    assert Context(PROBLEM, c, "plan").rotation_metric_mm_per_rad == 25.0


def test_rrt_star_radius_uses_the_d_ball():
    assert unit_ball_volume(2) == pytest.approx(np.pi)
    assert unit_ball_volume(3) == pytest.approx(4.0 * np.pi / 3.0)
    assert unit_ball_volume(6) == pytest.approx(np.pi**3 / 6.0)
    ctx = Context(PROBLEM, CommonConfig(), "plan")
    radii = [ctx.ball_radius(n, 1e3) for n in (10, 100, 1000, 10_000)]
    assert all(a > b for a, b in itertools.pairwise(radii))
    mu = float(np.prod(ctx.high_x - ctx.low_x))
    gam = 2.0 * (7.0 / 6.0) ** (1.0 / 6.0) * (mu / (np.pi**3 / 6.0)) ** (1.0 / 6.0)
    assert radii[2] == pytest.approx(gam * (np.log(1000) / 1000) ** (1.0 / 6.0))
    assert ctx.ball_radius(1000, 5.0) == min(5.0, radii[2])
    assert Context(PROBLEM, CommonConfig()).ball_radius(1000, 10.0) == 10.0


def test_orientation_errors_name_the_value_and_the_limit():
    with pytest.raises(InvalidInputError, match="orientation 'both'"):
        plan(PROBLEM, "prm", 0, orientation="both")
    turned = PlanningProblem(
        PROBLEM.scene,
        Pose.from_euler_deg([10, 10, 560], [0, 0, 0]),
        Pose.from_euler_deg([0, 0, 600], [150, 0, 0]),
    )
    with pytest.raises(InvalidInputError, match="rotation_margin_deg"):
        Context(turned, CommonConfig(rotation_margin_deg=30.0), "plan")
    with pytest.raises(InvalidInputError, match="rotation_metric_mm_per_rad"):
        CommonConfig(rotation_metric_mm_per_rad=0.0)
    ctx = Context(PROBLEM, CommonConfig(), "plan")
    with pytest.raises(TypeError):
        ctx.motions_valid(ctx.start_x, 0.0, ctx.goal_x, 1.0)


def test_legacy_motion_call_matches_the_configuration_call():
    ctx = Context(PROBLEM, CommonConfig())
    rng = np.random.default_rng(1)
    a, b = ctx.sample_uniform(rng, 40), ctx.sample_uniform(rng, 40)
    new = ctx.motions_valid(a, b)
    old = ctx.motions_valid(a, ctx.progress(a), b, ctx.progress(b))
    np.testing.assert_array_equal(new, old)
    assert new.any() and not new.all()


def test_pure_rotation_in_both_modes():
    a = Pose.from_euler_deg([20, 20, 600], [5, 0, 0])
    b = Pose.from_euler_deg([20, 20, 600], [0, 0, 0])
    for orientation in ("interpolate", "plan"):
        r = plan(
            PlanningProblem(PROBLEM.scene, a, b),
            "improved-rrt-star",
            0,
            postprocessing=PostprocessConfig(),
            orientation=orientation,
        )
        assert r.status is Status.EXACT and r.raw.nodes == 2
        for path in (r.raw, r.path):
            assert path.rotation_deg == pytest.approx(5.0)
            np.testing.assert_array_equal(path.rotations[0], a.rotation)
            np.testing.assert_array_equal(path.rotations[-1], b.rotation)
            np.testing.assert_array_equal(path.positions_mm[-1], b.position_mm)
