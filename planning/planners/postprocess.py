"""Optional post-processing of a planner's path that keeps validity.

Reported apart from the raw planner figures (``PlanResult.raw`` versus
``PlanResult.path``). Every change is accepted only when the motion validator
passes the new edges, so the output is valid whenever the input is, it starts
and ends at the same poses, and it is never longer than the input.

Steps
-----
1. **Shortcut** (greedy string pulling over vertices): from each vertex jump to
   the farthest later vertex reachable by one valid motion (all candidates
   checked in one batch).
2. ``rounds`` times: **densify** (insert the midpoint of every edge longer than
   ``min_edge_mm``), **relax** (red-black sweeps moving each interior vertex a
   fraction ``alpha`` of the way to the midpoint of its neighbours -- this never
   lengthens the path, by convexity of ``|v - a| + |v - b|`` -- accepting a move only
   when both new edges are valid; ``alpha`` doubles on success and halves on
   rejection, so vertices settle taut against obstacles), then **shortcut** again.

Everything works on configurations ``x`` (:mod:`planning.planners.base`): in
orientation "interpolate" positions, whose rotations follow through the progress
coupling, so a moved vertex keeps a consistent orientation; in "plan" position and
weighted rotation vector, moved together. Lengths here are Euclidean in ``x``
(the translational length in "interpolate").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.planners.base import Context, bounded
from planning.units import FloatArray
from planning.validity import MARGIN_COLUMNS


@dataclass(frozen=True)
class PostprocessConfig:
    """Post-processing settings.

    Attributes
    ----------
    enabled : bool
    rounds : int in [0, 10]
        Densify-relax-shortcut rounds after the first shortcut.
    sweeps : int in [1, 500]
        Relaxation sweeps per round (stops early when a sweep gains < ``tolerance_mm``).
    min_edge_mm : float in (0, 50]
        Edges shorter than this are not split.
    tolerance_mm : float in (0, 1]
        Convergence threshold of a relaxation sweep (path length gain).
    """

    enabled: bool = True
    rounds: int = 4
    sweeps: int = 25
    min_edge_mm: float = 0.5
    tolerance_mm: float = 1e-3

    def __post_init__(self) -> None:
        bounded("rounds", self.rounds, 0, 10)
        bounded("sweeps", self.sweeps, 1, 500)
        bounded("min_edge_mm", self.min_edge_mm, 0.0, 50.0, low_open=True)
        bounded("tolerance_mm", self.tolerance_mm, 0.0, 1.0, low_open=True)


def _length(p: FloatArray) -> float:
    return float(np.sqrt((np.diff(p, axis=0) ** 2).sum(axis=1)).sum())


def shortcut(ctx: Context, p: FloatArray) -> FloatArray:
    """Greedy farthest-valid-jump simplification; keeps the two ends."""
    n = p.shape[0]
    if n <= 2:
        return p
    keep = [0]
    i = 0
    while i < n - 1:
        js = np.arange(n - 1, i + 1, -1)
        j = i + 1
        if js.size:
            ok = ctx.motions_valid(np.broadcast_to(p[i], (js.size, p.shape[1])), p[js])
            if ok.any():
                j = int(js[int(np.argmax(ok))])
        keep.append(j)
        i = j
    return np.asarray(p[keep], dtype=float)


def densify(p: FloatArray, min_edge_mm: float) -> FloatArray:
    """Insert the midpoint of every edge longer than ``min_edge_mm``."""
    seg = np.sqrt((np.diff(p, axis=0) ** 2).sum(axis=1))
    out = [p[0]]
    for k in range(p.shape[0] - 1):
        if seg[k] > min_edge_mm:
            out.append(0.5 * (p[k] + p[k + 1]))
        out.append(p[k + 1])
    return np.asarray(np.stack(out), dtype=float)


def relax(ctx: Context, p: FloatArray, sweeps: int, tolerance_mm: float) -> FloatArray:
    """Red-black validity-keeping relaxation of the interior vertices (see module doc)."""
    p = np.array(p, dtype=float)
    n = p.shape[0]
    if n <= 2:
        return p
    alpha = np.ones(n)
    for _ in range(sweeps):
        before = _length(p)
        for first in (1, 2):
            idx = np.arange(first, n - 1, 2)
            if idx.size == 0:
                continue
            goal = 0.5 * (p[idx - 1] + p[idx + 1])
            cand = p[idx] + alpha[idx, None] * (goal - p[idx])
            m = idx.size
            ok = ctx.motions_valid(
                np.concatenate([p[idx - 1], cand]), np.concatenate([cand, p[idx + 1]])
            )
            good = ok[:m] & ok[m:]
            moved = idx[good]
            p[moved] = cand[good]
            alpha[moved] = np.minimum(1.0, alpha[moved] * 2.0)
            alpha[idx[~good]] *= 0.5
        if before - _length(p) < tolerance_mm:
            break
    return p


def docking_tail_start(ctx: Context, x: FloatArray) -> int:
    """Index of the first vertex of the path's final pure-translation run (orientation
    "plan"): the vertices from there on all have the goal rotation. ``N - 1`` when the
    last edge turns (or in "interpolate")."""
    n = int(x.shape[0])
    if not ctx.planned or n < 2:
        return n - 1
    same = np.all(x[:, 3:] == ctx.goal_x[3:], axis=1)
    k = n - 1
    while k > 0 and same[k - 1]:
        k -= 1
    return k


DOCKED_CLEARANCE_MM = 0.01
"""The goal is *docked* when its fragment-bone clearance is at most this."""
DOCKING_TAIL_MM = 2.0
"""Longest pure-translation final approach :func:`with_docking_tail` tries."""


def docking_direction(ctx: Context) -> FloatArray | None:
    """``(3,)`` unit direction out of bone contact at a docked goal, or ``None``.

    The direction in which the fragment-bone clearance at the goal pose grows
    fastest (central differences of the validator's clearance, 0.05 mm steps,
    base frame); ``None`` when the goal is not docked (see
    :data:`DOCKED_CLEARANCE_MM`) or there is no bone or fragment.
    """
    scene = ctx.problem.scene
    if scene.bone is None or scene.fragment is None:
        return None
    col = MARGIN_COLUMNS.index("fragment_bone_clearance_mm")
    goal = ctx.problem.goal
    sv = ctx.validator.states
    if float(sv.margins(goal.position_mm[None], goal.rotation[None])[0, col]) > (
        DOCKED_CLEARANCE_MM
    ):
        return None
    h = 0.05
    steps = np.concatenate([np.eye(3), -np.eye(3)]) * h
    m = sv.margins(goal.position_mm[None] + steps, np.broadcast_to(goal.rotation, (6, 3, 3)))
    grad = (m[:3, col] - m[3:, col]) / (2.0 * h)
    norm = float(np.linalg.norm(grad))
    if not np.isfinite(norm) or norm < 1e-6:
        return None
    return np.asarray(grad / norm, dtype=float)


def with_docking_tail(ctx: Context, x: FloatArray) -> FloatArray:
    """Orientation "plan": make the path end with a pure translation into the goal.

    At a docked goal (:func:`docking_direction`) the tail is the straight
    approach along the contact normal: the vertex ``[p_goal + a n, v_goal]`` with
    ``a`` = :data:`DOCKING_TAIL_MM` (halved up to four times until both new
    motions are valid). Otherwise, when the last edge turns, the vertex
    ``[p_{N-2}, v_goal]`` (finish the rotation in place, then translate). Each is
    inserted only when its motions are valid. A final approach into contact is
    then a translation, whose clearance shrinks no faster than the motion (see
    :meth:`Context.steer_to_goal`).
    """
    n = x.shape[0]
    if not ctx.planned or n < 2:
        return x
    k = docking_tail_start(ctx, x)
    normal = docking_direction(ctx)
    if normal is not None:
        a = DOCKING_TAIL_MM
        for _ in range(5):
            w = np.concatenate([ctx.goal_mm + a * normal, ctx.goal_x[3:]])
            # join from the last vertex that still turns (the old tail is replaced)
            j = max(k, 1) - 1 if k > 0 else 0
            ok = ctx.motions_valid(np.stack([x[j], w]), np.stack([w, x[-1]]))
            if ok.all():
                return np.asarray(np.concatenate([x[: j + 1], w[None], x[-1:]]), dtype=float)
            a *= 0.5
    if k < n - 1:
        return x
    w = np.concatenate([x[-2, :3], ctx.goal_x[3:]])
    if np.array_equal(w, x[-1]) or np.array_equal(w, x[-2]):
        return x
    ok = ctx.motions_valid(np.stack([x[-2], w]), np.stack([w, x[-1]]))
    if not ok.all():
        return x
    return np.asarray(np.concatenate([x[:-1], w[None], x[-1:]]), dtype=float)


def postprocess(ctx: Context, x: FloatArray, cfg: PostprocessConfig) -> FloatArray:
    """The full post-processing pipeline on configurations ``(N, dim)``; returns
    ``(N', dim)`` with the same ends.

    Orientation "plan": the path's final pure-translation run (the docking tail,
    :func:`docking_tail_start`; made by :func:`with_docking_tail` when missing) is
    post-processed apart from the rest, so shortcuts never merge the final
    approach with the rotation.
    """
    p = np.asarray(x, dtype=float).reshape(-1, ctx.dim)
    if not cfg.enabled or p.shape[0] < 2:
        return p
    if ctx.planned:
        p = with_docking_tail(ctx, p)
        k = docking_tail_start(ctx, p)
        if 0 < k < p.shape[0] - 1:
            head = _postprocess_run(ctx, p[: k + 1], cfg)
            tail = _postprocess_run(ctx, p[k:], cfg)
            return np.asarray(np.concatenate([head, tail[1:]]), dtype=float)
    return _postprocess_run(ctx, p, cfg)


def _postprocess_run(ctx: Context, p: FloatArray, cfg: PostprocessConfig) -> FloatArray:
    if p.shape[0] < 2:
        return p
    q = shortcut(ctx, p)
    for _ in range(cfg.rounds):
        q = densify(q, cfg.min_edge_mm)
        q = relax(ctx, q, cfg.sweeps, cfg.tolerance_mm)
    return shortcut(ctx, q)
