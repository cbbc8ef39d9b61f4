"""Cost cuts of the post-processing that must not change what it computes:
:func:`~planning.planners.postprocess.relax_many` (several paths relaxed in lockstep, one
batch of motions per half-sweep) gives every path exactly what relaxing it alone gives,
and the ``taut`` shortcut keeps every motion valid and never lengthens a path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planning.planners.postprocess as postprocess_module
from app.commands.bench_suite import load_scenario
from planning.planners import PostprocessConfig
from planning.planners.base import CommonConfig, Context, Tree
from planning.planners.postprocess import densify, relax, relax_many, shortcut, via_candidates
from planning.planners.rrt_star import _choose_parent_and_rewire

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


@pytest.fixture(scope="module")
def ctx() -> Context:
    sc = load_scenario(SUITE / "solid_fragment.json")
    return Context(sc.problem, CommonConfig(), "interpolate")


def _length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _around(ctx: Context, side: float, lift_mm: float, n: int) -> np.ndarray:
    """Start, ``n`` points on an arc 1.5-4 mm outside the fragment-grown keep-out
    (radius 12 mm about (2, 1)) on the ``side`` (+1: y > 1, -1: y < 1), lifted by
    ``lift_mm`` in the middle, goal: valid, slack, and taut in places after relaxing."""
    c = np.array([2.0, 1.0])
    ang = np.linspace(np.deg2rad(165.0), np.deg2rad(15.0), n)
    radius = 13.5 + 2.5 * np.sin(np.linspace(0.0, 3.0 * np.pi, n)) ** 2
    xy = c + radius[:, None] * np.column_stack([np.cos(ang), side * np.sin(ang)])
    z = 572.0 + lift_mm * np.sin(np.linspace(0.0, np.pi, n))
    return np.concatenate([ctx.start_mm[None], np.column_stack([xy, z]), ctx.goal_mm[None]])


@settings(max_examples=6, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from([1.0, -1.0]), st.floats(0.0, 8.0), st.integers(6, 14)),
        min_size=1,
        max_size=3,
    ),
    st.booleans(),
    st.booleans(),
)
def test_relax_many_equals_relax_one_by_one(ctx, specs, persist, coordinate_moves):
    paths = [_around(ctx, side, lift, n) for side, lift, n in specs]
    paths.append(ctx.start_mm[None] + np.zeros((2, 3)))  # a two-vertex path is kept as is
    for p in paths[:-1]:
        assert ctx.motions_valid(p[:-1], p[1:]).all()
    together = relax_many(ctx, paths, 25, 1e-3, coordinate_moves, persist)
    alone = [relax_many(ctx, [p], 25, 1e-3, coordinate_moves, persist)[0] for p in paths]
    assert len(together) == len(paths)
    for a, b, p in zip(together, alone, paths, strict=True):
        np.testing.assert_array_equal(a, b)
        assert a.shape == p.shape
    # relax is relax_many of one path, and it works
    one = relax(ctx, paths[0], 25, 1e-3, coordinate_moves, persist)
    np.testing.assert_array_equal(one, together[0])
    assert _length(together[0]) < _length(paths[0]) - 0.1


@settings(max_examples=8, deadline=None)
@given(st.sampled_from([1.0, -1.0]), st.floats(0.0, 8.0), st.integers(6, 14))
def test_taut_shortcut_is_valid_and_never_longer(ctx, side, lift_mm, n):
    p = relax(ctx, densify(_around(ctx, side, lift_mm, n), 0.5), 25, 1e-3)
    assert ctx.motions_valid(p[:-1], p[1:]).all()
    full = shortcut(ctx, p)
    taut = shortcut(ctx, p, True)
    np.testing.assert_array_equal(taut[[0, -1]], p[[0, -1]])
    assert ctx.motions_valid(taut[:-1], taut[1:]).all()
    # a subsequence of the input's vertices: never longer than it
    rows = {tuple(r) for r in p}
    assert all(tuple(r) in rows for r in taut)
    assert _length(taut) <= _length(p) + 1e-12
    assert taut.shape[0] < p.shape[0]
    # on a relaxed path it keeps at most a few vertices the full search drops
    assert _length(taut) <= _length(full) + 1e-3


def _old_choose_parent_and_rewire(ctx, tree, near, i_near, d, x_new):
    """The former rule, written out: every near node's motion checked in one batch."""
    ok = ctx.motions_valid(tree.pos[near], x_new)
    if not ok[near == i_near][0]:
        return -1, 0.0, near[:0]
    good = near[ok]
    via = tree.cost[good] + d[good]
    pick = int(np.argmin(via))
    best, best_cost = int(good[pick]), float(via[pick])
    rew = good[(good != best) & (best_cost + d[good] < tree.cost[good] - 1e-12)]
    return best, best_cost, rew


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 40), st.booleans())
def test_lazy_choose_parent_and_rewire_equals_checking_every_near_node(ctx, seed, n, ties):
    """Nodes scattered around the fragment-grown keep-out (some motions blocked),
    random costs (with ties when ``ties``): the lazy two-batch check gives the same
    parent, cost and rewired nodes as checking every near node."""
    rng = np.random.default_rng(seed)
    centre = np.array([2.0, 1.0, 572.0])
    tree = Tree(ctx, ctx.start_x)
    for _ in range(n):
        x = centre + rng.uniform([-20, -20, -8], [20, 20, 8])
        cost = float(np.round(rng.uniform(0, 30), 0 if ties else 12))
        tree.add(x, 0, cost)
    x_new = centre + rng.uniform([-16, -16, -4], [16, 16, 4])
    d = tree.distances(x_new)
    i_near = int(np.argmin(d))
    near = np.flatnonzero(d <= 10.0)
    if not np.any(near == i_near):
        near = np.append(near, i_near)
    want = _old_choose_parent_and_rewire(ctx, tree, near, i_near, d, x_new)
    got = _choose_parent_and_rewire(ctx, tree, near, i_near, d, x_new)
    assert got[0] == want[0] and got[1] == want[1]
    np.testing.assert_array_equal(got[2], want[2])


@settings(max_examples=10, deadline=None)
@given(st.sampled_from([1.0, -1.0]), st.floats(0.0, 8.0), st.integers(6, 14))
def test_via_candidates_do_not_depend_on_the_ranks_per_batch(ctx, side, lift_mm, n):
    """Several ranks of via points per validator call pick, per direction, the same
    first valid via point as one rank per call."""
    x = relax(ctx, _around(ctx, side, lift_mm, n), 25, 1e-3)
    cfg = PostprocessConfig()
    want = None
    for ranks in (1, 2, 3, 7):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(postprocess_module, "VIA_RANKS_PER_BATCH", ranks)
            got = via_candidates(ctx, x, cfg)
        if want is None:
            want = got
            assert len(want) >= 1
        assert len(got) == len(want)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)
