"""Benchmark reduction, CSV, and a small seeded run of every planner."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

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
