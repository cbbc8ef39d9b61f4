"""A stored plan as the scene plays it: poses from the stored trajectory and prescription."""

from __future__ import annotations

from typing import Any

import numpy as np
from scene_support import paper_case

from app.scene.content import plan_content
from planning.pose import matrix_from_euler_deg, rotation_angle_rad
from planning.robot import forward_kinematics, inverse_kinematics


def test_at_a_sample_time_the_pose_is_the_stored_fk_pose(robot_plan: dict[str, Any]) -> None:
    c = plan_content(paper_case(), robot_plan)
    traj = robot_plan["trajectory"]
    g = c.geometry
    for k in (0, 7, len(traj["t_s"]) // 2, len(traj["t_s"]) - 1):
        state = c.motion.state_at(traj["t_s"][k])
        np.testing.assert_allclose(state.position_mm, traj["fk_position_mm"][k], atol=1e-9)
        r = matrix_from_euler_deg(traj["fk_euler_deg"][k])
        assert float(rotation_angle_rad(state.rotation, r)) < 1e-9
        # the stored rod lengths give that pose (Newton FK, computed here independently)
        fk = forward_kinematics(g, traj["rod_lengths_mm"][k], [0.0, 0.0, 580.0])
        np.testing.assert_allclose(fk.position_mm[0], state.position_mm, atol=1e-4)
        np.testing.assert_allclose(state.rod_lengths_mm, traj["rod_lengths_mm"][k], atol=1e-4)
    np.testing.assert_allclose(c.motion.state_at(0.0).position_mm, [10.0, 10.0, 560.0], atol=1e-6)
    np.testing.assert_allclose(c.motion.state_at(1e9).position_mm, [0.0, 0.0, 600.0], atol=1e-3)


def test_between_samples_the_rods_give_the_pose(robot_plan: dict[str, Any]) -> None:
    c = plan_content(paper_case(), robot_plan)
    t = np.asarray(robot_plan["trajectory"]["t_s"])
    lengths = np.asarray(robot_plan["trajectory"]["rod_lengths_mm"])
    for k in (3, 100, 300):
        tm = 0.5 * (t[k] + t[k + 1])
        state = c.motion.state_at(tm)
        ik = inverse_kinematics(c.geometry, state.position_mm, state.rotation)
        np.testing.assert_allclose(ik.rod_lengths_mm[0], c.motion.lengths_at(tm), atol=1e-8)
        # and those rods lie between the neighbouring samples' (the curve is smooth)
        lo = np.minimum(lengths[k], lengths[k + 1]) - 1e-3
        hi = np.maximum(lengths[k], lengths[k + 1]) + 1e-3
        assert np.all((lo <= state.rod_lengths_mm) & (state.rod_lengths_mm <= hi))


def test_fixator_steps_turn_one_strut_at_a_time(fixator_plan: dict[str, Any]) -> None:
    c = plan_content(paper_case(), fixator_plan)
    fx = c.fixator
    assert fx is not None
    rows = fixator_plan["schedule"]["rows"]
    assert len(fx.steps) == 1 + sum(len(r["moves"]) for r in rows)
    for a, b in zip(fx.steps[:-1], fx.steps[1:], strict=True):
        changed = np.flatnonzero(np.abs(b.lengths_after_mm - a.lengths_after_mm) > 1e-9)
        assert set(changed) <= {b.strut - 1}
        np.testing.assert_array_equal(b.lengths_before_mm, a.lengths_after_mm)
    # the pose after each day's last move is the one the prescription reports (4 decimals)
    for row in rows[1:40]:
        k = max(
            i for i, s in enumerate(fx.steps) if (s.day, s.session) == (row["day"], row["session"])
        )
        np.testing.assert_allclose(fx.steps[k].position_mm, row["position_mm"], atol=2e-4)
    # half-way through a move, that strut is half-way between its readings
    k = 5
    state = fx.state_at(k - 0.5)
    s = fx.steps[k]
    mid = 0.5 * (s.lengths_before_mm + s.lengths_after_mm)
    np.testing.assert_allclose(state.rod_lengths_mm, mid, atol=1e-8)
    assert fx.step_at(k - 0.5) == (k, 0.5)
    assert fx.step_of_day_end(1) == len(rows[1]["moves"])


def test_a_plan_without_trajectory_plays_along_its_waypoints(robot_plan: dict[str, Any]) -> None:
    plan = {k: v for k, v in robot_plan.items() if k not in ("trajectory", "smoothed")}
    c = plan_content(paper_case(), plan)
    assert c.motion.unit == "mm"
    wp = np.asarray(plan["waypoints"]["position_mm"])
    np.testing.assert_allclose(c.motion.state_at(0.0).position_mm, wp[0], atol=1e-9)
    np.testing.assert_allclose(c.motion.state_at(c.motion.end).position_mm, wp[-1], atol=1e-9)
    assert abs(c.motion.end - robot_plan["path_length_mm"]) < 1e-3
