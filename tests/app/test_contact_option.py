"""``contact_optimisation`` (CLI ``--[no-]contact-optimisation``, REST body field) reaches the
post-processing: on sixdof_dock it leans the fragment (shorter in the configuration metric,
more rotation), ``false`` keeps the local polish's path near the start-goal turn. Unset
(auto): on for a path alone, and with a motion the path that executes faster (it was on
whatever the motion: sixdof_dock's robot motion took 68 s instead of 36, its fixator
prescription 789 days instead of 384)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from app.schemas.case import validate_case
from app.schemas.options import PlanOptions
from app.services.cases import problem_from_case
from app.services.planning import plan_with_options
from planning.pipeline import PipelineSettings, execution_measure_mm

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


@pytest.fixture(scope="module")
def dock():
    data = json.loads((SUITE / "sixdof_dock.json").read_text(encoding="utf-8"))
    return problem_from_case(validate_case(data["case"], reachability=False))


def test_contact_optimisation_option_reaches_the_post_processing(dock):
    assert PlanOptions().contact_optimisation is None  # auto
    assert PlanOptions().postprocessing().contact is True  # a path alone: on
    assert PipelineSettings().contact is True
    on = plan_with_options(dock, PlanOptions(orientation="plan")).data
    off = plan_with_options(dock, PlanOptions(orientation="plan", contact_optimisation=False)).data
    assert on["status"] == off["status"] == "exact"
    # the optimised path: shorter translation, more rotation (the lean towards the bone)
    assert on["path_length_mm"] < off["path_length_mm"] - 2.0
    assert on["rotation_deg"] > off["rotation_deg"] + 15.0
    assert off["rotation_deg"] < 25.0  # near the 23.3 deg start-goal turn
    assert on["raw"]["path_length_mm"] == off["raw"]["path_length_mm"]  # same planner run


def test_contact_optimisation_is_a_strict_bool_of_the_options():
    with pytest.raises(ValueError):
        PlanOptions.model_validate({"contact_optimisation": "no"})
    assert (
        PlanOptions.model_validate({"contact_optimisation": False}).postprocessing().contact
        is False
    )


def test_auto_keeps_the_path_that_executes_faster(dock):
    robot = {"orientation": "plan", "schedule": "robot"}
    auto = plan_with_options(dock, PlanOptions(**robot)).data
    on = plan_with_options(dock, PlanOptions(**robot, contact_optimisation=True)).data
    assert auto["verdict"] == on["verdict"] == "certified"
    (first,) = auto["attempts"]
    choice = first["contact_optimisation"]
    assert choice.startswith("off: the local polish") and "platform joints at 150.0 mm" in choice
    off_mm, on_mm = (float(x) for x in re.findall(r"([0-9.]+) mm", choice)[1:3])
    assert off_mm < on_mm
    assert on["attempts"][0]["contact_optimisation"] is None  # asked for: no choice made
    # the polish's path turns near the start-goal turn, and the robot is done sooner
    assert auto["rotation_deg"] < 25.0 < 40.0 < on["rotation_deg"]
    assert auto["trajectory"]["duration_s"] < 0.7 * on["trajectory"]["duration_s"]
    # the measures are those of the two paths
    rho = 150.0
    for data, mm in ((auto, off_mm), (on, on_mm)):
        w = data["waypoints"]
        p = np.array(w["position_mm"])
        r = Rotation.from_euler(w["euler_convention"], w["euler_deg"], degrees=True).as_matrix()
        assert execution_measure_mm(p, r, rho) == pytest.approx(mm, abs=0.01)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-50, 50), min_size=3, max_size=3),
    st.floats(0.0, 3.0),
    st.floats(0.0, 200.0),
)
def test_execution_measure_is_travel_plus_rho_times_turn(d, angle, rho):
    start = np.array([0.0, 0.0, 600.0])
    p = np.stack([start, start + np.array(d)])
    r = np.stack([np.eye(3), Rotation.from_rotvec([0.0, angle, 0.0]).as_matrix()])
    got = execution_measure_mm(p, r, rho)
    assert got == pytest.approx(np.linalg.norm(d) + rho * angle, rel=1e-9, abs=1e-9)
    # split into two motions along the way: the same (straight translation, one axis)
    mid_p = 0.5 * (p[0] + p[1])
    mid_r = Rotation.from_rotvec([0.0, angle / 2, 0.0]).as_matrix()
    split = execution_measure_mm(np.stack([p[0], mid_p, p[1]]), np.stack([r[0], mid_r, r[1]]), rho)
    assert split == pytest.approx(got, rel=1e-9, abs=1e-9)
