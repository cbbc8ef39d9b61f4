"""A start or goal that no interpolated path can leave or reach is answered at once.

In orientation "interpolate" the rotation is a function of the position, so the states
about an end are positions: :meth:`planning.planners.base.Context.blocked_end` checks
evenly spread positions on a small sphere about each end, and :func:`planning.planners.plan`
answers APPROXIMATE (the start alone) with the reason when none is valid, instead of
searching until the attempt budget or the time limit runs out. These tests hold it to the
cases it is for (``examples/docking_6dof_case.json``, ``benchmarks/suite/sixdof_tilt.json``),
check the claim on denser samples, and check that no case of the repository is stopped by it.
"""

from __future__ import annotations

import dataclasses
import glob
from pathlib import Path

import numpy as np
import pytest

from app.commands.bench_suite import load_scenario
from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.planners import PLANNERS, PostprocessConfig, Status, plan
from planning.planners.base import BLOCKED_SPHERE_MM, CommonConfig, Context
from planning.scene import PlanningProblem

ROOT = Path(__file__).resolve().parents[2]


def _problems() -> dict[str, PlanningProblem]:
    out = {}
    for f in sorted(glob.glob(str(ROOT / "examples" / "*.json"))):
        out[Path(f).stem] = problem_from_case(load_case(f))
    out["mesh_fragment"] = problem_from_case(load_case(ROOT / "examples/mesh_fragment/case.json"))
    for f in sorted(glob.glob(str(ROOT / "benchmarks" / "suite" / "*.json"))):
        out["suite " + Path(f).stem] = load_scenario(Path(f)).problem
    return out


PROBLEMS = _problems()
BLOCKED = {"docking_6dof_case", "suite sixdof_tilt"}
"""The cases made so that the interpolated rotation cannot dock (the goal's side)."""


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_only_the_cases_made_for_it_are_blocked(name: str) -> None:
    problem = PROBLEMS[name]
    why = Context(problem, CommonConfig(), "interpolate").blocked_end()
    if name in BLOCKED:
        assert why is not None and why.startswith("the goal is blocked")
        assert "orientation 'plan'" in why
    else:
        assert why is None
    # the planned rotation is free: never blocked
    if problem.scene.fragment is not None:
        assert Context(problem, CommonConfig(), "plan").blocked_end() is None


@pytest.mark.parametrize("name", sorted(BLOCKED))
def test_the_blocked_goal_has_no_valid_state_nearby_on_denser_samples(name: str) -> None:
    # 4000 random positions within 0.05-2 mm of the goal (not the sphere's lattice):
    # none valid, while with the goal's own rotation (the planned orientation) some are
    problem = PROBLEMS[name]
    ctx = Context(problem, CommonConfig(), "interpolate")
    rng = np.random.default_rng(3)
    d = rng.normal(size=(4000, 3))
    d *= (rng.uniform(0.05, 2.0, 4000) / np.linalg.norm(d, axis=1))[:, None]
    assert not ctx.states_valid(ctx.goal_mm + d).any()
    planned = Context(problem, CommonConfig(), "plan")
    x = np.column_stack([planned.goal_mm + d, np.broadcast_to(planned.goal_x[3:], (4000, 3))])
    assert planned.states_valid(x).any()


def test_a_docked_goal_with_a_free_side_is_not_blocked() -> None:
    # the bayonet docks: about a quarter of the sphere's positions are valid (the side
    # away from the bone), so the search runs and finds the goal
    problem = PROBLEMS["docking_bayonet"]
    ctx = Context(problem, CommonConfig(), "interpolate")
    from planning.planners.base import _BLOCKED_SPHERE

    ok = ctx.states_valid(ctx.goal_mm + BLOCKED_SPHERE_MM * _BLOCKED_SPHERE)
    assert 0.1 < ok.mean() < 0.5
    assert ctx.blocked_end() is None


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_every_planner_answers_a_blocked_goal_at_once(name: str) -> None:
    problem = PROBLEMS["docking_6dof_case"]
    r = plan(problem, name, 0, postprocessing=PostprocessConfig())
    assert r.status is Status.APPROXIMATE and r.iterations == 0
    assert r.reason.startswith("the goal is blocked in orientation 'interpolate'")
    assert r.path is not None and r.path.positions_mm.shape == (1, 3)
    np.testing.assert_array_equal(r.path.positions_mm[0], problem.start.position_mm)
    assert not r.solved


