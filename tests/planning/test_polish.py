"""The post-processing polish (:func:`planning.planners.postprocess.straighten_coordinates`,
relaxation with coordinate moves) on the suite's solid-fragment scenario: a path taut
around the fragment-grown keep-out whose height dips cannot be straightened by whole
relaxation moves."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.commands.bench_suite import load_scenario
from planning.planners import PostprocessConfig, Status, plan
from planning.planners.base import CommonConfig, Context
from planning.planners.postprocess import densify, relax, straighten_coordinates

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


@pytest.fixture(scope="module")
def solid():
    return load_scenario(SUITE / "solid_fragment.json")


def _length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _dipped_arc(ctx: Context, dip_mm: float) -> np.ndarray:
    """Start, a polygon 0.6 mm outside the grown keep-out (radius 12 about (2, 1)) on
    the y > 1 side, goal; the polygon's height dips by ``dip_mm`` in the middle."""
    c = np.array([2.0, 1.0])
    ang = np.linspace(np.deg2rad(160.0), np.deg2rad(20.0), 15)
    xy = c + 12.6 * np.column_stack([np.cos(ang), np.sin(ang)])
    z = 572.0 - dip_mm * np.sin(np.linspace(0.0, np.pi, 15))
    arc = np.column_stack([xy, z])
    return np.concatenate([ctx.start_mm[None], arc, ctx.goal_mm[None]])


def test_straightening_removes_a_height_dip_and_keeps_validity(solid):
    ctx = Context(solid.problem, CommonConfig(), "interpolate")
    p = _dipped_arc(ctx, 4.0)
    assert ctx.motions_valid(p[:-1], p[1:]).all()
    q = straighten_coordinates(ctx, p)
    assert ctx.motions_valid(q[:-1], q[1:]).all()
    np.testing.assert_array_equal(q[[0, -1]], p[[0, -1]])
    np.testing.assert_allclose(q[:, 2], 572.0, atol=1e-9)  # start and goal at z = 572
    np.testing.assert_allclose(q[:, :2], p[:, :2])  # the way round is unchanged
    assert _length(q) < _length(p) - 0.1
    # whole-vertex relaxation alone leaves most of the dip (its moves point inwards)
    r = relax(ctx, p, 25, 1e-3)
    assert float(572.0 - r[:, 2].min()) > 1.0


@settings(max_examples=10, deadline=None)
@given(st.floats(0.0, 6.0))
def test_polish_moves_never_lengthen(dip_mm):
    scenario = load_scenario(SUITE / "solid_fragment.json")
    ctx = Context(scenario.problem, CommonConfig(), "interpolate")
    p = _dipped_arc(ctx, dip_mm)
    q = straighten_coordinates(ctx, p)
    assert _length(q) <= _length(p) + 1e-12
    r = relax(ctx, q, 5, 1e-3, coordinate_moves=True)
    assert _length(r) <= _length(q) + 1e-12
    assert ctx.motions_valid(r[:-1], r[1:]).all()


def test_polish_shortens_the_post_processed_solid_fragment_path(solid):
    # seed 1 was 1.018 x the optimum before the polish (a 4 mm height dip)
    with_polish = plan(solid.problem, "improved-rrt-star", 1, postprocessing=PostprocessConfig())
    without = plan(
        solid.problem,
        "improved-rrt-star",
        1,
        postprocessing=dataclasses.replace(PostprocessConfig(), polish=False),
    )
    assert with_polish.status is Status.EXACT and without.status is Status.EXACT
    assert with_polish.path_length_mm <= without.path_length_mm
    assert with_polish.path_length_mm >= solid.lower_mm
    assert with_polish.path_length_mm <= 1.01 * solid.lower_mm
    x = with_polish.path.configurations
    ctx = Context(solid.problem, CommonConfig(), "interpolate")
    assert ctx.motions_valid(x[:-1], x[1:]).all()


def test_persistent_relaxation_does_not_stop_at_a_blocked_via_vertex(solid):
    # a via candidate far out on the short side: its vertex's first moves (halfway to
    # the ends' midpoint) enter the grown keep-out, so the first sweep gains nothing
    ctx = Context(solid.problem, CommonConfig(), "interpolate")
    via = np.array([-0.236, 16.216, 557.73])
    p = densify(np.stack([ctx.start_mm, via, ctx.goal_mm]), 0.5)
    assert ctx.motions_valid(p[:-1], p[1:]).all()
    plain = relax(ctx, p, 25, 1e-3)
    assert _length(plain) == pytest.approx(_length(p), abs=1e-3)
    kept = relax(ctx, p, 25, 1e-3, persist=True)
    assert _length(kept) < _length(p) - 0.5
    assert ctx.motions_valid(kept[:-1], kept[1:]).all()
    np.testing.assert_array_equal(kept[[0, -1]], p[[0, -1]])
