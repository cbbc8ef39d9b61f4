"""Strut-by-strut execution of a fixator adjustment session, and its safest order.

A patient sets a hexapod fixator's six struts *one at a time*. Between two
settings ``a`` (the readings before the session) and ``b`` (after it) the
fragment therefore does not move along a straight line: while strut ``i`` turns,
the other five struts hold their readings and the platform follows the
one-parameter forward-kinematics curve of that single length change.

Model
-----
* Only the struts whose reading changes are moved (``k <= 6`` of them). The state
  after some moves depends only on the *set* ``S`` of struts already moved
  (lengths ``b`` on ``S``, ``a`` elsewhere), so a session has ``2**k``
  intermediate states and ``k * 2**(k-1)`` single-strut moves (64 and 192 for
  ``k = 6``), whatever the order.
* Each state's pose is Newton forward kinematics
  (:func:`planning.robot.forward_kinematics`, warm-started from the session's
  starting pose). Each move is sampled along its strut length (the other five
  fixed) in steps of ``strut_step_mm`` and solved by forward kinematics
  warm-started from the pose of the move's first state; the sampling is refined
  (halving the strut step) until the largest body-point step
  ``|dp| + rho * dtheta`` between samples is at most ``resolution_mm``.
* Every move is checked as a continuous motion by
  :func:`planning.certify.pose_sequence_conditions`: every state condition of the
  robot certificate at the samples and, between samples, its rate bound. Whatever
  conditions it returns are used; none is named here.
* Travel of a move: ``sum |dp| + rho * dtheta`` over its samples, a bound on the
  path length of every point of the fragment (``rho``: farthest fragment point
  from the reference point; 0 without a fragment, i.e. the reference point's own
  path). Rotation of a move: ``sum dtheta``.

Choosing the order
------------------
Conditions of different units are combined lexicographically: an order is
*admissible* when every move passes every condition; among admissible orders the
one maximising the **worst clearance** (the smallest margin, mm, over all moves of
all conditions whose name contains ``"clearance"``, i.e. distances to keep-out
zones) is taken; ties go to the least travel. The search is exact and cheap:
each of the ``k * 2**(k-1)`` moves is evaluated once, and the max-min (bottleneck)
order is a dynamic programme over the subsets, ``best(S) = max_{i in S}
min(best(S - {i}), value(S - {i} -> S))`` with ``value = (passes, clearance)``
compared lexicographically. When no order is admissible, the same programme gives
the order whose first failing move is the least bad, and the failure names that
strut and its violated conditions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.certify import DEFAULT_CONDITION_NUMBER_MAX, pose_sequence_conditions
from planning.errors import InvalidInputError
from planning.pose import rotation_angle_rad
from planning.robot import forward_kinematics
from planning.scene import Scene
from planning.units import FloatArray

DEFAULT_STRUT_STEP_MM = 0.05
"""Initial sampling step along a single strut's length change, mm."""
DEFAULT_RESOLUTION_MM = 0.05
"""Largest body-point step between consecutive samples of a move, mm."""
_MAX_REFINE = 6


def fragment_radius_mm(scene: Scene) -> float:
    """Farthest point of the fragment from the reference point, mm (0 without a fragment)."""
    if scene.fragment is None:
        return 0.0
    return float(np.hypot(scene.fragment.radius_mm, scene.fragment.length_mm))


def is_clearance(name: str) -> bool:
    """A condition that measures distance to a keep-out zone (its name says so), mm."""
    return "clearance" in name


