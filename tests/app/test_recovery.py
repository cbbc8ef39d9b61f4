"""app.services.planning over the pipeline: attempts and verdict in the JSON, bounded
outputs refused before allocating, written paths that are themselves valid."""

from __future__ import annotations

import json
import tracemalloc
from typing import Any

import numpy as np
import pytest
from motion_paths import paper_problem

from app.schemas.options import PlanOptions
from app.services.planning import plan_case_json, plan_with_options
from planning.errors import InvalidInputError
from planning.planners import PostprocessConfig, plan
from planning.pose import matrix_from_euler_deg
from planning.validity import StateValidator, make_validators

PROBLEM = paper_problem()


def _strict(data: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = json.loads(json.dumps(data, allow_nan=False))
    return out


def test_certified_plan_json_has_one_attempt_the_verdict_and_progress() -> None:
    seen: list[float] = []
    options = PlanOptions(seed=0, schedule="robot")
    outcome = plan_with_options(PROBLEM, options, progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)
    data = _strict(outcome.data)
    assert outcome.ok and data["verdict"] == "certified"
    assert data["certificate"]["passed"] is True and data["schedule"]["usable"] is True
    assert data["requested_seed"] == 0 and data["seed"] == 0
    (attempt,) = data["attempts"]
    assert attempt["step"] == "requested" and attempt["seed"] == 0 and attempt["certified"]
    assert attempt["clearance_buffer_mm"] == data["clearance_buffer_mm"] == 0.1
    assert attempt["status"] == "exact" and attempt["failed"] == []


def test_stopped_before_planning_is_a_verdict_in_the_json() -> None:
    outcome = plan_case_json(
        PROBLEM, seed=0, motion=None, include_edges=False, should_stop=lambda: True
    )
    data = _strict(outcome.data)
    assert not outcome.ok and data["verdict"] == "stopped" and data["attempts"] == []
    assert data["status"] == "stopped" and "stopped" in data["verdict_reason"]


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (
            PlanOptions(schedule="robot", v_max_mm_s=1e-6),
            ["v_max_mm_s = 1e-06", "max_samples", "limit is 200000 samples"],
        ),
        (
            PlanOptions(smooth=True, a_max_mm_s2=1e-6, sample_rate_hz=1000.0),
            ["a_max_mm_s2 = 1e-06", "sample_rate_hz = 1000 Hz", "limit is 200000"],
        ),
        (
            PlanOptions(schedule="fixator", rate_mm_per_day=1e-6),
            ["rate_mm_per_day = 1e-06", "max_days", "limit is 3650 days"],
        ),
    ],
)
def test_huge_outputs_are_refused_before_allocating(options: PlanOptions, words: list[str]) -> None:
    tracemalloc.start()
    try:
        with pytest.raises(InvalidInputError) as err:
            plan_with_options(PROBLEM, options)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    for w in words:
        assert w in str(err.value)
    assert peak < 50e6  # refused from bounds, not after building the series


def test_written_waypoints_parsed_back_are_valid_in_the_real_scene() -> None:
    # plan only: no buffer, the post-processed path touches the keep-out sphere
    data = _strict(plan_with_options(PROBLEM, PlanOptions(seed=0)).data)
    wp = data["waypoints"]
    pos = np.array(wp["position_mm"])
    rot = matrix_from_euler_deg(np.array(wp["euler_deg"]))
    mv = make_validators(PROBLEM.scene)
    ok = mv.check_motions(pos[:-1], rot[:-1], pos[1:], rot[1:])
    assert ok.all(), np.flatnonzero(~ok)
    # written = checked: the parsed positions are the planner's own floats, bit for bit
    ref = plan(PROBLEM, "improved-rrt-star", 0, postprocessing=PostprocessConfig()).path
    assert ref is not None
    np.testing.assert_array_equal(pos, ref.positions_mm)
    # and the path hugs the sphere (within 0.01 mm), where rounding would matter
    c = PROBLEM.scene.spheres[0]
    a, ab = pos[:-1], np.diff(pos, axis=0)
    t = np.clip(np.einsum("ij,ij->i", c.center_mm - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    gap = np.linalg.norm(a + t[:, None] * ab - c.center_mm, axis=1) - c.radius_mm
    assert 0.0 <= gap.min() < 1e-2


def test_written_smoothed_path_is_valid_in_the_real_scene() -> None:
    data = _strict(plan_with_options(PROBLEM, PlanOptions(seed=1, smooth=True)).data)
    sm = data["smoothed"]
    pos = np.array(sm["position_mm"])
    rot = matrix_from_euler_deg(np.array(sm["euler_deg"]))
    ok = StateValidator(PROBLEM.scene).valid_mask(pos, rot)
    assert ok.all(), np.flatnonzero(~ok)
