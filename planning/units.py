"""The one place where units and the Euler convention are defined.

Edges of the system (API, UI, files) speak millimetres, degrees and seconds.
Inside the core, angles are radians. Nothing else in the code base converts.

Euler convention
----------------
``EULER_CONVENTION = "ZYX"`` in the spelling of
:meth:`scipy.spatial.transform.Rotation.from_euler`: upper case means
*intrinsic* rotations. ``euler_deg = [a, b, c]`` means: rotate by ``a`` about
Z, then by ``b`` about the new Y, then by ``c`` about the newest X, i.e.
``R = Rz(a) @ Ry(b) @ Rx(c)``. This is the Z-Y-X (yaw, pitch, roll) set the
seed paper's Jacobian implies (its Euler-rate matrix has the columns of
``Rz Ry x``, ``Rz y`` and ``z``). The paper's relative angles 12, 15, 10 deg
are read in this order: 12 deg about Z, 15 deg about Y', 10 deg about X''.
Gimbal lock is at ``b = +-90 deg``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

EULER_CONVENTION = "ZYX"
"""Intrinsic Z-Y-X Euler angles, ``[about Z, about Y', about X'']`` (scipy spelling)."""

FloatArray = NDArray[np.float64]


def rad_from_deg(angle_deg: ArrayLike) -> FloatArray:
    """Degrees to radians, any shape."""
    return np.asarray(np.deg2rad(np.asarray(angle_deg, dtype=float)), dtype=float)


def deg_from_rad(angle_rad: ArrayLike) -> FloatArray:
    """Radians to degrees, any shape."""
    return np.asarray(np.rad2deg(np.asarray(angle_rad, dtype=float)), dtype=float)
