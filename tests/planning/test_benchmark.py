"""Benchmark reduction, CSV, and a small seeded run of every planner."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planning.benchmark import (
    ROW_FIELDS,
    RunRecord,
    format_tables,
    rows_csv,
    run_benchmark,
    summarize,
)
from planning.ompl_peers import OMPL_PLANNERS, ompl_available
from planning.planners import PLANNER_NAMES, PostprocessConfig
from planning.pose import Pose
from planning.scene import Box, PlanningProblem, Scene, Sphere


@pytest.fixture(scope="module")
def problem() -> PlanningProblem:
    scene = Scene(
        workspace=Box(np.array([-35.0, -35, 540]), np.array([45.0, 45, 620])),
        spheres=(Sphere(np.array([5.0, 5, 580]), 7.5),),
    )
    return PlanningProblem(
        scene,
        Pose.from_euler_deg([10, 10, 560], [12, 15, 10]),
        Pose.from_euler_deg([0, 0, 600], [0, 0, 0]),
    )


def _rec(status: str, length: float, nodes: int, total: int, t: float) -> RunRecord:
    return RunRecord("x", 0, status, length, length - 1, 20.0, nodes, total, t, t / 2, 10, 5)


def test_summarize_uses_ratio_of_means_like_the_paper():
    recs = [
        _rec("exact", 46.0, 9, 500, 0.1),
        _rec("exact", 47.0, 10, 600, 0.3),
        _rec("approximate", 99.0, 3, 900, 0.2),
    ]
    row = summarize("x", "X", "hexaplan", recs)
    assert row.success_rate == pytest.approx(2 / 3)
    assert row.mean_path_length_mm == pytest.approx(46.5)
    assert row.mean_path_nodes == pytest.approx(9.5)
    assert row.mean_total_nodes == pytest.approx(550.0)
    assert row.node_utilization_pct == pytest.approx(100 * 9.5 / 550)
    assert row.median_time_s == pytest.approx(0.2)
    assert row.mean_postprocessed_length_mm == pytest.approx(45.5)


def test_small_benchmark_every_planner(problem):
    seen = []
    report = run_benchmark(
        problem,
        PLANNER_NAMES,
        repetitions=3,
        postprocessing=PostprocessConfig(),
        progress=lambda done, total, name: seen.append((done, total)),
    )
    assert [r.planner for r in report.rows] == list(PLANNER_NAMES)
    assert seen[-1] == (18, 18)
    for row in report.rows:
        assert row.success_rate == 1.0 and row.runs == 3
        assert row.mean_path_length_mm >= 45.10678
        assert 0 < row.node_utilization_pct <= 100
    text = format_tables(report)
    assert "Table 1" in text and "Table 2" in text and "improved RRT*" in text
    parsed = list(csv.DictReader(io.StringIO(rows_csv(report.rows))))
    assert len(parsed) == 6 and tuple(parsed[0]) == ROW_FIELDS
    # same seeds, same figures
    again = run_benchmark(problem, ["improved-rrt-star"], repetitions=3)
    first = [r for r in report.records if r.planner == "improved-rrt-star"]
    assert [r.path_length_mm for r in again.records] == [r.path_length_mm for r in first]


def test_parallel_workers_give_the_same_rows(problem):
    serial = run_benchmark(problem, ["rrt-connect"], repetitions=4)
    parallel = run_benchmark(problem, ["rrt-connect"], repetitions=4, workers=2, chunk=2)
    assert [r.path_length_mm for r in serial.records] == [
        r.path_length_mm for r in parallel.records
    ]


@pytest.mark.skipif(not ompl_available(), reason="ompl (extra 'bench') not installed")
def test_ompl_peers_on_the_same_checker(problem):
    report = run_benchmark(
        problem,
        [],
        repetitions=1,
        ompl_peers=OMPL_PLANNERS,
        ompl_budget_s=0.05,
        postprocessing=PostprocessConfig(),
    )
    assert [r.kind for r in report.rows] == ["ompl"] * len(OMPL_PLANNERS)
    for rec in report.records:
        if rec.status == "exact":
            assert rec.path_length_mm >= 45.10678 - 1e-9


# ------------------------------------------------------------------- the suite


def _scenario(problem, lower=45.10678, upper=45.1082, exact=True, orientation="interpolate"):
    from planning.benchmark import Scenario

    return Scenario("paper", problem, lower, upper, exact, orientation)


def test_scenario_refuses_an_unsound_bracket_or_mode(problem):
    with pytest.raises(ValueError, match="bracket"):
        _scenario(problem, lower=46.0, upper=45.0)
    with pytest.raises(ValueError, match="orientation"):
        _scenario(problem, orientation="sideways")


def test_below_lower_bound_flags_raw_or_postprocessed(problem):
    from planning.benchmark import below_lower_bound, suite_row

    sc = _scenario(problem)
    fine = RunRecord("x", 0, "exact", 47.0, 45.2, 20.0, 9, 500, 0.1, 0.1, 10, 5)
    short_raw = RunRecord("x", 1, "exact", 45.0, float("nan"), 20.0, 9, 500, 0.1, 0.1, 10, 5)
    short_post = RunRecord("x", 2, "exact", 47.0, 45.1, 20.0, 9, 500, 0.1, 0.1, 10, 5)
    failed = RunRecord("x", 3, "timeout", 1.0, float("nan"), 0.0, 1, 500, 0.1, 0.1, 10, 5)
    assert not below_lower_bound(sc, fine) and not below_lower_bound(sc, failed)
    assert below_lower_bound(sc, short_raw) and below_lower_bound(sc, short_post)
    recs = [fine, short_raw, short_post, failed]
    row = suite_row(sc, summarize("x", "X", "hexaplan", recs), recs)
    assert row.below_lower == 2 and row.success_rate == pytest.approx(0.75)
    # post-processed length where there is one, else raw; ratios to the optimum
    assert row.max_ratio == pytest.approx(45.2 / 45.10678)
    assert row.mean_raw_ratio == pytest.approx((47.0 + 45.0 + 47.0) / 3 / 45.10678)


def test_suite_end_to_end_never_below_the_optimum(problem):
    from planning.benchmark import format_suite, run_suite, suite_rows_csv

    shifted = PlanningProblem(
        problem.scene,
        Pose.from_euler_deg([12, 8, 562], [10, 12, 8]),
        Pose.from_euler_deg([0, 0, 600], [0, 0, 0]),
    )
    from planning.benchmark import Scenario

    # exact optimum of the shifted case: the closed form around the one sphere, computed here
    c, r = np.array([5.0, 5, 580]), 7.5
    s, g = shifted.start.position_mm, shifted.goal.position_mm
    ds, dg = np.linalg.norm(s - c), np.linalg.norm(g - c)
    beta = np.arccos((s - c) @ (g - c) / (ds * dg))
    opt = (
        np.sqrt(ds**2 - r**2)
        + np.sqrt(dg**2 - r**2)
        + r * (beta - np.arccos(r / ds) - np.arccos(r / dg))
    )
    scenarios = [
        _scenario(problem),
        Scenario("shifted", shifted, float(opt), float(opt) + 1e-3, True),
    ]
    peers = ["InformedRRTstar"] if ompl_available() else []
    report = run_suite(
        scenarios,
        ["improved-rrt-star", "rrt-connect"],
        repetitions=2,
        postprocessing=PostprocessConfig(),
        ompl_peers=peers,
        ompl_budget_s=0.05,
    )
    assert [r.scenario for r in report.rows] == ["paper"] * (2 + len(peers)) + ["shifted"] * (
        2 + len(peers)
    )
    for row in report.rows:
        assert row.below_lower == 0
        if row.kind == "hexaplan":
            assert row.success_rate == 1.0
            assert 1.0 <= row.mean_ratio <= row.max_ratio <= row.max_raw_ratio
    text = format_suite(report)
    assert "shifted: optimum" in text and "paths below a lower bound: 0" in text
    assert "Targets" in text
    assert len(suite_rows_csv(report.rows).splitlines()) == 1 + len(report.rows)


@settings(max_examples=50)
@given(st.tuples(*[st.floats(-3.0, 3.0)] * 3))
def test_rotvec_chart_matches_scipy(v):
    from scipy.spatial.transform import Rotation

    from planning.ompl_peers import matrices_from_rotvecs, rotvec_from_matrix

    m = matrices_from_rotvecs(np.array(v)[None])[0]
    np.testing.assert_allclose(m, Rotation.from_rotvec(v).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(matrices_from_rotvecs(rotvec_from_matrix(m)[None])[0], m, atol=1e-9)


@pytest.mark.skipif(not ompl_available(), reason="ompl (extra 'bench') not installed")
def test_ompl_peer_plans_the_orientation_in_the_6d_chart(problem):
    from planning.ompl_peers import plan_ompl
    from planning.validity import make_validators

    r = plan_ompl(problem, "RRTConnect", 0, 0.5, PostprocessConfig(), orientation="plan")
    assert r.status.value == "exact" and r.postprocessed
    path = r.path
    np.testing.assert_allclose(path.positions_mm[0], problem.start.position_mm)
    np.testing.assert_allclose(path.positions_mm[-1], problem.goal.position_mm)
    np.testing.assert_allclose(path.rotations[0], problem.start.rotation, atol=1e-12)
    np.testing.assert_allclose(path.rotations[-1], problem.goal.rotation, atol=1e-9)
    # every waypoint pose is valid, and no orientation makes the point model shorter
    sv = make_validators(problem.scene).states
    assert sv.valid_mask(path.positions_mm, path.rotations).all()
    assert min(r.raw.path_length_mm, path.path_length_mm) >= 45.10678 - 1e-9
    with pytest.raises(ValueError, match="orientation"):
        plan_ompl(problem, "RRTConnect", 0, 0.05, orientation="sideways")
