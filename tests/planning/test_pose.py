"""Euler convention, quaternion adapter, interpolation and the pose metric."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planning.errors import InvalidInputError
from planning.pose import (
    Pose,
    distance_mm,
    euler_deg_from_matrix,
    interpolate,
    matrix_from_euler_deg,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    rotation_angle_rad,
)
from planning.units import EULER_CONVENTION

angles_z = st.floats(-179.0, 179.0)
angles_y = st.floats(-89.0, 89.0)  # away from the Z-Y-X gimbal lock at +-90 deg


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def test_convention_is_intrinsic_zyx() -> None:
    assert EULER_CONVENTION == "ZYX"
    z, y, x = np.deg2rad([12.0, 15.0, 10.0])
    expected = _rz(z) @ _ry(y) @ _rx(x)
    np.testing.assert_allclose(matrix_from_euler_deg([12.0, 15.0, 10.0]), expected, atol=1e-15)


@given(angles_z, angles_y, angles_z)
def test_euler_round_trip_away_from_gimbal_lock(z: float, y: float, x: float) -> None:
    back = euler_deg_from_matrix(matrix_from_euler_deg([z, y, x]))
    np.testing.assert_allclose(back, [z, y, x], atol=1e-9)


@given(angles_z, st.floats(-180.0, 180.0), angles_z)
def test_quaternion_adapter_round_trip_scalar_first(z: float, y: float, x: float) -> None:
    r = matrix_from_euler_deg([z, y, x])
    q = quat_wxyz_from_matrix(r)
    assert q[0] >= 0.0
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-12)
    np.testing.assert_allclose(matrix_from_quat_wxyz(q), r, atol=1e-12)


def test_quaternion_order_is_wxyz() -> None:
    half = np.deg2rad(90.0) / 2
    q = quat_wxyz_from_matrix(_rz(np.deg2rad(90.0)))
    np.testing.assert_allclose(q, [np.cos(half), 0.0, 0.0, np.sin(half)], atol=1e-12)


def test_interpolation_hits_endpoints_and_is_linear_and_slerp() -> None:
    a = Pose.from_euler_deg([10, 10, 560], [12, 15, 10])
    b = Pose.from_euler_deg([0, 0, 600], [0, 0, 0])
    pos, rot = interpolate(a, b, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(pos[0], a.position_mm)
    np.testing.assert_allclose(pos[2], b.position_mm)
    np.testing.assert_allclose(pos[1], [5, 5, 580])
    np.testing.assert_allclose(rot[0], a.rotation, atol=1e-12)
    np.testing.assert_allclose(rot[2], b.rotation, atol=1e-12)
    total = rotation_angle_rad(a.rotation, b.rotation)
    np.testing.assert_allclose(rotation_angle_rad(a.rotation, rot[1]), total / 2, atol=1e-12)


def test_distance_metric_mm_plus_weighted_angle() -> None:
    a = Pose.from_euler_deg([0, 0, 0], [0, 0, 0])
    b = Pose.from_euler_deg([3, 4, 0], [90, 0, 0])
    assert distance_mm(a, b, rotation_weight_mm_per_rad=10.0) == pytest.approx(5 + 10 * np.pi / 2)


@pytest.mark.parametrize("position", [[0, 0], [0, 0, float("nan")], [[0, 0, 0], [1, 1, 1]]])
def test_pose_rejects_bad_position(position: object) -> None:
    with pytest.raises(InvalidInputError):
        Pose(np.asarray(position, dtype=float))


def test_pose_rejects_improper_rotation() -> None:
    with pytest.raises(InvalidInputError):
        Pose(np.zeros(3), np.diag([1.0, 1.0, -1.0]))
