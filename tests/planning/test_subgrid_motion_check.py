"""Halving below the resolution (:meth:`planning.validity.MotionValidator._grid_ok`).

A grid step whose only failing cone is the fragment-bone clearance is
halved up to ``subgrid_depth`` times. These tests hold the rule to what it promises on
``sixdof_tilt`` (the fragment turning while its rim slides along the bone's end face):
it accepts near-contact turning motions the plain grid refuses, it accepts everything
the plain grid accepts, what it accepts is clear at dense samples, and its cost stays
within the stated bound.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from tilt_support import PROBLEM, R_MM, count_margin_calls, dense_ok, on_curve

from planning import validity
from planning.planners.base import CommonConfig, Context
from planning.validity import SUBGRID_DEPTH


def _ctx(depth: int = SUBGRID_DEPTH) -> Context:
    ctx = Context(PROBLEM, CommonConfig(), "plan")
    ctx.validator.subgrid_depth = depth
    return ctx


def test_near_contact_turning_is_accepted_where_the_grid_alone_refuses_it():
    # chords of 1 mm in u, 0.02 mm under the contact curve (clearance >= 0.02 minus the
    # sagitta, < 0.004 mm): turning 5.7 deg per mm, the 0.5 deg grid's cone needs 0.27 mm
    u = np.linspace(0.5, 6.5, 13)
    x = on_curve(u, 0.02)
    ctx, plain = _ctx(), _ctx(0)
    assert ctx.motions_valid(x[:-1], x[1:]).all()
    assert not plain.motions_valid(x[:-1], x[1:]).any()
    # and they are clear where it matters: densely sampled
    assert all(dense_ok(ctx, a, b) for a, b in pairwise(x))
    # into the bone: refused by both (the chord of the curve itself lies above it)
    y = on_curve(u, 0.0)
    y[:, 2] += 0.01
    assert not ctx.motions_valid(y[:-1], y[1:]).any()


@settings(max_examples=40, deadline=None)
@given(
    u0=st.floats(0.0, 6.9),
    du=st.floats(-3.0, 3.0),
    below0=st.floats(-0.02, 0.3),
    below1=st.floats(-0.02, 0.3),
    y=st.floats(-0.9, 0.9),
)
def test_halving_accepts_a_superset_soundly_within_its_cost_bound(u0, du, below0, below1, y):
    a = on_curve(np.array([u0]), below0, y)[0]
    b = on_curve(np.array([min(max(u0 + du, 0.0), 6.98)]), below1, y)[0]
    ctx, plain = _ctx(), _ctx(0)
    got = bool(ctx.motions_valid(a, b)[0])
    states = ctx.validator.states_checked
    want = bool(plain.motions_valid(a, b)[0])
    assert got or not want  # everything the plain grid accepts
    if got:
        assert dense_ok(ctx, a, b)
    # cost: at most 2**depth - 1 extra states per grid step (the ends and the grid
    # states are the plain rule's, which the coarse-to-fine order may skip)
    dv = float(np.linalg.norm(b[3:] - a[3:])) / R_MM
    steps = max(np.ceil(np.linalg.norm(b[:3] - a[:3]) / 0.5), np.ceil(dv / np.deg2rad(0.5)), 1.0)
    grid = steps + 1
    assert states <= grid + (2**SUBGRID_DEPTH - 1) * steps


@settings(max_examples=30, deadline=None)
@given(
    u0=st.floats(0.0, 6.9),
    du=st.floats(-3.0, 3.0),
    below0=st.floats(-0.02, 0.3),
    below1=st.floats(-0.02, 0.3),
    levels=st.integers(2, 4),
)
def test_halving_levels_per_batch_decide_as_level_by_level(u0, du, below0, below1, levels):
    # a batch of chords near the contact curve, checked with the halving evaluated one
    # level per batch of states and several levels per batch: the same verdicts, no
    # more batches
    us = np.clip(u0 + du * np.linspace(0.0, 1.0, 6), 0.0, 6.98)
    a = on_curve(us[:-1], below0)
    b = on_curve(us[1:], below1)
    outcomes, calls = [], []
    for k in (1, levels):
        ctx = _ctx()
        count = count_margin_calls(ctx)
        old = validity.HALVING_LEVELS
        validity.HALVING_LEVELS = k
        try:
            outcomes.append(ctx.motions_valid(a, b))
        finally:
            validity.HALVING_LEVELS = old
        calls.append(count[0])
    np.testing.assert_array_equal(outcomes[0], outcomes[1])
    assert calls[1] <= calls[0]


def test_two_levels_per_batch_take_fewer_batches_near_contact(monkeypatch):
    us = 1.0 + 2.0 * np.linspace(0.0, 1.0, 6)
    a, b = on_curve(us[:-1], 0.02), on_curve(us[1:], 0.05)
    calls = {}
    for k in (1, 2):
        monkeypatch.setattr(validity, "HALVING_LEVELS", k)
        ctx = _ctx()
        count = count_margin_calls(ctx)
        assert ctx.motions_valid(a, b).all()
        calls[k] = count[0]
    assert calls[2] < calls[1]  # measured: 4 batches instead of 5
