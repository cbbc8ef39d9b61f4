"""The prescription's last readings: the graduation lattice point nearest the goal in pose.

:func:`planning.schedule.final_readings` picks, among the floor/ceil roundings of the goal's
strut lengths and their neighbours one graduation out, the point whose forward-kinematics
pose is nearest the goal (worst of the position and rotation errors, each relative to its
tolerance), admitting only readings in range whose pose passes the state conditions.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planning.certify import pose_sequence_conditions
from planning.pose import Pose, rotation_angle_rad
from planning.residual import geometry_with_mounting
from planning.robot import default_geometry, forward_kinematics, rod_lengths_mm
from planning.scene import Box, Scene, Sphere
from planning.schedule import FinalReadings, final_readings
from planning.units import deg_from_rad

G0 = default_geometry()
GOAL = Pose.from_euler_deg([0.0, 0.0, 600.0], [0.0, 0.0, 0.0])
GRAD_MM = 0.5
ROT_TOL_DEG = 0.5


def _scene(geometry: object = G0, spheres: tuple[Sphere, ...] = ()) -> Scene:
    return Scene(
        workspace=Box(np.array([-35.0, -35.0, 540.0]), np.array([45.0, 45.0, 620.0])),
        geometry=geometry,  # type: ignore[arg-type]
        spheres=spheres,
    )


def _errors(geometry: object, q_mm: np.ndarray, goal: Pose) -> tuple[float, float]:
    fk = forward_kinematics(geometry, q_mm, goal.position_mm, goal.rotation)  # type: ignore[arg-type]
    assert fk.all_converged
    e_mm = float(np.linalg.norm(fk.position_mm[0] - goal.position_mm))
    e_deg = float(deg_from_rad(rotation_angle_rad(fk.rotation[0], goal.rotation)))
    return e_mm, e_deg


def _worst(e_mm: float, e_deg: float, grad_mm: float = GRAD_MM) -> float:
    return max(e_mm / grad_mm, e_deg / ROT_TOL_DEG)


def _final(scene: Scene, goal: Pose, grad_mm: float = GRAD_MM) -> FinalReadings:
    return final_readings(
        scene, goal.position_mm, goal.rotation, np.full(6, grad_mm), grad_mm, ROT_TOL_DEG
    )


def _mounting(rng: np.random.Generator, mm: float = 2.0, deg: float = 1.5) -> Pose:
    d, w = rng.normal(size=3), rng.normal(size=3)
    return Pose.from_euler_deg(mm * d / np.linalg.norm(d), deg * w / np.linalg.norm(w))


offset = st.floats(-4.0, 4.0, allow_nan=False)
tilt = st.floats(-6.0, 6.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(offset, offset, offset, tilt, tilt, tilt, st.sampled_from([0.25, 0.5, 1.0]))
def test_the_chosen_readings_are_on_the_scale_and_never_worse_than_rounding(
    x: float, y: float, z: float, a: float, b: float, c: float, grad_mm: float
) -> None:
    goal = Pose.from_euler_deg([x, y, 595.0 + z], [a, b, c])
    fin = _final(_scene(), goal, grad_mm)
    assert not fin.rounded
    q = fin.readings_mm
    np.testing.assert_allclose(q / grad_mm, np.round(q / grad_mm), atol=1e-9)
    t = rod_lengths_mm(G0, goal.position_mm, goal.rotation)[0]
    base = np.floor(t / grad_mm) * grad_mm
    assert np.all(q >= base - grad_mm - 1e-9) and np.all(q <= base + 2 * grad_mm + 1e-9)
    # the reported errors are the FK pose of the readings against the goal
    e_mm, e_deg = _errors(G0, q, goal)
    assert abs(e_mm - fin.position_error_mm) <= 1e-9
    assert abs(e_deg - fin.rotation_error_deg) <= 1e-9
    assert fin.farthest_error_mm == fin.position_error_mm  # no fragment: rho = 0
    # the per-strut rounding is one of the candidates: the choice is at least as good
    p_mm, p_deg = _errors(G0, np.round(t / grad_mm) * grad_mm, goal)
    assert _worst(e_mm, e_deg, grad_mm) <= _worst(p_mm, p_deg, grad_mm) + 1e-9


def test_mountings_at_the_default_graduation_golden() -> None:
    """Residual goals (the fragment geometry of random 2 mm / 1.5 deg mountings): the
    lattice choice stays within 0.21 mm / 0.2 deg where the per-strut rounding leaves up
    to 0.56 mm (more than one graduation) on these 40 mountings."""
    rng = np.random.default_rng(1)
    ours, plain = [], []
    for _ in range(40):
        g = geometry_with_mounting(G0, _mounting(rng))
        fin = _final(_scene(g), GOAL)
        assert not fin.rounded
        ours.append((fin.position_error_mm, fin.rotation_error_deg))
        t = rod_lengths_mm(g, GOAL.position_mm, GOAL.rotation)[0]
        plain.append(_errors(g, np.round(t / GRAD_MM) * GRAD_MM, GOAL))
    o, p = np.array(ours), np.array(plain)
    assert np.max(o[:, 0]) <= 0.21 and np.max(o[:, 1]) <= 0.2
    assert np.max(p[:, 0]) > GRAD_MM  # the failure the lattice choice removes
    assert np.all(np.maximum(o[:, 0], o[:, 1]) <= np.maximum(p[:, 0], p[:, 1]) + 1e-9)
    assert np.median(np.maximum(o[:, 0], o[:, 1])) < 0.8 * np.median(np.maximum(p[:, 0], p[:, 1]))


def test_readings_beyond_a_strut_limit_are_not_chosen() -> None:
    """With the strut maximum just above the goal's lengths, no reading passes it."""
    t = rod_lengths_mm(G0, GOAL.position_mm, GOAL.rotation)[0]  # 691.82 mm each
    free = _final(_scene(), GOAL)
    assert np.max(free.readings_mm) > np.floor(t[0] / GRAD_MM) * GRAD_MM  # some ceil reading
    cap = float(np.floor(t[0] / GRAD_MM) * GRAD_MM + 0.1)  # 691.6 mm: every ceil is out
    g = dataclasses.replace(G0, rod_length_max_mm=cap)
    fin = _final(_scene(g), GOAL)
    assert not fin.rounded
    assert np.all(fin.readings_mm <= cap)
    e_mm, e_deg = _errors(g, fin.readings_mm, GOAL)
    assert abs(e_mm - fin.position_error_mm) <= 1e-9 and abs(e_deg - fin.rotation_error_deg) <= 1e-9


