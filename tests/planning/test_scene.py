"""The planning scene and its inflation by an execution buffer."""

from __future__ import annotations

import numpy as np
import pytest

from planning.errors import InvalidInputError
from planning.pose import Pose
from planning.scene import (
    BoneCylinder,
    Box,
    PlanningProblem,
    Scene,
    Sphere,
    inflated,
    inflated_problem,
)


def _scene() -> Scene:
    return Scene(
        workspace=Box(np.array([-35.0, -35.0, 540.0]), np.array([45.0, 45.0, 620.0])),
        spheres=(Sphere(np.array([5.0, 5.0, 580.0]), 7.5, "nerve"),),
        bone=BoneCylinder(np.array([0.0, 0.0]), 10.0, 600.0, 700.0, safety_distance_mm=0.25),
    )


def test_inflation_grows_every_keep_out_zone_and_nothing_else() -> None:
    scene = _scene()
    big = inflated(scene, 0.5)
    assert big.spheres[0].radius_mm == pytest.approx(8.0)
    assert big.spheres[0].name == "nerve"
    np.testing.assert_array_equal(big.spheres[0].center_mm, scene.spheres[0].center_mm)
    # the bone grows its uniform offset (end faces too), never its true radius
    assert big.bone is not None and big.bone.radius_mm == 10.0
    assert big.bone.safety_distance_mm == pytest.approx(0.75)
    assert big.bone.z_min_mm == 600.0 and big.bone.z_max_mm == 700.0
    assert big.workspace is scene.workspace and big.geometry is scene.geometry
    assert scene.spheres[0].radius_mm == 7.5  # the original is untouched
    assert inflated(scene, 0.0) is scene


def test_inflated_problem_keeps_start_and_goal() -> None:
    start = Pose.from_euler_deg([10, 10, 560], [12, 15, 10])
    goal = Pose.from_euler_deg([0, 0, 600], [0, 0, 0])
    p = inflated_problem(PlanningProblem(_scene(), start, goal), 1.0)
    assert p.start is start and p.goal is goal
    assert p.scene.spheres[0].radius_mm == pytest.approx(8.5)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_inflation_rejects_bad_buffer(bad: float) -> None:
    with pytest.raises(InvalidInputError):
        inflated(_scene(), bad)


def test_box_contains_is_inclusive() -> None:
    box = _scene().workspace
    assert box.contains(np.array([[45.0, 45.0, 620.0], [45.01, 0.0, 600.0]])).tolist() == [
        True,
        False,
    ]