@dataclass(frozen=True)
class MoveCheck:
    """One single-strut move checked as a continuous motion.

    Attributes
    ----------
    strut : int
        0-based strut index.
    passed : bool
        Every condition held along the whole move (and FK converged at every sample).
    clearance_mm : float
        Worst margin of the clearance conditions along the move (+inf: none applies).
    worst_margins : dict of str to float
        Worst margin of every condition along the move (its own unit).
    failed : tuple of str
        Names of the violated conditions.
    travel_mm, rotation_rad : float
        Path-length bound of any fragment point, and the turned angle, along the move.
    end_position_mm : (3,) float
    end_rotation : (3, 3) float
        Pose at the end of the move (the next state).
    """

    strut: int
    passed: bool
    clearance_mm: float
    worst_margins: dict[str, float]
    failed: tuple[str, ...]
    travel_mm: float
    rotation_rad: float
    end_position_mm: FloatArray
    end_rotation: FloatArray


@dataclass(frozen=True)
class SessionPlan:
    """The chosen order of one session and its moves, in execution order.

    Attributes
    ----------
    order : tuple of int
        0-based struts in the order they are turned (only the struts that change).
    moves : tuple of MoveCheck
    passed : bool
        Every move of ``order`` passed every condition.
    clearance_mm : float
        Worst clearance over the session (min over its moves).
    travel_mm, rotation_rad : float
        Summed over the moves.
    n_moves_checked : int
        Distinct single-strut moves evaluated (``k * 2**(k-1)``).
    """

    order: tuple[int, ...]
    moves: tuple[MoveCheck, ...]
    passed: bool
    clearance_mm: float
    travel_mm: float
    rotation_rad: float
    n_moves_checked: int

    @property
    def end_position_mm(self) -> FloatArray:
        return self.moves[-1].end_position_mm

    @property
    def end_rotation(self) -> FloatArray:
        return self.moves[-1].end_rotation

    def first_failure(self) -> MoveCheck | None:
        """The first failing move of the order (None if the session passed)."""
        for m in self.moves:
            if not m.passed:
                return m
        return None


def _check_move(
    scene: Scene,
    lengths_from_mm: FloatArray,
    strut: int,
    target_mm: float,
    position_mm: FloatArray,
    rotation: FloatArray,
    condition_number_max: float,
    strut_step_mm: float,
    resolution_mm: float,
    rho_mm: float,
) -> MoveCheck:
    g = scene.geometry
    change = float(target_mm - lengths_from_mm[strut])
    n = max(2, int(np.ceil(abs(change) / strut_step_mm)) + 1)
    for _ in range(_MAX_REFINE):
        frac = np.linspace(0.0, 1.0, n)
        q = np.repeat(lengths_from_mm[None, :], n, axis=0)
        q[:, strut] = lengths_from_mm[strut] + frac * change
        fk = forward_kinematics(g, q, position_mm, rotation)
        seq = pose_sequence_conditions(
            scene, fk.position_mm, fk.rotation, frac, condition_number_max, fk.converged
        )
        if seq.max_point_step_mm <= resolution_mm or not fk.all_converged:
            break
        n = 2 * n - 1
    dp = np.linalg.norm(np.diff(fk.position_mm, axis=0), axis=1)
    dth = rotation_angle_rad(fk.rotation[:-1], fk.rotation[1:])
    worst = {c.name: c.worst_margin for c in seq.conditions}
    failed = tuple(c.name for c in seq.conditions if not c.passed)
    clear = [c.worst_margin for c in seq.conditions if is_clearance(c.name)]
    return MoveCheck(
        strut=strut,
        passed=not failed and fk.all_converged,
        clearance_mm=float(min(clear)) if clear else float("inf"),
        worst_margins=worst,
        failed=failed if fk.all_converged else (*failed, "forward_kinematics"),
        travel_mm=float(np.sum(dp + rho_mm * dth)),
        rotation_rad=float(np.sum(dth)),
        end_position_mm=fk.position_mm[-1].copy(),
        end_rotation=fk.rotation[-1].copy(),
    )


