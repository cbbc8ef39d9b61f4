"""6-DOF polish of docked paths (planning/planners/sixdof_polish.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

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
