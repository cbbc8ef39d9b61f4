"""The viewer's conventions: mm -> m, rotation matrices and scipy quaternions -> viser wxyz."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from viser import transforms as vtf

from app.scene.adapters import M_PER_MM, m_from_mm, wxyz_from_matrix, wxyz_from_xyzw, wxyz_z_to
from planning.pose import matrix_from_euler_deg

angle = st.floats(-179.0, 179.0)
tilt = st.floats(-85.0, 85.0)


@given(angle, tilt, angle)
def test_viser_reads_our_wxyz_as_the_same_rotation(z: float, y: float, x: float) -> None:
    r = matrix_from_euler_deg([z, y, x])
    q = wxyz_from_matrix(r)
    np.testing.assert_allclose(vtf.SO3(q).as_matrix(), r, atol=1e-12)
    assert q[0] >= 0.0


@given(angle, tilt, angle)
def test_scipy_xyzw_reordered_is_the_same_quaternion(z: float, y: float, x: float) -> None:
    r = matrix_from_euler_deg([z, y, x])
    q = wxyz_from_xyzw(Rotation.from_matrix(r).as_quat())
    np.testing.assert_allclose(np.abs(q @ wxyz_from_matrix(r)), 1.0, atol=1e-12)


def test_quaternion_order_is_scalar_first() -> None:
    q = wxyz_from_matrix(matrix_from_euler_deg([90.0, 0.0, 0.0]))
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(wxyz_from_xyzw([0.0, 0.0, 0.0, 1.0]), [1.0, 0.0, 0.0, 0.0])


@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
def test_z_axis_is_taken_onto_the_direction(d: list[float]) -> None:
    v = np.asarray(d)
    if np.linalg.norm(v) < 1e-3:
        v = np.array([0.0, 0.0, -1.0])
    rz = vtf.SO3(wxyz_z_to(v)).as_matrix() @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(rz, v / np.linalg.norm(v), atol=1e-9)


def test_antiparallel_and_zero_directions() -> None:
    rz = vtf.SO3(wxyz_z_to([0.0, 0.0, -2.0])).as_matrix()[:, 2]
    np.testing.assert_allclose(rz, [0.0, 0.0, -1.0], atol=1e-12)
    try:
        wxyz_z_to([0.0, 0.0, 0.0])
    except ValueError as err:
        assert "non-zero" in str(err)
    else:
        raise AssertionError("a zero direction must be refused")


def test_millimetres_to_viewer_metres() -> None:
    assert M_PER_MM == 1e-3
    np.testing.assert_allclose(m_from_mm([450.0, -12.5, 600.0]), [0.45, -0.0125, 0.6])