def test_a_pose_that_violates_clearance_is_not_chosen() -> None:
    """A keep-out sphere just clear of the goal: the best lattice pose in free space
    enters it, so the choice is another one, whose pose passes every state condition."""
    free = _final(_scene(), GOAL)
    p = free.position_mm
    d = (p - GOAL.position_mm) / np.linalg.norm(p - GOAL.position_mm)
    # a sphere whose surface lies between the goal and the free choice's reference point
    gap = 0.5 * free.position_error_mm
    sphere = Sphere(GOAL.position_mm + d * (gap + 5.0), 5.0)
    scene = _scene(spheres=(sphere,))
    goal_ok = pose_sequence_conditions(scene, GOAL.position_mm[None], GOAL.rotation[None], [0.0])
    assert all(c.passed for c in goal_ok.conditions)
    bad = pose_sequence_conditions(scene, p[None], free.rotation[None], [0.0])
    assert not all(c.passed for c in bad.conditions)
    fin = _final(scene, GOAL)
    assert not fin.rounded
    assert not np.allclose(fin.readings_mm, free.readings_mm)
    ok = pose_sequence_conditions(scene, fin.position_mm[None], fin.rotation[None], [0.0])
    assert all(c.passed for c in ok.conditions)


def test_no_admissible_point_keeps_the_rounding_and_says_so() -> None:
    """A goal inside a keep-out sphere: no lattice pose passes; the plain rounding is
    returned, marked ``rounded`` (the prescription's own checks then refuse the moves)."""
    scene = _scene(spheres=(Sphere(GOAL.position_mm.copy(), 3.0),))
    fin = _final(scene, GOAL)
    t = rod_lengths_mm(G0, GOAL.position_mm, GOAL.rotation)[0]
    assert fin.rounded
    np.testing.assert_allclose(fin.readings_mm, np.round(t / GRAD_MM) * GRAD_MM)
