"""The case schema: the example loads, bad input is rejected naming field, value and limit."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from app.schemas.case import CaseValidationError, load_case, validate_case
from app.services.cases import problem_from_case

ROOT = Path(__file__).resolve().parents[2]
PAPER = json.loads((ROOT / "examples" / "paper_case.json").read_text())
SHARED = ROOT.parent / "shared" / "cases" / "paper.json"


def _problems(data: dict[str, Any]) -> list[Any]:
    with pytest.raises(CaseValidationError) as info:
        validate_case(data)
    return info.value.problems


def test_example_is_the_paper_case() -> None:
    case = load_case(ROOT / "examples" / "paper_case.json")
    assert case.euler_convention == "ZYX"
    assert case.start.position_mm == [10.0, 10.0, 560.0]
    assert case.start.euler_deg == [12.0, 15.0, 10.0]
    assert case.goal.position_mm == [0.0, 0.0, 600.0]
    problem = problem_from_case(case)
    assert len(problem.scene.spheres) == 1
    assert problem.scene.spheres[0].radius_mm == pytest.approx(7.5)
    assert problem.scene.spheres[0].center_mm.tolist() == [5.0, 5.0, 580.0]


@pytest.mark.skipif(not SHARED.exists(), reason="shared/ reference cases not present")
def test_example_matches_shared_reference_case() -> None:
    ref = json.loads(SHARED.read_text())
    assert PAPER["start"] == ref["distal_start"]
    assert PAPER["goal"] == ref["proximal_goal"]
    box = ref["point_model"]["workspace_box_mm"]
    assert PAPER["workspace"] == {"low_mm": box["low"], "high_mm": box["high"]}
    (sphere,) = ref["point_model"]["spheres"]
    ob = PAPER["obstacles"][0]
    assert ob["center_mm"] == sphere["center_mm"]
    assert ob["radius_mm"] + ob["safety_margin_mm"] == sphere["radius_mm"]
    robot = ref["robot"]
    assert PAPER["robot"]["rod_length_min_mm"] == robot["rod_length_min_mm"]
    assert PAPER["robot"]["rod_length_max_mm"] == robot["rod_length_max_mm"]
    assert PAPER["robot"]["hinge_angle_max_deg"] == robot["hinge_angle_max_deg"]


def _mutated(path: list[Any], value: Any) -> dict[str, Any]:
    data = copy.deepcopy(PAPER)
    node: Any = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "field", "limit"),
    [
        (["obstacles", 0, "radius_mm"], -1.0, "obstacles[0].radius_mm", 0.01),
        # sizes below 0.01 mm (1e-300 passed and made the certificate divide by zero)
        (["obstacles", 0, "radius_mm"], 1e-300, "obstacles[0].radius_mm", 0.01),
        (["robot", "platform_radius_mm"], 1e-300, "robot.platform_radius_mm", 0.01),
        (["obstacles", 0, "safety_margin_mm"], -0.5, "obstacles[0].safety_margin_mm", 0.0),
        (["start", "position_mm"], [1.0, 2.0], "start.position_mm", 3),
        (["goal_tolerance_mm"], 0.0, "goal_tolerance_mm", 0.0),
        (["robot", "hinge_angle_max_deg"], 95.0, "robot.hinge_angle_max_deg", 90.0),
        (["robot", "platform_joint_angles_deg"], [0.0] * 5, "robot.platform_joint_angles_deg", 6),
        (["obstacles"], [PAPER["obstacles"][0]] * 201, "obstacles", 200),
    ],
)
def test_out_of_range_values_name_field_value_and_limit(
    path: list[Any], value: Any, field: str, limit: Any
) -> None:
    problems = _problems(_mutated(path, value))
    match = [p for p in problems if p.field == field]
    assert match, [p.field for p in problems]
    assert match[0].limit == limit


def test_a_fragment_or_bone_below_the_smallest_size_is_refused() -> None:
    """A 1e-300 mm fragment or a bone 1e-300 mm long was stored and its plans ended in NaN
    margins after a whole recovery ladder: refused at the edge, naming the field."""
    tiny = _mutated(["fragment"], {"radius_mm": 1e-300, "length_mm": 1e-300})
    fields = {p.field for p in _problems(tiny)}
    assert {"fragment.radius_mm", "fragment.length_mm"} <= fields, fields
    flat = copy.deepcopy(PAPER)
    flat["bone_cylinder"] = {
        "center_xy_mm": [0.0, 0.0],
        "radius_mm": 8.0,
        "z_min_mm": 0.0,
        "z_max_mm": 1e-300,
    }
    (p,) = [p for p in _problems(flat) if p.field == "bone_cylinder.z_max_mm"]
    assert "at least 0.01 mm" in p.message


@pytest.mark.parametrize("day0", ["9999-12-31", "1800-01-01"])
def test_a_start_date_without_room_for_a_prescription_is_refused(day0: str) -> None:
    """Every prescription day must have a date: 9999-12-31 was stored and the fixator job
    failed with an OverflowError."""
    problems = _problems({**PAPER, "start_date": day0})
    (p,) = [p for p in problems if p.field == "start_date"]
    assert day0 in p.message and "outside" in p.message
    assert validate_case({**PAPER, "start_date": "2027-03-01"}) is not None


def test_non_finite_numbers_are_rejected() -> None:
    data = _mutated(["start", "position_mm"], [float("nan"), 0.0, 560.0])
    (p,) = _problems(data)
    assert p.field == "start.position_mm[0]"
    assert "finite" in p.message


def test_min_below_max_is_enforced() -> None:
    problems = _problems(_mutated(["robot", "rod_length_min_mm"], 900.0))
    assert problems[0].field == "robot.rod_length_max_mm"
    assert "900" in problems[0].message
    problems = _problems(_mutated(["workspace", "high_mm"], [45.0, 45.0, 500.0]))
    assert problems[0].field == "workspace.high_mm"


def test_unknown_fields_and_other_conventions_rejected() -> None:
    assert _problems(_mutated(["colour"], "red"))[0].field == "colour"
    assert _problems(_mutated(["euler_convention"], "XYZ"))[0].field == "euler_convention"


def test_gimbal_lock_rejected() -> None:
    problems = _problems(_mutated(["start", "euler_deg"], [0.0, 90.0, 0.0]))
    assert problems[0].field == "start.euler_deg"
    assert "gimbal" in problems[0].message


def test_unreachable_start_names_rod_value_and_limit() -> None:
    data = _mutated(["robot", "rod_length_max_mm"], 700.0)
    problems = _problems(data)
    (p,) = [p for p in problems if p.field.startswith("start.rod_lengths")]
    assert p.field == "start.rod_lengths[4]"
    assert p.value == pytest.approx(706.548, abs=1e-3)
    assert p.limit == 700.0
    assert p.message == "rod 4 length 706.5 mm exceeds the 700 mm maximum at the start pose"


def test_start_inside_obstacle_or_outside_workspace_rejected() -> None:
    data = _mutated(["start", "position_mm"], [5.0, 5.0, 575.0])
    (p,) = _problems(data)
    assert p.field == "start.position_mm"
    assert "keep-out radius 7.5 mm" in p.message
    data = _mutated(["goal", "position_mm"], [0.0, 0.0, 630.0])
    problems = _problems(data)
    assert any(q.field == "goal.position_mm" and q.limit == [540.0, 620.0] for q in problems)


def test_invalid_json_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CaseValidationError) as info:
        load_case(bad)
    assert info.value.problems[0].field == "case"


# ------------------------------------------------------- margins as uniform offsets

ROD_1_NERVE = {
    "name": "nerve",
    "center_mm": [208.99565718, -85.51179162, 371.9089952],  # on rod 1, 290 mm from the fragment
    "radius_mm": 15.0,
}


def _with_bone(safety_mm: float = 0.5) -> dict[str, Any]:
    data = copy.deepcopy(PAPER)
    data["bone_cylinder"] = {
        "center_xy_mm": [0.0, 0.0],
        "radius_mm": 12.0,
        "z_min_mm": 620.0,
        "z_max_mm": 700.0,
        "safety_distance_mm": safety_mm,
    }
    return data


def test_bone_keeps_its_true_radius_and_carries_the_offset_and_the_problem_docks() -> None:
    data = _with_bone(0.5)
    data["fragment"] = {"radius_mm": 10.0, "length_mm": 50.0, "safety_distance_mm": 0.25}
    problem = problem_from_case(validate_case(data, reachability=False))
    bone = problem.scene.bone
    assert bone is not None and bone.radius_mm == 12.0 and bone.safety_distance_mm == 0.5
    assert problem.scene.fragment is not None
    assert problem.scene.fragment.safety_distance_mm == 0.25
    docks = problem.scene.dock_points_mm
    assert [d.tolist() for d in docks] == [[10.0, 10.0, 560.0], [0.0, 0.0, 600.0]]
    # without a bone nothing docks (the paper case is unchanged)
    assert problem_from_case(validate_case(PAPER)).scene.dock_points_mm == ()


def test_ring_tube_radius_is_optional_and_reaches_the_geometry() -> None:
    assert not problem_from_case(validate_case(PAPER)).scene.geometry.rings_modelled
    data = _mutated(["robot", "ring_tube_radius_mm"], 8.0)
    g = problem_from_case(validate_case(data)).scene.geometry
    assert g.rings_modelled and g.ring_tube_radius_mm == 8.0
    assert g.base_ring_radius_mm == 450.0 and g.platform_ring_radius_mm == 150.0
    (p,) = _problems(_mutated(["robot", "ring_tube_radius_mm"], -1.0))
    assert p.field == "robot.ring_tube_radius_mm"


def test_fields_document_the_uniform_offset() -> None:
    schema = json.dumps(
        __import__("app.schemas.case", fromlist=["CaseSpec"]).CaseSpec.model_json_schema()
    )
    assert "uniform offset of the bone solid" in schema
    assert "uniform offset of the fragment solid" in schema
    assert "leaves the rings out of the collision model" in schema


def test_start_with_a_rod_through_a_sphere_is_rejected_naming_rod_and_sphere() -> None:
    data = copy.deepcopy(PAPER)
    data["obstacles"].append(ROD_1_NERVE)
    (p,) = _problems(data)
    assert p.field == "start.position_mm"
    assert p.message.startswith("rod 1 passes 25.000 mm inside keep-out sphere 1 'nerve'")
    assert p.message.endswith("at the start pose")


def test_reachability_uses_the_planners_bone_rules() -> None:
    # the goal touches the bone's end face: a dock point, so the offset tapers to 0 there
    validate_case(_with_bone(0.5))
    # inside the true bone is never allowed, naming the field
    data = _with_bone(0.5)
    data["goal"]["position_mm"] = [0.0, 0.0, 610.0]
    data["bone_cylinder"]["z_min_mm"] = 605.0
    problems = _problems(data)
    assert any(
        p.field == "goal.position_mm" and "inside the proximal bone cylinder" in p.message
        for p in problems
    )
