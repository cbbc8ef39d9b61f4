"""Near a dock point with a bone safety distance the planner's motion check proves the
tapered margin between its samples (``MotionValidator._cones``), so a motion it accepts
holds the margin at dense samples; before, such motions were judged at their grid
samples only, and on ``examples/docking_bayonet.json`` 4 of 5 seeds planned paths that the
smoothing's 0.1 mm samples and the certificate refused (2e-4 to 0.04 mm inside)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.schemas.case import CaseSpec
from app.services.cases import problem_from_case
from planning.certify import scene_state_margins
from planning.planners.base import CommonConfig, Context
from planning.scene import docking_problem

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def bayonet() -> Context:
    case = CaseSpec.model_validate(
        json.loads((EXAMPLES / "docking_bayonet.json").read_text(encoding="utf-8"))
    )
    p = problem_from_case(case)
    assert p.scene.bone is not None and p.scene.bone.safety_distance_mm > 0.0
    return Context(docking_problem(p.scene, p.start, p.goal), CommonConfig(), "interpolate")


def _dense_ok(ctx: Context, a: np.ndarray, b: np.ndarray, n: int = 400) -> bool:
    """Every one of ``n + 1`` samples of ``a -> b`` passes the state validator."""
    f = np.linspace(0.0, 1.0, n + 1)[:, None]
    return bool(ctx.states_valid(a[None] + f * (b - a)[None]).all())


def test_accepted_motions_near_the_dock_hold_the_margin_at_dense_samples(bayonet):
    ctx = bayonet
    rng = np.random.default_rng(7)
    goal = ctx.goal_x
    # pairs of valid states within 3 mm of the goal's dock point, below and beside it
    pts = goal + rng.uniform([-3.0, -3.0, -3.0], [3.0, 3.0, 0.2], size=(4000, 3))
    ok = ctx.states_valid(pts)
    pts = pts[ok]
    # ends pulled onto the taper: the valid point nearest each along the line to the goal
    a = pts[: len(pts) // 2]
    b = pts[len(pts) // 2 : 2 * (len(pts) // 2)]
    accepted = ctx.motions_valid(a, b)
    assert accepted.sum() > 50  # the check is exercised
    bad = [i for i in np.flatnonzero(accepted) if not _dense_ok(ctx, a[i], b[i])]
    assert not bad, f"{len(bad)} accepted motions leave the margin between samples"


def _taut(ctx: Context, xy: np.ndarray) -> np.ndarray:
    """``(N, 3)`` points at the given ``(N, 2)`` horizontal offsets from the goal, each
    bisected upwards (towards the bone's end face) onto the margin's boundary."""
    goal = ctx.goal_x
    lo = np.column_stack([goal[0] + xy[:, 0], goal[1] + xy[:, 1], np.full(len(xy), goal[2] - 3.0)])
    hi = lo.copy()
    hi[:, 2] = goal[2] + 0.5
    assert ctx.states_valid(lo).all()
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        v = ctx.states_valid(mid)
        lo[v], hi[~v] = mid[v], mid[~v]
    return lo


def test_taut_motions_across_the_taper_are_refused_or_hold(bayonet):
    """Ends on the margin's boundary (a post-processed path's shape), 0.2-0.45 mm apart
    (shorter than the 0.5 mm grid step), on both sides of the taper zone's edge
    (``sd / DOCKING_TAPER`` = 1 mm from the dock point), where the required margin
    ``min(sd, T d)`` has its kink: a chord there runs inside the margin. Accepted ones
    must hold at dense samples; on the former rule 0.02-0.04 mm dips were accepted."""
    ctx = bayonet
    rng = np.random.default_rng(3)
    r = rng.uniform(0.5, 1.6, size=300)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=300)
    step = rng.uniform(0.2, 0.45, size=300)
    turn = rng.uniform(-0.6, 0.6, size=300)
    xy_a = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    xy_b = xy_a + step[:, None] * np.column_stack([np.cos(phi + turn), np.sin(phi + turn)])
    a, b = _taut(ctx, xy_a), _taut(ctx, xy_b)
    dips = [i for i in range(len(a)) if not _dense_ok(ctx, a[i], b[i], 200)]
    assert len(dips) > 20  # the chords do cut into the margin: the case is exercised
    accepted = ctx.motions_valid(a, b)
    bad = [i for i in np.flatnonzero(accepted) if not _dense_ok(ctx, a[i], b[i], 200)]
    assert not bad, f"{len(bad)} of {int(accepted.sum())} accepted taut motions dip below"


def test_docking_contact_at_the_dock_point_is_still_allowed(bayonet):
    """The straight approach into contact at the goal (its dock point) passes."""
    ctx = bayonet
    normal = np.array([0.0, 0.0, -1.0])
    for back_mm in (0.3, 1.0, 3.0):
        a = ctx.goal_x + back_mm * normal
        assert ctx.states_valid(a[None])[0]
        assert ctx.motions_valid(a, ctx.goal_x)[0]
    margins = scene_state_margins(ctx.problem.scene)
    m = margins(ctx.goal_x[None], ctx.poses(ctx.goal_x[None])[1])["bone_clearance"]
    assert abs(float(m[0])) < 1e-3  # the goal is in contact