def plan_session(
    scene: Scene,
    lengths_from_mm: FloatArray,
    lengths_to_mm: FloatArray,
    position_mm: FloatArray,
    rotation: FloatArray,
    condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX,
    strut_step_mm: float = DEFAULT_STRUT_STEP_MM,
    resolution_mm: float = DEFAULT_RESOLUTION_MM,
) -> SessionPlan:
    """Safest order to turn the struts from ``lengths_from_mm`` to ``lengths_to_mm``.

    Parameters
    ----------
    scene : Scene
        The real scene (not the planner's inflated one).
    lengths_from_mm, lengths_to_mm : (6,) float
        Strut lengths before and after the session, mm. At least one must differ.
    position_mm : (3,) float
    rotation : (3, 3) float
        Pose (base frame) of the platform at ``lengths_from_mm``.
    condition_number_max : float
        Bound of the certificate's condition-number condition.
    strut_step_mm, resolution_mm : float
        Sampling of each move (module docstring).

    Returns
    -------
    SessionPlan
        The max-min clearance order among the admissible ones (module docstring),
        or, when none is admissible, the least bad (``passed`` false).
    """
    a = np.asarray(lengths_from_mm, dtype=float).reshape(6)
    b = np.asarray(lengths_to_mm, dtype=float).reshape(6)
    if not (strut_step_mm > 0 and resolution_mm > 0):
        raise InvalidInputError(
            f"strut_step_mm and resolution_mm must be > 0, got {strut_step_mm}, {resolution_mm}"
        )
    struts = [i for i in range(6) if abs(b[i] - a[i]) > 1e-12]
    if not struts:
        raise InvalidInputError("a session must change at least one strut")
    k = len(struts)
    n_states = 1 << k
    rho = fragment_radius_mm(scene)

    def lengths(mask: int) -> FloatArray:
        q = a.copy()
        for j, s in enumerate(struts):
            if mask >> j & 1:
                q[s] = b[s]
        return q

    # poses of the 2**k intermediate states (FK from the session's starting pose)
    q_states = np.stack([lengths(m) for m in range(n_states)])
    fk = forward_kinematics(scene.geometry, q_states, position_mm, rotation)
    state_p, state_r = fk.position_mm, fk.rotation
    state_p[0], state_r[0] = np.asarray(position_mm, float), np.asarray(rotation, float)

    moves: dict[tuple[int, int], MoveCheck] = {}
    for mask in range(n_states):
        for j, s in enumerate(struts):
            if mask >> j & 1:
                continue
            moves[(mask, j)] = _check_move(
                scene,
                q_states[mask],
                s,
                float(b[s]),
                state_p[mask],
                state_r[mask],
                condition_number_max,
                strut_step_mm,
                resolution_mm,
                rho,
            )

    # bottleneck DP over subsets: key = (passes, worst clearance, -travel)
    Key = tuple[int, float, float]
    best: list[Key | None] = [None] * n_states
    pred: list[tuple[int, int]] = [(-1, -1)] * n_states
    best[0] = (1, float("inf"), 0.0)
    for mask in range(1, n_states):
        for j in range(k):
            if not mask >> j & 1:
                continue
            prev = mask & ~(1 << j)
            bp = best[prev]
            assert bp is not None  # every subset of mask is smaller than mask
            mv = moves[(prev, j)]
            key: Key = (
                min(bp[0], int(mv.passed)),
                min(bp[1], mv.clearance_mm),
                bp[2] - mv.travel_mm,
            )
            cur = best[mask]
            if cur is None or key > cur:
                best[mask], pred[mask] = key, (prev, j)
    order: list[int] = []
    seq: list[MoveCheck] = []
    mask = n_states - 1
    while mask:
        prev, j = pred[mask]
        order.append(struts[j])
        seq.append(moves[(prev, j)])
        mask = prev
    order.reverse()
    seq.reverse()
    final = best[n_states - 1]
    assert final is not None
    return SessionPlan(
        order=tuple(order),
        moves=tuple(seq),
        passed=bool(final[0]),
        clearance_mm=float(final[1]),
        travel_mm=float(sum(m.travel_mm for m in seq)),
        rotation_rad=float(sum(m.rotation_rad for m in seq)),
        n_moves_checked=len(moves),
    )