def test_a_blocked_start_is_named() -> None:
    # the same case backwards: the fragment cannot leave its docked pose turning as the
    # interpolated rotation would
    p = PROBLEMS["docking_6dof_case"]
    back = dataclasses.replace(p, start=p.goal, goal=p.start)
    why = Context(back, CommonConfig(), "interpolate").blocked_end()
    assert why is not None and why.startswith("the start is blocked")
    r = plan(back, "improved-rrt-star", 0)
    assert r.status is Status.APPROXIMATE and r.reason == why


def test_ends_closer_than_the_sphere_are_never_blocked() -> None:
    p = PROBLEMS["docking_6dof_case"]
    near = dataclasses.replace(
        p,
        goal=dataclasses.replace(
            p.start, position_mm=p.start.position_mm + np.array([0.0, 0.0, 0.15])
        ),
    )
    assert Context(near, CommonConfig(), "interpolate").blocked_end() is None


def test_the_last_round_and_the_direct_motion_keep_an_end_open(monkeypatch) -> None:
    """Only a wedge 0.5 deg thick beyond the start's plane normal to the axis valid (a thin
    region the lattices miss): the last round's rings find it; the plane itself (the
    sliding contact of the docked cases) is not sampled; nothing valid but the direct
    motion: not blocked either; nothing at all: blocked."""
    p = PROBLEMS["suite paper"]
    ctx = Context(p, CommonConfig(), "interpolate")
    axis = (ctx.goal_mm - ctx.start_mm) / np.linalg.norm(ctx.goal_mm - ctx.start_mm)
    dense = ctx._blocked_dense()
    np.testing.assert_allclose(np.linalg.norm(dense, axis=1), 1.0, atol=1e-12)
    from planning.planners.base import BLOCKED_DENSE, BLOCKED_RING_ELEVATIONS_DEG

    rings = dense[BLOCKED_DENSE:].reshape(len(BLOCKED_RING_ELEVATIONS_DEG), 360, 3)
    elevation = np.degrees(np.arcsin(np.clip(rings @ axis, -1.0, 1.0)))
    want = np.broadcast_to(np.array(BLOCKED_RING_ELEVATIONS_DEG)[:, None], elevation.shape)
    np.testing.assert_allclose(elevation, want, atol=1e-9)
    assert min(abs(e) for e in BLOCKED_RING_ELEVATIONS_DEG) >= 0.25  # the plane left out

    def wedge(lo_deg: float, hi_deg: float):
        def valid(self, x):
            # the goal's sphere is free; about the start only the wedge
            u = np.asarray(x, dtype=float) - ctx.start_mm
            far = np.linalg.norm(u, axis=1) > 1.0
            u /= np.linalg.norm(u, axis=1)[:, None]
            el = -np.degrees(np.arcsin(np.clip(u @ axis, -1.0, 1.0)))  # beyond the start
            return far | ((el > lo_deg) & (el < hi_deg))

        return valid

    monkeypatch.setattr(Context, "motions_valid", lambda self, a, b: np.array([False]))
    monkeypatch.setattr(Context, "states_valid", wedge(0.0, 0.5))
    assert ctx.blocked_end() is None
    monkeypatch.setattr(Context, "states_valid", wedge(-1e-4, 1e-4))  # only the plane
    why = ctx.blocked_end()
    assert why is not None and why.startswith("the start is blocked")
    assert f"{50 + 400 + 2000 + 6 * 360} positions" in why
    monkeypatch.setattr(Context, "states_valid", lambda self, x: np.zeros(len(x), dtype=bool))
    monkeypatch.setattr(Context, "motions_valid", lambda self, a, b: np.array([True]))
    assert ctx.blocked_end() is None
