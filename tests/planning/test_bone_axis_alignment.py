"""Swinging a docked 6-DOF path about the bone axis (sixdof_polish.bone_axis_aligned)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from app.schemas.case import validate_case
from app.services.cases import problem_from_case
from planning.planners.base import CommonConfig, Context
from planning.planners.sixdof_polish import (
    align_about_bone_axis,
    bone_axis_aligned,
    path_length,
    polish_docked,
)
from planning.validity import MARGIN_COLUMNS

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"
BONE = MARGIN_COLUMNS.index("bone_clearance_mm")


def _dock() -> Context:
    data = json.loads((SUITE / "sixdof_dock.json").read_text(encoding="utf-8"))
    problem = problem_from_case(validate_case(data["case"], reachability=False))
    return Context(problem, CommonConfig(), "plan")


CTX = _dock()

# sixdof_dock, seed 17 of the former post-processing: the path passes the bone's rim
# 15 deg round from the start's azimuth and is stuck there (34.307 mm; the seeds that
# pass in the plane of the start and the bone axis end at 32.9-33.3 mm)
WOUND = np.array(
    [
        [23.0, 0.0, 612.0, 0.0, 0.0, 0.0],
        [19.4817419146084, 5.214886110024513, 600.0197266541651, -2.0549608442700875, 0.0, 0.0],
        [18.282534540663846, 4.912087901015208, 599.8610520683341, -2.06214187099893, 0.0, 0.0],
        [0.0, 0.0, 599.99, 0.0, 0.0, 0.0],
        [0.0, 0.0, 600.0, 0.0, 0.0, 0.0],
    ]
)
WOUND[1, 4:] = [-0.3623450411442625, -3.4474827796267915]
WOUND[2, 4:] = [-0.363611249905746, -3.4595299512586757]
WOUND[-2:, 3:] = CTX.goal_x[3:]
WOUND[-1, :3] = CTX.goal_mm


def _bone_clearance(ctx: Context, x: np.ndarray) -> np.ndarray:
    return ctx.validator.states.margins(*ctx.poses(x))[:, BONE]


@settings(max_examples=60, deadline=None)
@given(
    rho=st.floats(12.0, 30.0),
    phi_deg=st.floats(-60.0, 60.0),
    dz=st.floats(-3.0, 2.0),
    v=st.lists(st.floats(-4.0, 4.0), min_size=3, max_size=3),
)
def test_the_swing_keeps_the_bone_clearance_height_and_distance_from_the_axis(rho, phi_deg, dz, v):
    assume(abs(phi_deg) > 1e-6)
    phi = np.deg2rad(phi_deg)
    mid = np.array([rho * np.cos(phi), rho * np.sin(phi), 600.0 + dz, *v])
    x = np.stack([WOUND[0], mid, WOUND[-2], WOUND[-1]])
    q = bone_axis_aligned(CTX, x)
    assert q is not None
    # the moved vertex lies in the plane of the start and the bone axis (azimuth 0),
    # at the same height and distance from the axis; the others are kept bit for bit
    assert abs(q[1, 1]) < 1e-9 and q[1, 0] > 0.0
    assert np.isclose(np.hypot(q[1, 0], q[1, 1]), rho, atol=1e-9) and q[1, 2] == mid[2]
    assert np.array_equal(q[[0, 2, 3]], x[[0, 2, 3]])
    # the fragment's axis is the original's turned about the bone axis by -phi ...
    _, r0 = CTX.poses(x[1:2])
    _, r1 = CTX.poses(q[1:2])
    c, s = np.cos(-phi), np.sin(-phi)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(r1[0][:, 2], turn @ r0[0][:, 2], atol=1e-9)
    # ... by the shortest swing (no twist added): the rotation moves by at most the
    # angle between the two axes
    rel = r0[0].T @ r1[0]
    moved = np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0))
    between = np.arccos(np.clip(r0[0][:, 2] @ r1[0][:, 2], -1.0, 1.0))
    assert moved <= between + 1e-7
    # so the fragment-bone clearance is the same (the validator's figure is a lower
    # bound, tight near contact, loose deep inside the bone)
    before = _bone_clearance(CTX, x[1:2])[0]
    if before > -0.05:
        assert abs(_bone_clearance(CTX, q[1:2])[0] - before) < 1e-5


def test_a_path_wound_round_the_bone_is_swung_into_the_plane_and_stays_valid():
    ctx = _dock()
    assert ctx.motions_valid(WOUND[:-1], WOUND[1:]).all()
    q = align_about_bone_axis(ctx, WOUND)
    assert np.all(np.abs(q[1:3, 1]) < 1e-9)
    assert ctx.motions_valid(q[:-1], q[1:]).all()
    # 1.2 mm shorter; the docking tail (pure translation along the normal) as it was
    assert path_length(q) < path_length(WOUND) - 1.0
    assert np.array_equal(q[-2:], WOUND[-2:])
    # the polish starts from it: the former stuck path now ends within the best seeds'
    y = polish_docked(ctx, WOUND)
    assert ctx.motions_valid(y[:-1], y[1:]).all()
    assert path_length(y) <= path_length(q) < 33.2


def test_no_swing_without_a_bone_a_cylinder_fragment_or_in_interpolate():
    assert bone_axis_aligned(Context(CTX.problem, CommonConfig(), "interpolate"), WOUND) is None
    data = json.loads((SUITE / "paper.json").read_text(encoding="utf-8"))
    paper = Context(
        problem_from_case(validate_case(data["case"], reachability=False)), CommonConfig(), "plan"
    )
    assert paper.problem.scene.bone is None
    q = np.stack([paper.start_x, 0.5 * (paper.start_x + paper.goal_x), paper.goal_x])
    assert bone_axis_aligned(paper, q) is None
    # a path already in the plane: nothing moves
    flat = np.array(WOUND)
    flat[1:3, 1] = 0.0
    assert bone_axis_aligned(CTX, flat) is None
    assert np.array_equal(align_about_bone_axis(CTX, flat), flat)
