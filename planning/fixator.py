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
  ``|dp| + rho * dtheta`` between samples is at most ``resolution_mm``. A move
  that fails by less than ``resolution_mm`` (the between-sample bound costs up to
  half of it) is re-checked 8 times finer and judged on that.
* Every move is checked as a continuous motion by
  :func:`planning.certify.pose_sequence_conditions`: every state condition of the
  robot certificate at the samples and, between samples, its rate bound. Whatever
  conditions it returns are used; none is named here. A session's moves are checked
  in one batch (:func:`planning.certify.pose_sequences_conditions`, the same results
  as one call per move): with every strut changing (graduation 0) a session is 192
  moves, and one call each took the paper case with a second sphere near the path
  61 s for its 218 sessions (now 14 s, the same prescription;
  ``python benchmarks/bench_fixator.py --graduation-mm 0 --extra-sphere ...``).
* Travel of a move: ``sum |dp| + rho * dtheta`` over its consecutive samples.
  Each term bounds how far any fragment point moves between two samples
  (``rho``: farthest fragment point from the reference point; 0 without a
  fragment, i.e. the reference point's own path), so the sum is the path length
  of the farthest point measured on the samples (a polyline, <= ``resolution_mm``
  per step; equal to the arc length to second order in that step). Rotation of
  a move: ``sum dtheta``.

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
compared lexicographically (:func:`max_min_order`; exact for the admissible
orders, checked against brute force over all permutations in the tests). When no
order is admissible, the same programme gives an order whose failing moves keep
good clearance, and the failure names its first failing strut and conditions.

Passes
------
:func:`plan_passes` splits a session into passes that each turn every strut part
of the way (readings on the scale), each pass ordered as above: the motion then
stays nearer the straight one, for the price of more turns.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from planning.certify import (
    DEFAULT_CONDITION_NUMBER_MAX,
    SequenceConditions,
    pose_sequence_conditions,
    pose_sequences_conditions,
)
from planning.errors import InvalidInputError
from planning.pose import rotation_angle_rad
from planning.robot import forward_kinematics, forward_kinematics_path, jacobian
from planning.scene import Scene
from planning.units import FloatArray

DEFAULT_STRUT_STEP_MM = 0.05
"""Initial sampling step along a single strut's length change, mm."""
DEFAULT_RESOLUTION_MM = 0.05
"""Largest body-point step between consecutive samples of a move, mm."""
_MAX_REFINE = 6
_FINE_FACTOR = 8  # a move that fails by less than the resolution is re-sampled this much finer


def fragment_radius_mm(scene: Scene) -> float:
    """Farthest point of the fragment from the reference point, mm (0 without a fragment)."""
    if scene.fragment is None:
        return 0.0
    return float(np.hypot(scene.fragment.radius_mm, scene.fragment.length_mm))


def is_clearance(name: str) -> bool:
    """A condition that measures distance to a keep-out zone (its name says so), mm."""
    return "clearance" in name


@dataclass(frozen=True)
class TrackedPoints:
    """Points whose travel is measured along every move (structures at risk).

    Point ``s`` is fixed to the platform at ``points_mm[s]`` (platform frame, mm);
    its travel along a move is ``weights[s]`` times the path length of that
    platform point on the move's samples (``sum_k |x_{k+1} - x_k|``,
    ``x_k = P_k + R_k p_s``), the same samples the fragment's travel is measured
    on. A soft-tissue point that follows the fragment by the fraction ``w``
    (:mod:`planning.treatment`) is the fragment point that coincides with it at
    the start, weighted by ``w``.

    Attributes
    ----------
    points_mm : (S, 3) float
    weights : (S,) float in [0, 1]
    """

    points_mm: FloatArray
    weights: FloatArray

    def __post_init__(self) -> None:
        p = np.asarray(self.points_mm, dtype=float).reshape(-1, 3)
        w = np.asarray(self.weights, dtype=float).reshape(-1)
        if w.shape[0] != p.shape[0] or not (np.all(np.isfinite(p)) and np.all(np.isfinite(w))):
            raise InvalidInputError(
                f"tracked points need (S, 3) finite points and (S,) weights, got {p.shape} "
                f"and {w.shape}"
            )
        object.__setattr__(self, "points_mm", p)
        object.__setattr__(self, "weights", w)

    def __len__(self) -> int:
        return int(self.points_mm.shape[0])

    def travel_mm(self, positions_mm: FloatArray, rotations: FloatArray) -> FloatArray:
        """``(S,)`` travel of each point along the sampled poses ``(N, 3)``, ``(N, 3, 3)``."""
        if len(self) == 0 or positions_mm.shape[0] < 2:
            return np.zeros(len(self))
        x = positions_mm[:, None, :] + np.einsum("nij,sj->nsi", rotations, self.points_mm)
        step = np.linalg.norm(np.diff(x, axis=0), axis=2)  # (N-1, S)
        return np.asarray(self.weights * step.sum(axis=0), dtype=float)

    def rates_mm(self, inverse_jacobian: FloatArray, rotation: FloatArray) -> FloatArray:
        """First-order travel per mm of each strut's change, ``(S, 6)``.

        ``inverse_jacobian`` ``(6, 6)``: columns are the platform twist ``[dp, w]``
        per mm of strut ``i``; a point ``R p`` then moves ``|dp + w x R p|``.
        """
        if len(self) == 0:
            return np.zeros((0, 6))
        arm = (np.asarray(rotation, float) @ self.points_mm.T).T  # (S, 3)
        dp, w = inverse_jacobian[:3].T, inverse_jacobian[3:].T  # (6, 3) each
        v = dp[None, :, :] + np.cross(w[None, :, :], arm[:, None, :])  # (S, 6, 3)
        return np.asarray(self.weights[:, None] * np.linalg.norm(v, axis=2), dtype=float)


NO_POINTS = TrackedPoints(np.zeros((0, 3)), np.zeros(0))


@dataclass(frozen=True)
class MoveCheck:
    """One single-strut move checked as a continuous motion.

    Attributes
    ----------
    strut : int
        0-based strut index.
    reading_mm : float
        The strut's length at the end of the move.
    passed : bool
        Every condition held along the whole move (and FK converged at every sample).
    clearance_mm : float
        Worst margin of the clearance conditions along the move (+inf: none applies).
    worst_margins : dict of str to float
        Worst margin of every condition along the move (its own unit).
    failed : tuple of str
        Names of the violated conditions.
    travel_mm, rotation_rad : float
        Path length of the farthest fragment point (on the samples), and the turned
        angle, along the move.
    end_position_mm : (3,) float
    end_rotation : (3, 3) float
        Pose at the end of the move (the next state).
    point_travel_mm : (S,) float
        Travel of each tracked point (:class:`TrackedPoints`, e.g. structures at
        risk) along the move, on the same samples; empty when none is tracked.
    """

    strut: int
    reading_mm: float
    passed: bool
    clearance_mm: float
    worst_margins: dict[str, float]
    failed: tuple[str, ...]
    travel_mm: float
    rotation_rad: float
    end_position_mm: FloatArray
    end_rotation: FloatArray
    point_travel_mm: FloatArray = field(default_factory=lambda: np.zeros(0))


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
        Distinct single-strut moves evaluated (``k * 2**(k-1)`` per pass).
    passes : int
        Passes the session is split into (:func:`plan_passes`); a strut then appears
        once per pass in ``order``.
    point_travel_mm : (S,) float
        Travel of each tracked point summed over the moves (empty: none tracked).
    """

    order: tuple[int, ...]
    moves: tuple[MoveCheck, ...]
    passed: bool
    clearance_mm: float
    travel_mm: float
    rotation_rad: float
    n_moves_checked: int
    passes: int = 1
    point_travel_mm: FloatArray = field(default_factory=lambda: np.zeros(0))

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


def _move_result(
    scene: Scene,
    strut: int,
    reading_mm: float,
    frac: FloatArray,
    positions_mm: FloatArray,
    rotations: FloatArray,
    converged: np.ndarray,
    condition_number_max: float,
    rho_mm: float,
    points: TrackedPoints = NO_POINTS,
    seq: SequenceConditions | None = None,
) -> tuple[MoveCheck, float]:
    """Check one sampled move; also return its largest body-point step (mm). ``seq``:
    its conditions when already computed (:func:`pose_sequences_conditions`)."""
    if seq is None:
        seq = pose_sequence_conditions(
            scene, positions_mm, rotations, frac, condition_number_max, converged
        )
    dp = np.linalg.norm(np.diff(positions_mm, axis=0), axis=1)
    dth = rotation_angle_rad(rotations[:-1], rotations[1:])
    worst = {c.name: c.worst_margin for c in seq.conditions}
    failed = tuple(c.name for c in seq.conditions if not c.passed)
    all_conv = bool(np.all(converged))
    clear = [c.worst_margin for c in seq.conditions if is_clearance(c.name)]
    move = MoveCheck(
        strut=strut,
        reading_mm=float(reading_mm),
        passed=not failed and all_conv,
        clearance_mm=float(min(clear)) if clear else float("inf"),
        worst_margins=worst,
        failed=failed if all_conv else (*failed, "forward_kinematics"),
        travel_mm=float(np.sum(dp + rho_mm * dth)),
        rotation_rad=float(np.sum(dth)),
        end_position_mm=positions_mm[-1].copy(),
        end_rotation=rotations[-1].copy(),
        point_travel_mm=points.travel_mm(positions_mm, rotations),
    )
    return move, seq.max_point_step_mm if all_conv else 0.0


def _near_miss(move: MoveCheck, resolution_mm: float) -> bool:
    """Failed only by less than the sampling resolution (in each condition's unit)."""
    if move.passed or "forward_kinematics" in move.failed:
        return False
    return all(move.worst_margins.get(c, -np.inf) > -resolution_mm for c in move.failed)


def _check_move(
    scene: Scene,
    lengths_from_mm: FloatArray,
    strut: int,
    target_mm: float,
    position_mm: FloatArray,
    rotation: FloatArray,
    condition_number_max: float,
    n: int,
    resolution_mm: float,
    rho_mm: float,
    points: TrackedPoints = NO_POINTS,
) -> MoveCheck:
    """One move sampled with ``n`` samples, refined until the resolution holds."""
    change = float(target_mm - lengths_from_mm[strut])
    for _ in range(_MAX_REFINE):
        n = 2 * n - 1
        frac = np.linspace(0.0, 1.0, n)
        q = np.repeat(lengths_from_mm[None, :], n, axis=0)
        q[:, strut] = lengths_from_mm[strut] + frac * change
        fk = forward_kinematics_path(scene.geometry, q, position_mm, rotation)
        move, step = _move_result(
            scene,
            strut,
            target_mm,
            frac,
            fk.position_mm,
            fk.rotation,
            fk.converged,
            condition_number_max,
            rho_mm,
            points,
        )
        if step <= resolution_mm:
            break
    return move


def max_min_order(
    k: int, moves: Mapping[tuple[int, int], tuple[bool, float, float]]
) -> tuple[int, ...]:
    """Order of ``k`` items maximising the worst move value (bottleneck DP over subsets).

    Parameters
    ----------
    k : int
        Number of items (struts that change), 1 to 6.
    moves : mapping of (mask, j) to (passed, clearance, travel)
        For every subset ``mask`` (bit ``j`` set: item ``j`` already moved) and every
        ``j`` not in it, the move ``mask -> mask | 1 << j``: whether it passes every
        condition, its worst clearance (mm) and its travel (mm). All ``k * 2**(k-1)``
        entries are needed.

    Returns
    -------
    tuple of int
        Item indices in execution order. Among the orders whose every move passes, it
        maximises the smallest clearance over its moves (exact: a passing prefix
        always beats a failing one, and on passing prefixes the key
        ``min(clearance)`` is monotone); ties go to the least summed travel. When no
        order passes, an order whose failing moves have good clearance (for the
        failure report; not guaranteed the best).
    """
    if not 1 <= k <= 6:
        raise InvalidInputError(f"k must be 1..6 struts, got {k}")
    n_states = 1 << k
    Key = tuple[int, float, float]  # (passes, worst clearance, -travel), lexicographic
    best: list[Key | None] = [None] * n_states
    pred = [-1] * n_states
    best[0] = (1, float("inf"), 0.0)
    for mask in range(1, n_states):
        for j in range(k):
            if not mask >> j & 1:
                continue
            prev = mask & ~(1 << j)
            bp = best[prev]
            assert bp is not None  # every subset of mask is numerically smaller
            ok, clear, travel = moves[(prev, j)]
            key: Key = (min(bp[0], int(ok)), min(bp[1], clear), bp[2] - travel)
            cur = best[mask]
            if cur is None or key > cur:
                best[mask], pred[mask] = key, j
    out: list[int] = []
    mask = n_states - 1
    while mask:
        out.append(pred[mask])
        mask &= ~(1 << pred[mask])
    return tuple(reversed(out))


def plan_session(
    scene: Scene,
    lengths_from_mm: FloatArray,
    lengths_to_mm: FloatArray,
    position_mm: FloatArray,
    rotation: FloatArray,
    condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX,
    strut_step_mm: float = DEFAULT_STRUT_STEP_MM,
    resolution_mm: float = DEFAULT_RESOLUTION_MM,
    points: TrackedPoints = NO_POINTS,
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
    points : TrackedPoints, optional
        Points whose travel each move reports (structures at risk).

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

    # every move sampled so that its largest body-point step is about resolution_mm
    # (first-order rate per mm of strut from the Jacobian at the session's start,
    # with the certificate's body radius), solved in one batched FK call, each
    # sample warm-started from the pose of its move's first state
    g = scene.geometry
    rho_body = max(float(np.max(np.linalg.norm(g.platform_joints_mm, axis=1))), rho)
    inv = np.linalg.inv(jacobian(g, position_mm, rotation)[0])
    rate = np.linalg.norm(inv[:3], axis=0) + rho_body * np.linalg.norm(inv[3:], axis=0)
    keys = [(m, j) for m in range(n_states) for j in range(k) if not m >> j & 1]
    fracs: list[FloatArray] = []
    q_all, gp, gr = [], [], []
    for mask, j in keys:
        s = struts[j]
        change = float(b[s] - a[s])
        n = max(2, int(np.ceil(1.25 * abs(change) * rate[s] / resolution_mm)) + 1)
        n = max(n, int(np.ceil(abs(change) / strut_step_mm)) + 1)
        frac = np.linspace(0.0, 1.0, n)
        q = np.repeat(q_states[mask][None, :], n, axis=0)
        q[:, s] = a[s] + frac * change
        fracs.append(frac)
        q_all.append(q)
        gp.append(np.repeat(state_p[mask][None, :], n, axis=0))
        gr.append(np.repeat(state_r[mask][None, :, :], n, axis=0))
    fk_all = forward_kinematics(g, np.concatenate(q_all), np.concatenate(gp), np.concatenate(gr))
    # every move's conditions in one batch (the same results as one call per move)
    starts = np.cumsum([0] + [len(f) for f in fracs[:-1]])
    seqs = pose_sequences_conditions(
        scene,
        fk_all.position_mm,
        fk_all.rotation,
        np.concatenate(fracs),
        starts,
        condition_number_max,
        fk_all.converged,
    )
    moves: dict[tuple[int, int], MoveCheck] = {}
    at = 0
    for (mask, j), frac, conditions in zip(keys, fracs, seqs, strict=True):
        sl = slice(at, at + len(frac))
        at += len(frac)
        move, step = _move_result(
            scene,
            struts[j],
            float(b[struts[j]]),
            frac,
            fk_all.position_mm[sl],
            fk_all.rotation[sl],
            fk_all.converged[sl],
            condition_number_max,
            rho,
            points,
            conditions,
        )
        if step > resolution_mm or (not move.passed and "forward_kinematics" in move.failed):
            move = _check_move(  # refine (and re-solve along the move, warm-started)
                scene,
                q_states[mask],
                struts[j],
                float(b[struts[j]]),
                state_p[mask],
                state_r[mask],
                condition_number_max,
                len(frac),
                resolution_mm,
                rho,
                points,
            )
        if _near_miss(move, resolution_mm):  # the between-sample bound may be the cause
            finer = _check_move(
                scene,
                q_states[mask],
                struts[j],
                float(b[struts[j]]),
                state_p[mask],
                state_r[mask],
                condition_number_max,
                _FINE_FACTOR * len(frac),
                resolution_mm / _FINE_FACTOR,
                rho,
                points,
            )
            move = finer if finer.passed or finer.clearance_mm > move.clearance_mm else move
        moves[(mask, j)] = move

    idx = max_min_order(
        k, {key: (mv.passed, mv.clearance_mm, mv.travel_mm) for key, mv in moves.items()}
    )
    order: list[int] = []
    seq: list[MoveCheck] = []
    mask = 0
    for j in idx:
        order.append(struts[j])
        seq.append(moves[(mask, j)])
        mask |= 1 << j
    passed = all(m.passed for m in seq)
    clearance = min(m.clearance_mm for m in seq)
    return SessionPlan(
        order=tuple(order),
        moves=tuple(seq),
        passed=passed,
        clearance_mm=float(clearance),
        travel_mm=float(sum(m.travel_mm for m in seq)),
        rotation_rad=float(sum(m.rotation_rad for m in seq)),
        n_moves_checked=len(moves),
        point_travel_mm=_summed_point_travel(seq, len(points)),
    )


def _summed_point_travel(moves: tuple[MoveCheck, ...] | list[MoveCheck], n: int) -> FloatArray:
    out = np.zeros(n)
    for m in moves:
        if m.point_travel_mm.shape[0] == n:
            out += m.point_travel_mm
    return out


def plan_passes(
    scene: Scene,
    lengths_from_mm: FloatArray,
    lengths_to_mm: FloatArray,
    position_mm: FloatArray,
    rotation: FloatArray,
    n_passes: int,
    graduation_mm: float,
    condition_number_max: float = DEFAULT_CONDITION_NUMBER_MAX,
    strut_step_mm: float = DEFAULT_STRUT_STEP_MM,
    resolution_mm: float = DEFAULT_RESOLUTION_MM,
    points: TrackedPoints = NO_POINTS,
) -> SessionPlan:
    """A session split into ``n_passes`` passes, each turning the struts part of the way.

    Pass ``p`` (1-based) sets every strut to ``a + round_g(p / n_passes * (b - a))``
    (``round_g``: to the graduation; exact with ``graduation_mm = 0``), the last
    exactly to ``b``; passes that change nothing are dropped. Each pass is ordered by
    :func:`plan_session` from where the previous one ended. The passes stay closer to
    the straight motion than one pass does, at the price of more turns.

    Returns
    -------
    SessionPlan
        The passes concatenated (``order`` / ``moves`` in execution order; ``passed``
        only if every pass passed; ``passes`` the number actually made).
    """
    if not 1 <= n_passes <= 8:
        raise InvalidInputError(f"n_passes must be 1..8, got {n_passes}")
    a = np.asarray(lengths_from_mm, dtype=float).reshape(6)
    b = np.asarray(lengths_to_mm, dtype=float).reshape(6)
    plans: list[SessionPlan] = []
    cur, p, r = a, np.asarray(position_mm, float), np.asarray(rotation, float)
    for k in range(1, n_passes + 1):
        step = k / n_passes * (b - a)
        if k < n_passes and graduation_mm > 0:
            step = np.round(step / graduation_mm) * graduation_mm
        nxt = b.copy() if k == n_passes else a + step
        if np.allclose(nxt, cur, rtol=0.0, atol=1e-12):
            continue
        sp = plan_session(
            scene, cur, nxt, p, r, condition_number_max, strut_step_mm, resolution_mm, points
        )
        plans.append(sp)
        if not sp.passed:
            break
        cur, p, r = nxt, sp.end_position_mm, sp.end_rotation
    if not plans:
        raise InvalidInputError("a session must change at least one strut")
    moves = tuple(m for sp in plans for m in sp.moves)
    return SessionPlan(
        order=tuple(i for sp in plans for i in sp.order),
        moves=moves,
        passed=all(sp.passed for sp in plans) and np.allclose(cur, b, rtol=0.0, atol=1e-12),
        clearance_mm=min(sp.clearance_mm for sp in plans),
        travel_mm=float(sum(m.travel_mm for m in moves)),
        rotation_rad=float(sum(m.rotation_rad for m in moves)),
        n_moves_checked=sum(sp.n_moves_checked for sp in plans),
        passes=len(plans),
        point_travel_mm=_summed_point_travel(moves, len(points)),
    )
