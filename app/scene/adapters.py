"""Conversions between the core's conventions and viser's (the only ones in the scene).

- Lengths: the core speaks mm; the viewer's scene is in metres (its camera,
  grid and clipping defaults are made for metres), so every coordinate sent to
  viser goes through :func:`m_from_mm`. Labels in the scene still say mm.
- Rotations: scipy's quaternions are scalar-last ``(x, y, z, w)``, viser's are
  scalar-first ``(w, x, y, z)``. The one adapter is
  :func:`planning.pose.quat_wxyz_from_matrix` (re-exported here as
  :func:`wxyz_from_matrix`); :func:`wxyz_from_xyzw` reorders a scipy quaternion.
- Euler angles only ever come from :mod:`planning.units` (``EULER_CONVENTION``)
  via :func:`planning.pose.matrix_from_euler_deg`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planning.pose import quat_wxyz_from_matrix

FloatArray = NDArray[np.float64]

M_PER_MM = 1e-3
"""Viewer scale: metres per millimetre."""


def m_from_mm(x_mm: ArrayLike) -> FloatArray:
    """Coordinates or lengths in mm to the viewer's metres (any shape)."""
    return np.asarray(x_mm, dtype=float) * M_PER_MM


def wxyz_from_matrix(rotation: ArrayLike) -> FloatArray:
    """``(..., 3, 3)`` rotation matrices to viser's ``(..., 4)`` ``wxyz`` (``w >= 0``)."""
    return quat_wxyz_from_matrix(rotation)


def wxyz_from_xyzw(q_xyzw: ArrayLike) -> FloatArray:
    """A scipy ``as_quat()`` quaternion ``(..., 4)`` ``(x, y, z, w)`` to ``(w, x, y, z)``."""
    q = np.asarray(q_xyzw, dtype=float)
    if q.shape[-1] != 4:
        raise ValueError(f"q_xyzw must have shape (..., 4), got {q.shape}")
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def wxyz_z_to(direction: ArrayLike) -> FloatArray:
    """``wxyz`` of the shortest rotation taking local +Z onto ``direction`` (3,).

    viser's cylinders have their height along local +Z; a rod from ``a`` to ``b``
    is a cylinder at ``(a + b) / 2`` with this rotation for ``b - a``.
    """
    v = np.asarray(direction, dtype=float)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n == 0.0:
        raise ValueError(f"direction must be a finite non-zero vector, got {v.tolist()}")
    v = v / n
    if v[2] < -1.0 + 1e-12:  # antiparallel: half turn about x
        return np.array([0.0, 1.0, 0.0, 0.0])
    # q = (1 + z.v, z x v), normalised; z x v = (-v_y, v_x, 0)
    q = np.array([1.0 + v[2], -v[1], v[0], 0.0])
    return np.asarray(q / np.linalg.norm(q), dtype=float)
