"""Independent re-simulation of a fixator prescription as it is turned (shared by tests).

Each session's moves are applied strut by strut in the prescribed order, every strut's
change in small steps by Newton forward kinematics (``planning.robot``), independently of
``planning.fixator`` (which chose the order and checked it).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from planning.robot import HexapodGeometry, forward_kinematics_path
from planning.schedule import FixatorSchedule


def turned_moves(
    geometry: HexapodGeometry,
    sch: FixatorSchedule,
    position_mm: np.ndarray,
    rotation: np.ndarray,
    step_mm: float,
) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Per single-strut move: ``(day, positions (n + 1, 3), rotations (n, 3, 3))`` of the
    platform along it (positions start with the pose before the move). Checks as it goes
    that each session turns every strut once, that FK converges and that the rows'
    readings are the moves'."""
    q = sch.start_strut_lengths_mm.copy()
    p, r = np.asarray(position_mm, float).copy(), np.asarray(rotation, float).copy()
    for s in sch.sessions:
        assert len(set(s.order)) == len(s.order)
        for mv in s.moves:
            i = mv.strut - 1
            n = max(2, int(np.ceil(abs(mv.reading_mm - q[i]) / step_mm)) + 1)
            lengths = np.repeat(q[None, :], n, axis=0)
            lengths[:, i] = np.linspace(q[i], mv.reading_mm, n)
            fk = forward_kinematics_path(geometry, lengths, p, r)
            assert fk.all_converged
            yield s.day, np.concatenate([p[None, :], fk.position_mm]), fk.rotation
            q[i] = mv.reading_mm
            p, r = fk.position_mm[-1], fk.rotation[-1]
        assert np.allclose(q, s.readings_mm, atol=1e-9)  # the row's readings are the moves'
        assert np.allclose(p, s.position_mm, atol=1e-4)
