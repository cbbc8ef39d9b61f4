"""6-DOF polish of docked paths (planning/planners/sixdof_polish.py)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.schemas.case import validate_case
from app.services.cases import problem_from_case
from planning.benchmark import RunRecord, configuration_length_mm
from planning.planners.base import CommonConfig, Context
from planning.planners.postprocess import docking_direction
from planning.planners.sixdof_polish import MIN_TAIL_MM, path_length, polish_docked

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


def _scenario(name: str):
    data = json.loads((SUITE / f"{name}.json").read_text(encoding="utf-8"))
    return data["suite"], problem_from_case(validate_case(data["case"], reachability=False))


def _tailed(ctx: Context, tail_mm: float) -> np.ndarray:
    """The shape the post-processing leaves on the tilt dock: down 0.5 mm (clear of the
    face), turn while rising to ``tail_mm`` below it, a pure translation into contact."""
    w = np.concatenate([ctx.goal_mm + tail_mm * docking_direction(ctx), ctx.goal_x[3:]])
    down = ctx.start_x - np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    return np.stack([ctx.start_x, down, w, ctx.goal_x])


def test_polish_shortens_a_docked_path_keeps_it_valid_and_ends_with_a_translation(monkeypatch):
    import planning.planners.sixdof_polish as sp

    monkeypatch.setattr(sp, "EDGE_SCHEDULE_MM", (1.0,))  # the coarse level only: fast
    suite, problem = _scenario("sixdof_tilt")
    ctx = Context(problem, CommonConfig(), "plan")
    normal = docking_direction(ctx)
    assert normal is not None and normal[2] < -0.99  # out of contact: straight down
    x = _tailed(ctx, 2.0)
    assert ctx.motions_valid(x[:-1], x[1:]).all()
    y = polish_docked(ctx, x)
    # same ends, every edge valid, shorter, but never below the exact optimum
    assert np.array_equal(y[0], x[0]) and np.array_equal(y[-1], x[-1])
    assert ctx.motions_valid(y[:-1], y[1:]).all()
    assert suite["lower_mm"] <= path_length(y) < path_length(x) - 0.3
    # the final edge is a pure translation along the contact normal, >= MIN_TAIL_MM
    assert np.array_equal(y[-2, 3:], y[-1, 3:])
    d = y[-2, :3] - y[-1, :3]
    assert float(d @ normal) >= MIN_TAIL_MM - 1e-12
    assert np.linalg.norm(d - (d @ normal) * normal) < 1e-9


def test_polish_leaves_other_paths_alone():
    _, problem = _scenario("sixdof_tilt")
    ctx = Context(problem, CommonConfig(), "plan")
    x = _tailed(ctx, 2.0)
    turned = x.copy()
    turned[2, 3:] *= 0.5  # the last edge turns: no docking tail
    assert np.array_equal(polish_docked(ctx, turned), turned)
    coupled = Context(problem, CommonConfig(), "interpolate")
    p = np.stack([problem.start.position_mm, problem.goal.position_mm])
    assert np.array_equal(polish_docked(coupled, p), p)
    # not docked (the paper case: no bone): unchanged
    _, paper = _scenario("paper")
    c = Context(paper, CommonConfig(), "plan")
    q = np.stack([c.start_x, 0.5 * (c.start_x + c.goal_x), c.goal_x])
    assert np.array_equal(polish_docked(c, q), q)


def test_suite_ratio_uses_the_configuration_metric_where_the_scenario_says_so():
    from planning.benchmark import Scenario, below_lower_bound, suite_row, summarize

    suite, problem = _scenario("sixdof_tilt")
    ctx = Context(problem, CommonConfig(), "plan")
    x = _tailed(ctx, 2.0)
    path = ctx.summary(x)
    metric = configuration_length_mm(path)
    assert metric == pytest.approx(path_length(x), abs=1e-12)
    assert metric > path.path_length_mm  # the rotation counts
    assert np.isnan(configuration_length_mm(None))
    # the OMPL peers' figure, from the poses in the same chart, agrees
    from planning.benchmark import chart_length_mm

    assert chart_length_mm(path, problem.start.rotation, 10.0) == pytest.approx(metric, abs=1e-9)
    sc = Scenario(
        "sixdof_tilt",
        problem,
        suite["lower_mm"],
        suite["upper_mm"],
        True,
        "plan",
        10.0,
        metric="configuration",
    )
    ok = RunRecord(
        "x",
        0,
        "exact",
        11.0,
        path.path_length_mm,
        40.0,
        3,
        9,
        1.0,
        1.0,
        1,
        1,
        metric_length_mm=11.0,
        postprocessed_metric_length_mm=metric,
    )
    # translationally below the optimum, but not in the metric the bracket bounds
    assert path.path_length_mm < sc.lower_mm and not below_lower_bound(sc, ok)
    row = suite_row(sc, summarize("x", "x", "hexaplan", [ok]), [ok])
    assert row.metric == "configuration"
    assert row.mean_ratio == pytest.approx(metric / sc.lower_mm)
    bad = RunRecord(
        "x",
        1,
        "exact",
        11.0,
        11.0,
        40.0,
        3,
        9,
        1.0,
        1.0,
        1,
        1,
        metric_length_mm=11.0,
        postprocessed_metric_length_mm=sc.lower_mm - 1e-6,
    )
    assert below_lower_bound(sc, bad)
    with pytest.raises(ValueError, match="metric"):
        Scenario("s", problem, 1.0, 2.0, False, "plan", metric="angular")


def test_polish_reaches_the_contact_curve_of_the_tilt_optimum():
    """The tilt dock's exact optimum slides along the contact curve: the polish of a
    coarse docked path ends within 0.2 % of it (never below), every edge valid."""
    suite, problem = _scenario("sixdof_tilt")
    ctx = Context(problem, CommonConfig(), "plan")
    normal = docking_direction(ctx)
    x = _tailed(ctx, 2.0)
    y = polish_docked(ctx, x)
    assert suite["lower_mm"] <= path_length(y) <= 1.002 * suite["optimum_mm"]
    assert ctx.motions_valid(y[:-1], y[1:]).all()
    d = y[-2, :3] - y[-1, :3]
    assert np.array_equal(y[-2, 3:], y[-1, 3:])
    assert MIN_TAIL_MM - 1e-12 <= float(d @ normal) < 0.1


def test_polish_keeps_to_the_context_deadline():
    _, problem = _scenario("sixdof_tilt")
    ctx = Context(problem, CommonConfig(), "plan")
    x = _tailed(ctx, 2.0)
    ctx.deadline = ctx.t0  # already past: the input as it is
    assert np.array_equal(polish_docked(ctx, x), x)
    # a deadline that passes during the first level: a valid path, never longer
    ctx = Context(problem, CommonConfig(), "plan")
    polls = {"n": 0}

    def timed_out() -> bool:
        polls["n"] += 1
        return polls["n"] > 2

    ctx.timed_out = timed_out  # type: ignore[method-assign]
    y = polish_docked(ctx, x)
    assert path_length(y) <= path_length(x)
    assert ctx.motions_valid(y[:-1], y[1:]).all()


class _Halfspace:
    """A stand-in context: a motion is valid iff each end is off the line ``x = 0`` or
    has ``z <= limit - 1`` (the valid fractions of a move from ``z = -1`` up by 1 are
    those up to ``limit``)."""

    def __init__(self, limit: float) -> None:
        self.limit = limit
        self.calls = 0

    def _ok(self, e: np.ndarray) -> np.ndarray:
        return np.asarray((e[:, 0] != 0.0) | (e[:, 2] <= self.limit - 1.0))

    def motions_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.asarray(self._ok(a) & self._ok(b))

    def timed_out(self) -> bool:
        return False


@settings(max_examples=60, deadline=None)
@given(limit=st.floats(-0.5, 1.5), half_mm=st.floats(0.1, 3.0), free=st.booleans())
def test_line_search_takes_the_largest_valid_fraction_in_two_batches(limit, half_mm, free):
    from planning.planners.sixdof_polish import FRACTIONS, _line_search

    # v below the midpoint of a and b: moving up towards it shortens the two edges
    a = np.array([[-half_mm, 0.0, 0.0]])
    b = np.array([[half_mm, 0.0, 0.0]])
    v = np.array([[0.0, 0.0, -1.0]])
    target = 0.5 * (a + b)
    ctx = _Halfspace(limit)
    f = _line_search(ctx, a, v, target, b, np.array([free]))  # type: ignore[arg-type]
    candidate_z = -1.0 + FRACTIONS
    fits = FRACTIONS[candidate_z <= limit - 1.0]
    assert f[0] == (float(fits.max()) if fits.size else 0.0)
    # a row near contact: every fraction in one call; a free row: its full move first,
    # the smaller fractions in a second call only when the full move fails
    assert ctx.calls == (2 if free and f[0] < 1.0 else 1)


def test_prune_drops_collinear_vertices_keeps_the_tail_and_never_lengthens():
    from planning.planners.sixdof_polish import prune

    x = np.stack([np.zeros(9), np.zeros(9), np.linspace(-4.0, 0.0, 9)], axis=1)
    x[-2] = [0.0, 0.0, -0.01]  # the tail vertex
    y = prune(_Halfspace(10.0), x)  # type: ignore[arg-type]
    assert np.array_equal(y[0], x[0]) and np.array_equal(y[-2:], x[-2:])
    assert y.shape[0] == 3 and path_length(y) <= path_length(x) + 1e-12
    # nothing valid to merge (every vertex on x = 0 above z = -3.5 is refused): unchanged
    assert np.array_equal(prune(_Halfspace(-2.5), x[:2]), x[:2])  # type: ignore[arg-type]
    y = prune(_Halfspace(-2.5), x)  # type: ignore[arg-type]
    assert np.array_equal(y, x)


def test_docking_tail_is_joined_from_the_vertex_before_the_goal_when_needed():
    """sixdof_dock: a path ending in a long pure translation under the bone; the turning
    vertex beside the bone cannot reach the normal tail, the vertex before the goal can."""
    from planning.planners.postprocess import (
        DOCKING_TAIL_MM,
        PostprocessConfig,
        postprocess,
        with_docking_tail,
    )

    _, problem = _scenario("sixdof_dock")
    ctx = Context(problem, CommonConfig(), "plan")
    x = _dock_path(ctx)
    assert ctx.motions_valid(x[:-1], x[1:]).all()
    normal = docking_direction(ctx)
    y = with_docking_tail(ctx, x)
    assert np.array_equal(y[:-2], x[:-1])  # the old run kept
    np.testing.assert_allclose(y[-2, :3], ctx.goal_mm + DOCKING_TAIL_MM * normal)
    assert ctx.motions_valid(y[:-1], y[1:]).all()
    # the post-processing keeps a normal tail, so the polish applies: much shorter
    z = postprocess(ctx, x, PostprocessConfig())
    d = z[-2, :3] - z[-1, :3]
    assert np.array_equal(z[-2, 3:], z[-1, 3:]) and float(d @ normal) > 0.0
    assert np.linalg.norm(d - (d @ normal) * normal) < 1e-9
    assert path_length(z) < 0.9 * path_length(x)
    assert ctx.motions_valid(z[:-1], z[1:]).sum() >= z.shape[0] - 2


def _dock_path(ctx: Context) -> np.ndarray:
    """A valid sixdof_dock path: pull out, turn beside the bone, a long translation
    under it into the goal (the shape of a raw 6-DOF plan)."""
    g = ctx.goal_x
    return np.array(
        [
            [23.0, 0.0, 612.0, 0.0, 0.0, 0.0],
            [22.432, 2.813, 609.315, -0.535, -0.261, -0.308],
            [19.492, 7.219, 602.546, -0.518, -0.515, -0.761],
            [19.115, 7.392, 600.701, -0.467, -0.534, -0.794],
            np.r_[14.948, 3.345, 594.94, g[3:]],
            np.r_[7.089, 1.737, 595.074, g[3:]],
            np.r_[0.0, 0.0, 596.0, g[3:]],
            g,
        ]
    )


def test_coupled_candidate_of_a_part_keeps_the_parts_ends():
    """A docked head run ends at the docking tail's start, not at the goal: its
    coupled-orientation candidate must end there too (it used to end at the goal, so a
    head run could turn straight into contact, the docking tail skipped)."""
    from planning.planners.postprocess import _coupled_candidate

    _, problem = _scenario("sixdof_dock")
    ctx = Context(problem, CommonConfig(), "plan")
    x = _dock_path(ctx)
    for part in (x[:2], x[1:4], x[4:7]):
        c = _coupled_candidate(ctx, part)
        assert c is not None
        assert np.array_equal(c[0], part[0]) and np.array_equal(c[-1], part[-1])


def test_docked_run_leaves_a_part_that_shortcuts_to_one_motion(monkeypatch):
    import planning.planners.postprocess as pp

    _, problem = _scenario("sixdof_dock")
    ctx = Context(problem, CommonConfig(), "plan")
    x = _dock_path(ctx)
    cfg = pp.docked_run_config(pp.PostprocessConfig())
    assert cfg.alternatives == pp.DOCKED_ALTERNATIVES
    assert cfg.tolerance_mm == pp.DOCKED_TOLERANCE_MM
    assert cfg.via_directions == pp.DOCKED_VIA_DIRECTIONS
    assert cfg.polish is pp.DOCKED_POLISH
    assert pp.docked_run_config(pp.PostprocessConfig(alternatives=0)).alternatives == 0
    runs: list[int] = []
    real = pp._postprocess_run

    def counted(c: Context, q: np.ndarray, k: pp.PostprocessConfig) -> np.ndarray:
        runs.append(q.shape[0])
        return real(c, q, k)

    monkeypatch.setattr(pp, "_postprocess_run", counted)
    # the translation run under the bone: collinear enough to be one motion
    part = np.stack([x[4], 0.5 * (x[4] + x[6]), x[6]])
    assert ctx.motions_valid(part[:1], part[-1:]).all()
    for k in (cfg, replace(cfg, alternatives=1, polish=True)):
        y = pp._docked_runs(ctx, [part], k)[0]
        assert runs == [] and np.array_equal(y, part[[0, -1]])
        assert np.array_equal(pp._docked_runs(ctx, [x[:2]], k)[0], x[:2])
    # the turning head does not shortcut to one motion: the full run (with other
    # classes or the generic polish), same ends, valid
    head = x[:5]
    assert not ctx.motions_valid(head[:1], head[-1:]).all()
    y = pp._docked_runs(ctx, [head], replace(cfg, alternatives=1))[0]
    assert len(runs) == 1
    assert np.array_equal(y[0], head[0]) and np.array_equal(y[-1], head[-1])
    assert ctx.motions_valid(y[:-1], y[1:]).all()
    assert path_length(y) <= path_length(head) + 1e-12


def test_docked_runs_in_lockstep_equal_each_part_run_alone():
    """Without other classes and the generic polish (the docked default) head and tail
    are relaxed in lockstep: each gets exactly what :func:`_postprocess_run` gives it."""
    import planning.planners.postprocess as pp

    _, problem = _scenario("sixdof_dock")
    ctx = Context(problem, CommonConfig(), "plan")
    x = _dock_path(ctx)
    cfg = pp.docked_run_config(pp.PostprocessConfig())
    assert cfg.alternatives == 0 and not cfg.polish
    parts = [x[:5], x[4:]]
    together = pp._docked_runs(ctx, parts, cfg)
    for y, q in zip(together, parts, strict=True):
        np.testing.assert_array_equal(y, pp._postprocess_run(ctx, q, cfg))
        assert np.array_equal(y[0], q[0]) and np.array_equal(y[-1], q[-1])
    assert together[0].shape[0] > 2  # the head was relaxed, not just shortcut


def test_tilt_plan_post_processed_within_0_2_percent_of_the_optimum():
    """The whole pipeline (plan, post-processing, polish) on the tilt dock: within
    0.2 % of the exact optimum, never below it, every edge valid, a normal tail."""
    from planning.planners import PostprocessConfig
    from planning.planners.registry import plan

    suite, problem = _scenario("sixdof_tilt")
    r = plan(
        problem, "improved-rrt-star", 0, orientation="plan", postprocessing=PostprocessConfig()
    )
    x = r.path.configurations
    ctx = Context(problem, CommonConfig(), "plan")
    assert suite["lower_mm"] <= path_length(x) <= 1.002 * suite["optimum_mm"]
    assert ctx.motions_valid(x[:-1], x[1:]).all()
    normal = docking_direction(ctx)
    d = x[-2, :3] - x[-1, :3]
    assert np.array_equal(x[-2, 3:], x[-1, 3:]) and float(d @ normal) >= MIN_TAIL_MM - 1e-12


@settings(max_examples=200, deadline=None)
@given(
    pts=st.lists(st.floats(-50.0, 50.0), min_size=18, max_size=18),
    t=st.floats(0.0, 2.0),
)
def test_a_move_up_to_twice_to_the_midpoint_never_lengthens_the_two_edges(pts, t):
    """The over-relaxation's ground: ``g(v) = |v - a| + |b - v|`` is convex and
    symmetric about the midpoint ``c``, so ``g(v + t (c - v)) <= g(v)`` for t in [0, 2]."""
    from planning.planners.sixdof_polish import FRACTIONS, OVER_RELAXATION, _edges

    a, b, v = (np.array(pts[i : i + 6]) for i in (0, 6, 12))
    c = 0.5 * (a + b)
    assert _edges(a, v + t * (c - v), b) <= _edges(a, v, b) + 1e-9
    assert 0.0 < OVER_RELAXATION * float(FRACTIONS.max()) < 2.0


class _Free(_Halfspace):
    """A stand-in context in which every motion is valid, no bone (tail of MIN_TAIL_MM)."""

    def __init__(self) -> None:
        super().__init__(np.inf)
        from types import SimpleNamespace

        self.problem = SimpleNamespace(scene=SimpleNamespace(bone=None))


def test_over_relaxation_straightens_a_free_run_in_fewer_sweeps(monkeypatch):
    import planning.planners.sixdof_polish as sp

    n = 24
    s = np.linspace(0.0, 1.0, n)
    x = np.zeros((n, 6))
    x[:, 0] = 40.0 * s
    x[1:-1, 1] = 3.0 * np.sin(3.0 * np.pi * s[1:-1])  # a wavy free run
    normal = np.array([-1.0, 0.0, 0.0])
    x[-2] = x[-1]
    x[-2, :3] += 2.0 * normal  # a normal tail into the last vertex
    lengths = {}
    for omega in (1.0, sp.OVER_RELAXATION):
        monkeypatch.setattr(sp, "OVER_RELAXATION", omega)
        y = sp.relax_line_search(_Free(), x, normal, sweeps=sp.SWEEPS)  # type: ignore[arg-type]
        assert np.array_equal(y[0], x[0]) and np.array_equal(y[-1], x[-1])
        assert np.array_equal(y[-2, 3:], y[-1, 3:])  # the tail stays a translation
        lengths[omega] = path_length(y)
        assert lengths[omega] < path_length(x)
    straight = float(np.linalg.norm(x[-1] - x[0]))
    # over-relaxed, the same sweeps leave at most half the excess length
    assert lengths[sp.OVER_RELAXATION] - straight < 0.5 * (lengths[1.0] - straight)


def _polished_dock_path(ctx: Context) -> np.ndarray:
    """sixdof_dock, seed 1 after the post-processing: turn beside the bone, pass its rim,
    slide under the end face, a 0.01 mm docking tail (valid; its turned-first variant
    is valid too)."""
    x = np.array(
        [
            [23.0, 0.0, 612.0, 0.0, 0.0, 0.0],
            [20.127403538357385, 0.0, 600.3542311240996, -1.8810840486699199, 0.0, 0.0],
            [19.96559640202917, 0.0, 599.802641707906, -1.9698068492452898, 0.0, 0.0],
            [0.0, 0.0, 599.99, 0.0, 0.0, 0.0],
            [0.0, 0.0, 600.0, 0.0, 0.0, 0.0],
        ]
    )
    x[1, 4:] = [-0.2636085200615817, -2.9320376112676634]
    x[2, 4:] = [-0.27383253088038373, -3.0710588386179123]
    x[3:, 3:] = ctx.goal_x[3:]
    x[-1] = ctx.goal_x
    return x


def test_polish_steps_in_lockstep_equal_each_path_alone():
    """densify_to_many, relax_line_search_many and prune_many give every path what the
    one-path step gives it (a docked sixdof_dock path and its rotation variants)."""
    import planning.planners.sixdof_polish as sp

    _, problem = _scenario("sixdof_dock")
    ctx = Context(problem, CommonConfig(), "plan")
    normal = docking_direction(ctx)
    assert normal is not None
    x = _polished_dock_path(ctx)
    paths = sp.rotation_candidates(ctx, x)
    assert len(paths) >= 2 and np.array_equal(paths[0], x)
    for q in paths:
        assert ctx.motions_valid(q[:-1], q[1:]).all()
        assert np.array_equal(q[-2:], x[-2:]) and np.array_equal(q[0], x[0])
    dense = sp.densify_to_many(ctx, paths, 2.0)
    relaxed = sp.relax_line_search_many(ctx, dense, normal, sweeps=3)
    pruned = sp.prune_many(ctx, relaxed)
    for q, d, r, pr in zip(paths, dense, relaxed, pruned, strict=True):
        np.testing.assert_array_equal(d, sp.densify_to(ctx, q, 2.0))
        np.testing.assert_array_equal(r, sp.relax_line_search(ctx, d, normal, sweeps=3))
        np.testing.assert_array_equal(pr, sp.prune(ctx, r))
        assert path_length(pr) <= path_length(r) <= path_length(d) + 1e-12


def test_polish_keeps_the_shortest_candidate_and_never_loses_to_the_path_alone(monkeypatch):
    import planning.planners.sixdof_polish as sp

    _, problem = _scenario("sixdof_dock")
    ctx = Context(problem, CommonConfig(), "plan")
    normal = docking_direction(ctx)
    assert normal is not None
    x = _polished_dock_path(ctx)
    monkeypatch.setattr(sp, "SWEEPS", 2)  # fast
    y = polish_docked(ctx, x)
    monkeypatch.setattr(sp, "rotation_candidates", lambda c, q: [q])
    alone = polish_docked(ctx, x)
    assert path_length(y) <= path_length(alone) <= path_length(x)
    assert ctx.motions_valid(y[:-1], y[1:]).all()
    assert np.array_equal(y[-1], x[-1]) and np.array_equal(y[0], x[0])
