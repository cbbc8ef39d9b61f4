"""The contact optimisation of docked 6-DOF paths (planning/planners/contact_optimise.py)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.schemas.case import validate_case
from app.services.cases import problem_from_case
from planning.planners import PostprocessConfig, Status
from planning.planners.base import CommonConfig, Context
from planning.planners.contact_optimise import (
    DENSE_RETRIES,
    MARGINS_MM,
    _objective,
    optimise_contact,
    path_length,
    resample,
)
from planning.planners.postprocess import docking_direction
from planning.planners.registry import plan
from planning.planners.sixdof_polish import min_tail_mm
from planning.validity import MARGIN_COLUMNS

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


def _scenario(name: str):
    data = json.loads((SUITE / f"{name}.json").read_text(encoding="utf-8"))
    return data["suite"], problem_from_case(validate_case(data["case"], reachability=False))


@pytest.fixture(scope="module")
def polished_dock():
    """sixdof_dock, seed 0: the post-processed path without the contact optimisation (the
    6-DOF polish's)."""
    suite, problem = _scenario("sixdof_dock")
    res = plan(
        problem,
        "improved-rrt-star",
        0,
        orientation="plan",
        postprocessing=PostprocessConfig(contact=False),
    )
    assert res.path.configurations is not None
    return suite, problem, np.asarray(res.path.configurations, dtype=float)


def _dense_certificate_margin(problem, ctx: Context, x: np.ndarray, step_mm: float) -> float:
    """The certificate's worst state margin (its own geometry, independent of the
    validator) at samples of ``x`` at most ``step_mm`` apart."""
    from planning.certify import state_margins

    pieces = []
    for a, b in itertools.pairwise(x):
        k = max(int(np.ceil(np.linalg.norm(b - a) / step_mm)), 1)
        pieces.append(a + np.linspace(0.0, 1.0, k + 1)[:-1, None] * (b - a))
    y = np.concatenate([*pieces, x[-1:]])
    p, r = ctx.poses(y)
    return float(min(float(m.min()) for m in state_margins(problem.scene, p, r).values()))


def test_contact_optimisation_finds_the_lean_and_stays_valid(polished_dock):
    """From the polished sixdof_dock path (~33 mm, 1.07 x the best known path) to within
    1 % of the best known 30.851 mm: same ends, every motion valid (a fresh validator),
    the certificate's own geometry clear on dense samples, never below the lower bound."""
    suite, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    assert ctx.motions_valid(x[:-1], x[1:]).all()
    before = path_length(x)
    assert before > 1.05 * suite["best_known_mm"]  # the polish alone stays in the long family
    normal = docking_direction(ctx)
    y = optimise_contact(ctx, x, normal, min_tail_mm(ctx))
    assert y is not None
    assert np.array_equal(y[0], x[0]) and np.array_equal(y[-1], x[-1])
    # the docking tail: a pure translation along the contact normal, min_tail_mm long
    assert np.array_equal(y[-2, 3:], y[-1, 3:])
    assert np.allclose(y[-2, :3] - y[-1, :3], min_tail_mm(ctx) * normal, atol=1e-12)
    fresh = Context(problem, CommonConfig(), "plan")
    assert fresh.motions_valid(y[:-1], y[1:]).all()
    assert _dense_certificate_margin(problem, fresh, y, 0.002) >= -1e-6
    after = path_length(y)
    assert suite["lower_mm"] <= after <= 1.01 * suite["best_known_mm"]
    # the short way leans: the fragment axis tilts further from the bone axis than at the start
    _, r = fresh.poses(y)
    tilt_deg = np.rad2deg(np.arccos(np.clip(r[:, 2, 2], -1.0, 1.0)))
    assert tilt_deg.max() > tilt_deg[0] + 5.0


def test_contact_optimisation_proposes_nothing_the_validator_refuses(polished_dock, monkeypatch):
    """Only a proposer: whatever the optimiser finds, a path the validator refuses is not
    returned (here the validator refuses every motion of every candidate)."""
    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    calls = []

    def refuse(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        calls.append(a.shape[0])
        return np.zeros(np.asarray(a).reshape(-1, 6).shape[0], dtype=bool)

    monkeypatch.setattr(ctx, "motions_valid", refuse)
    assert optimise_contact(ctx, x, docking_direction(ctx), min_tail_mm(ctx)) is None
    # every margin's candidates (the first and the densified re-solve) proposed and judged
    assert len(calls) == len(MARGINS_MM) * (1 + DENSE_RETRIES) == 4


def test_contact_optimisation_gives_up_when_the_first_solve_gains_too_little(
    polished_dock, monkeypatch
):
    import planning.planners.contact_optimise as co

    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    monkeypatch.setattr(co, "MIN_GAIN", 0.5)  # no solve shortens the path by half
    checked = []
    normal = docking_direction(ctx)
    valid = ctx.motions_valid

    def counted(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        checked.append(np.asarray(a).reshape(-1, 6).shape[0])
        return valid(a, b)

    monkeypatch.setattr(ctx, "motions_valid", counted)
    assert optimise_contact(ctx, x, normal, min_tail_mm(ctx)) is None
    assert checked == []  # given up before judging a candidate (the tail is already as short)


def test_contact_optimisation_leaves_interpolated_paths_and_stops_at_the_deadline(
    polished_dock,
):
    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "interpolate")
    p = np.array([problem.start.position_mm, [10.0, 0.0, 590.0], problem.goal.position_mm])
    down = np.array([0.0, 0.0, -1.0])
    assert optimise_contact(ctx, p, down, 0.01) is None
    late = Context(problem, CommonConfig(), "plan")
    late.deadline = late.t0 - 1.0
    assert optimise_contact(late, x, down, 0.01) is None
    turning = x.copy()
    turning[-2, 3:] += 0.1  # the last motion turns: no docking tail to keep
    assert optimise_contact(Context(problem, CommonConfig(), "plan"), turning, down, 0.01) is None


def test_postprocess_optimises_the_contact_and_polishes_when_it_finds_nothing(
    polished_dock, monkeypatch
):
    import planning.planners.postprocess as pp

    _, problem, x = polished_dock
    cfg = PostprocessConfig()
    res = plan(problem, "improved-rrt-star", 0, orientation="plan", postprocessing=cfg)
    assert res.path.configurations is not None
    assert path_length(np.asarray(res.path.configurations)) < path_length(x) - 1.0
    # when the optimisation finds nothing, the path is the polish's, as with contact=False
    monkeypatch.setattr(pp, "optimise_contact", lambda *a: None)
    res = plan(problem, "improved-rrt-star", 0, orientation="plan", postprocessing=cfg)
    assert np.array_equal(np.asarray(res.path.configurations), x)


def test_the_contact_optimisation_starts_from_the_shortcuts_and_only_the_polish_is_relaxed(
    monkeypatch,
):
    """The docked parts' relaxation rounds run only when the polish follows (the contact
    optimisation moves every vertex itself): not at all when it finds a path, and on the
    same parts when it finds none."""
    import planning.planners.postprocess as pp

    _, problem = _scenario("sixdof_dock")
    rounds, handed = [], []
    many, optimise = pp._rounds_many, pp.optimise_contact

    def spy_rounds(ctx, parts, cfg, n):
        rounds.append(len(parts))
        return many(ctx, parts, cfg, n)

    def spy_optimise(ctx, x, normal, tail_mm):
        handed.append(np.array(x))
        return optimise(ctx, x, normal, tail_mm)

    monkeypatch.setattr(pp, "_rounds_many", spy_rounds)
    monkeypatch.setattr(pp, "optimise_contact", spy_optimise)
    cfg = PostprocessConfig()
    res = plan(problem, "improved-rrt-star", 1, orientation="plan", postprocessing=cfg)
    assert res.status is Status.EXACT and len(handed) == 1 and rounds == []
    # the optimisation's input: the aligned raw path's shortcut parts, valid motions
    ctx = Context(problem, CommonConfig(), "plan")
    assert ctx.motions_valid(handed[0][:-1], handed[0][1:]).all()
    monkeypatch.setattr(pp, "optimise_contact", lambda *a: None)
    plan(problem, "improved-rrt-star", 1, orientation="plan", postprocessing=cfg)
    assert rounds and rounds[0] >= 1


@settings(max_examples=60, deadline=None)
@given(
    st.integers(min_value=3, max_value=9),
    st.integers(min_value=0, max_value=2**32 - 1),
    st.floats(min_value=0.0, max_value=0.1),
)
def test_objective_gradient_and_spacing_term(n: int, seed: int, spacing: float):
    """The objective's gradient matches central differences, and the spacing term does not
    move the optimal shape: for a polyline of length L the objective is at least
    ``L + spacing (n - 1) L^2 / (2 n)``, with equality when the motions are equally long
    (the resampled polyline)."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n + 1, 6)) * 5.0
    value, grad = _objective(q, n - 1, spacing)
    h = 1e-6
    num = np.zeros((n - 1, 6))
    for i in range(1, n):
        for j in range(6):
            up, dn = q.copy(), q.copy()
            up[i, j] += h
            dn[i, j] -= h
            num[i - 1, j] = (
                _objective(up, n - 1, spacing)[0] - _objective(dn, n - 1, spacing)[0]
            ) / (2 * h)
    assert np.allclose(grad.reshape(n - 1, 6), num, atol=1e-4)
    length = path_length(q)
    floor = length + spacing * (n - 1) * length**2 / (2 * n)
    assert value >= floor - 1e-9 * max(1.0, floor)
    u = rng.normal(size=(n, 6))
    step = float(rng.uniform(0.1, 5.0))
    even = np.concatenate(
        [q[:1], q[:1] + np.cumsum(step * u / np.linalg.norm(u, axis=1)[:, None], axis=0)]
    )
    ev, _ = _objective(even, n - 1, spacing)
    le = path_length(even)
    assert ev == pytest.approx(le + spacing * (n - 1) * le**2 / (2 * n), rel=1e-9)


def test_resample_keeps_the_ends_and_spreads_the_vertices_along_the_polyline():
    rng = np.random.default_rng(3)
    q = np.cumsum(rng.normal(size=(7, 6)), axis=0)
    y = resample(q, 12)
    assert y.shape == (13, 6)
    assert np.array_equal(y[0], q[0]) and np.array_equal(y[-1], q[-1])
    assert path_length(y) <= path_length(q) + 1e-9  # chords of the polyline
    # on a straight polyline with uneven vertices the new ones are equally spaced
    line = np.outer(np.array([0.0, 0.1, 0.15, 0.7, 1.0]), rng.normal(size=6))
    d = np.linalg.norm(np.diff(resample(line, 8), axis=0), axis=1)
    assert np.allclose(d, d.mean(), rtol=1e-12)


def test_margins_count_nan_as_violated_and_clip_nothing_to_hit(polished_dock, monkeypatch):
    from planning.planners.contact_optimise import BIG, CONSTRAINED_COLUMNS, _Problem

    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    prob = _Problem(ctx, resample(x, 4), 0.01)
    cols = len(MARGIN_COLUMNS)
    fake = np.full((2, cols), 3.0)
    fake[0, CONSTRAINED_COLUMNS[0]] = np.nan
    fake[1, CONSTRAINED_COLUMNS[1]] = np.inf
    monkeypatch.setattr(
        ctx.validator.states,
        "margins_for_gradient",
        lambda p, r, lin=None, columns=None: (fake, None),
    )
    monkeypatch.setattr(ctx.validator.states, "margins", lambda p, r: fake)
    prob.activate(np.zeros((1, len(CONSTRAINED_COLUMNS))))  # every column constrained
    for every in (False, True):
        m, _ = prob.margins(x[:2], all_columns=every)
        assert m.shape == (2, len(CONSTRAINED_COLUMNS))
        assert m[0, 0] == -BIG and m[1, 1] == BIG and m[0, 1] == 3.0
    # the shortest rod, the dock distance and the far part's bound are not conditions
    names = {MARGIN_COLUMNS[i] for i in CONSTRAINED_COLUMNS}
    assert "bone_clearance_mm" in names and "rod_gap_mm" in names
    assert not names & {"shortest_rod_mm", "dock_distance_mm", "fragment_far_bone_clearance_mm"}


def test_only_the_columns_near_their_limits_are_constraints(polished_dock):
    """sixdof_dock: along the run only the bone clearance is within ACTIVE_MM (the rods,
    hinges and gaps are tens of mm or degrees from their limits), so it alone is
    constrained; a column that comes near joins, with its own demand, and stays."""
    from planning.planners import contact_optimise as co

    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    prob = co._Problem(ctx, resample(x, co.EDGES), 0.01)
    assert prob.cols == []
    grid = prob.grid_margins(prob.q)
    assert grid.shape == (co.EDGES, co.EXCHANGE_SAMPLES - 1, len(co.CONSTRAINED_COLUMNS))
    flat = grid.reshape(-1, grid.shape[-1])
    assert prob.activate(flat) and not prob.activate(flat)
    bone = MARGIN_COLUMNS.index("bone_clearance_mm")
    assert prob.cols == [bone] and prob.demand.tolist() == [0.01]
    # the active columns' values are those of every column
    m, _ = prob.margins(x)
    every, _ = prob.margins(x, all_columns=True)
    np.testing.assert_array_equal(m, every[:, [co.CONSTRAINED_COLUMNS.index(bone)]])
    # a hinge 0.05 rad from its limit joins, with the hinge demand; a rod 6 mm does not
    hinge = MARGIN_COLUMNS.index("platform_hinge_margin_rad")
    rods = MARGIN_COLUMNS.index("rod_gap_mm")
    near = flat.copy()
    near[0, co.CONSTRAINED_COLUMNS.index(hinge)] = 0.05
    near[0, co.CONSTRAINED_COLUMNS.index(rods)] = co.ACTIVE_MM + 1.0
    assert prob.activate(near)
    assert prob.cols == sorted([bone, hinge])
    assert prob.demand.tolist() == [0.01 if i == bone else co.HINGE_MARGIN_RAD for i in prob.cols]


def test_a_column_that_comes_near_joins_the_next_solve(polished_dock, monkeypatch):
    """After the first solve the grid reports a hinge 0.05 rad from its limit (made up):
    the hinge joins the constraints, another solve runs with both columns, and the result is
    still the validator's to judge (valid, or nothing)."""
    from planning.planners import contact_optimise as co

    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    hinge = MARGIN_COLUMNS.index("platform_hinge_margin_rad")
    grid = co._Problem.grid_margins
    calls = []

    def near_hinge(self, y):
        out = grid(self, y)
        calls.append(len(calls))
        if len(calls) >= 2:  # the grids after the first solve
            out[0, 0, co.CONSTRAINED_COLUMNS.index(hinge)] = 0.05
        return out

    columns_per_solve = []
    constraint = co._Problem.constraint

    def spy(self, e, f):
        columns_per_solve.append(list(self.cols))
        return constraint(self, e, f)

    monkeypatch.setattr(co._Problem, "grid_margins", near_hinge)
    monkeypatch.setattr(co._Problem, "constraint", spy)
    y = optimise_contact(ctx, x, docking_direction(ctx), min_tail_mm(ctx))
    bone = MARGIN_COLUMNS.index("bone_clearance_mm")
    assert columns_per_solve[0] == [bone]
    assert sorted([bone, hinge]) in columns_per_solve[1:]
    if y is not None:
        assert Context(problem, CommonConfig(), "plan").motions_valid(y[:-1], y[1:]).all()


def test_constraining_every_column_finds_the_same_path(polished_dock, monkeypatch):
    """The columns far from their limits change nothing: with every column constrained the
    optimised sixdof_dock path is as long (within 0.01 %), and both are valid."""
    from planning.planners import contact_optimise as co

    _, problem, x = polished_dock
    runs = []
    for active in (None, np.inf):
        if active is not None:
            monkeypatch.setattr(co, "ACTIVE_MM", active)
            monkeypatch.setattr(co, "ACTIVE_RAD", active)
        ctx = Context(problem, CommonConfig(), "plan")
        y = optimise_contact(ctx, x, docking_direction(ctx), min_tail_mm(ctx))
        assert y is not None
        assert Context(problem, CommonConfig(), "plan").motions_valid(y[:-1], y[1:]).all()
        runs.append(path_length(y))
    assert runs[1] == pytest.approx(runs[0], rel=1e-4)


def _judged(ctx, refuse_first: int, refused_motion: int):
    """Wrap ``ctx.motions_valid``: the first ``refuse_first`` whole candidates are refused on
    motion ``refused_motion`` only; returns the candidates judged."""
    valid = ctx.motions_valid
    candidates = []

    def judge(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        ok = np.array(valid(a, b))
        if np.asarray(a).reshape(-1, 6).shape[0] > 1:  # a whole candidate, not the tail
            candidates.append(np.array(a))
            if len(candidates) <= refuse_first:
                ok[refused_motion] = False
        return ok

    return judge, candidates


def test_a_refused_motion_is_densified_at_the_same_margin(polished_dock, monkeypatch):
    """The validator refuses motion 3 of the first candidate (margin 0.01): that motion's
    constraint samples are densified and the problem re-solved at the same margin; that
    candidate, which it accepts, is returned."""
    from planning.planners import contact_optimise as co

    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    judge, candidates = _judged(ctx, 1, 3)
    monkeypatch.setattr(ctx, "motions_valid", judge)
    margins, densified = [], []
    init, densify = co._Problem.__init__, co._Problem.densify

    def spy_init(self, ctx_, q, margin_mm):
        margins.append(margin_mm)
        init(self, ctx_, q, margin_mm)

    def spy_densify(self, motions):
        before = self.e.size
        densify(self, motions)
        densified.append((list(motions), self.e[before:].tolist(), self.k[before:].tolist()))

    monkeypatch.setattr(co._Problem, "__init__", spy_init)
    monkeypatch.setattr(co._Problem, "densify", spy_densify)
    y = optimise_contact(ctx, x, docking_direction(ctx), min_tail_mm(ctx))
    assert margins == [MARGINS_MM[0]] and len(candidates) == 2
    [(motions, new_e, new_k)] = densified
    assert motions == [3] and set(new_e) == {3}
    # every DENSE_STEP-th point of its fine grid it did not have (8, 16, 24 it had)
    assert sorted(new_k) == sorted(
        set(range(co.DENSE_STEP, co.EXCHANGE_SAMPLES, co.DENSE_STEP)) - {8, 16, 24}
    )
    assert y is not None and np.array_equal(y[:-1], candidates[1])
    assert Context(problem, CommonConfig(), "plan").motions_valid(y[:-1], y[1:]).all()


def test_contact_optimisation_retries_at_the_larger_margin(polished_dock, monkeypatch):
    """The validator refuses the first margin's candidates (the first and the densified
    re-solve): the next margin's candidate, which it accepts, is returned; its problem
    keeps the constraint samples the first margin's exchange and densification added."""
    from planning.planners import contact_optimise as co

    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    judge, candidates = _judged(ctx, 1 + DENSE_RETRIES, 2)
    monkeypatch.setattr(ctx, "motions_valid", judge)
    samples = []  # per solve: its margin, its samples at the start and at the end
    solve = co._Problem.solve

    def spy_solve(self, give_up_above_mm=np.inf):
        def now():
            return set(zip(self.e.tolist(), self.k.tolist(), strict=True))

        start = now()
        out = solve(self, give_up_above_mm)
        samples.append((self.margin_mm, start, now()))
        return out

    monkeypatch.setattr(co._Problem, "solve", spy_solve)
    y = optimise_contact(ctx, x, docking_direction(ctx), min_tail_mm(ctx))
    assert len(MARGINS_MM) >= 2 and len(candidates) == 2 + DENSE_RETRIES
    # the larger margin starts from every sample the smaller one's solves ended with
    first = next(s for s in samples if s[0] == MARGINS_MM[1])
    assert samples[DENSE_RETRIES][2] <= first[1]
    assert y is not None and np.array_equal(y[:-1], candidates[-1])
    assert not np.array_equal(candidates[0], candidates[-1])
    assert Context(problem, CommonConfig(), "plan").motions_valid(y[:-1], y[1:]).all()


def test_contact_optimisation_is_deterministic_and_keeps_a_sideways_tail(polished_dock):
    _, problem, x = polished_dock
    normal = docking_direction(Context(problem, CommonConfig(), "plan"))
    runs = [
        optimise_contact(Context(problem, CommonConfig(), "plan"), x, normal, min_tail_mm_)
        for min_tail_mm_ in (0.01, 0.01)
    ]
    assert runs[0] is not None and runs[1] is not None
    assert np.array_equal(runs[0], runs[1])
    # a pure-translation tail that is not along the normal is kept as it is
    side = x.copy()
    side[-2, :3] = x[-1, :3] + np.array([0.3, 0.0, -0.3])
    ctx = Context(problem, CommonConfig(), "plan")
    if not ctx.motions_valid(side[:-1], side[1:]).all():
        pytest.skip("the sideways tail is not valid on this path")
    y = optimise_contact(ctx, side, normal, 0.01)
    assert y is None or np.array_equal(y[-2], side[-2])


def test_contact_optimisation_of_a_three_vertex_path_is_valid_or_nothing(polished_dock):
    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    three = np.stack([x[0], x[-2], x[-1]])  # straight through the bone, then the tail
    y = optimise_contact(ctx, three, docking_direction(ctx), 0.01)
    if y is not None:
        assert np.array_equal(y[0], three[0]) and np.array_equal(y[-1], three[-1])
        assert path_length(y) < path_length(three)
        assert Context(problem, CommonConfig(), "plan").motions_valid(y[:-1], y[1:]).all()


def test_the_workspace_bounds_the_coordinates_near_its_faces():
    """sixdof_tilt's workspace is 2 mm wide in x and y and ends 1 mm above the goal: the
    positions are bounded, the rotation is not; sixdof_dock's box is far from the path: no
    bounds. The plan stays inside the box."""
    from planning.planners.contact_optimise import _Problem

    _, problem = _scenario("sixdof_tilt")
    ctx = Context(problem, CommonConfig(), "plan")
    q = np.linspace(ctx.start_x, ctx.goal_x, 5)
    prob = _Problem(ctx, q, 0.01)
    ws = problem.scene.workspace
    assert prob.bounds is not None and len(prob.bounds) == 6 * (q.shape[0] - 2)
    one = prob.bounds[:6]
    assert one[:3] == [(ws.low_mm[j], ws.high_mm[j]) for j in range(3)]
    assert one[3:] == [(None, None)] * 3
    _, dock = _scenario("sixdof_dock")
    far = Context(dock, CommonConfig(), "plan")
    assert _Problem(far, np.linspace(far.start_x, far.goal_x, 5), 0.01).bounds is None
    res = plan(
        problem, "improved-rrt-star", 0, orientation="plan", postprocessing=PostprocessConfig()
    )
    pos = np.asarray(res.path.positions_mm)
    assert (pos >= ws.low_mm - 1e-12).all() and (pos <= ws.high_mm + 1e-12).all()


def test_sixdof_dock_default_plans_are_within_one_percent_of_the_best_known_path():
    """Golden quality figure of the suite's sixdof_dock (the issue's length target, 1.005 x
    on average over 100 seeds, measured by ``bench --suite``): four seeds of the default
    planner and post-processing all within 1 % of the best known path, none below the
    certified lower bound, every motion valid for a fresh validator."""
    suite, problem = _scenario("sixdof_dock")
    for seed in range(4):
        res = plan(
            problem,
            "improved-rrt-star",
            seed,
            orientation="plan",
            postprocessing=PostprocessConfig(),
        )
        x = np.asarray(res.path.configurations)
        assert suite["lower_mm"] <= path_length(x) <= 1.01 * suite["best_known_mm"], seed
        assert Context(problem, CommonConfig(), "plan").motions_valid(x[:-1], x[1:]).all()


def test_the_exchange_solves_are_loose_and_the_last_tight(polished_dock, monkeypatch):
    """While the exchange adds samples SLSQP runs at FTOL_EXCHANGE; the solve that ends the
    step (the exchange added none) at FTOL."""
    import itertools

    import scipy.optimize

    from planning.planners import contact_optimise as co

    _, problem, x = polished_dock
    ctx = Context(problem, CommonConfig(), "plan")
    calls = []
    minimize = scipy.optimize.minimize

    def spy(*args, **kwargs):
        res = minimize(*args, **kwargs)
        calls.append((kwargs["options"]["ftol"], len(kwargs["constraints"][0]["fun"](res.x))))
        return res

    monkeypatch.setattr(scipy.optimize, "minimize", spy)
    y = optimise_contact(ctx, x, docking_direction(ctx), min_tail_mm(ctx))
    assert y is not None and 2 <= len(calls) <= co.ROUNDS
    assert co.FTOL_EXCHANGE > co.FTOL
    assert [tol for tol, _ in calls] == [co.FTOL_EXCHANGE] * (len(calls) - 1) + [co.FTOL]
    # the last solve has the samples of the one before it (the exchange added none)
    if len(calls) < co.ROUNDS:
        assert calls[-1][1] == calls[-2][1]
    assert all(a[1] <= b[1] for a, b in itertools.pairwise(calls))
