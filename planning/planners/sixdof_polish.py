"""6-DOF polish of a docked path: a shorter docking tail and a finer relaxation.

Orientation "plan" with a goal in bone contact: :func:`~planning.planners.postprocess.
postprocess` ends the path with a pure-translation approach along the contact normal
(:func:`~planning.planners.postprocess.with_docking_tail`, 2 mm, halved only when
invalid) and relaxes the part before it at a 0.5 mm edge length. On a docking case
the tail alone can cost several per cent of the configuration length: a tilted
fragment that must finish turning before it closes the last 2 mm in a straight line
instead of turning while it rises. This module, run after the post-processing,
alternates

1. **tail shrink** -- the tail vertex ``w`` (first vertex of the final pure-translation
   run, the goal's rotation) moves towards the goal along the tail,
   ``w_s = x_goal + s (w - x_goal)`` for ``s = 1/2, 1/4, ...`` down to a tail of
   :data:`MIN_TAIL_MM`; all candidates are checked in one batch and the valid one
   with the shortest two edges is kept, when shorter than the current ones;
2. **head relaxation** -- the part before the tail is densified to
   :data:`MIN_EDGE_MM` edges, relaxed (validity-keeping midpoint moves, never
   longer) and shortcut, its ends fixed (the start and ``w``),

for up to :data:`ROUNDS` rounds while a round shortens the path by more than
:data:`TOLERANCE_MM`. Lengths are Euclidean in configurations ``x`` (the planners'
metric, ``sqrt(|dp|^2 + r^2 |dv|^2)`` per edge). Every accepted change has passed the
motion validator, and the result is re-checked as a whole (every edge, one batch):
the input is returned unless the polished path is valid and shorter. The tail stays
a pure translation at least :data:`MIN_TAIL_MM` long, so the final approach into
contact is still one the validator and the certificate can prove (its clearance
shrinks no faster than the motion).
"""

from __future__ import annotations

import numpy as np

from planning.planners.base import Context
from planning.units import FloatArray

MIN_TAIL_MM = 0.05
"""Shortest docking tail the shrink step leaves (pure translation into contact)."""
EDGE_SCHEDULE_MM = (1.0, 0.25)
"""Coarse to fine: the path is densified to these edge lengths in turn and relaxed."""
SWEEPS = 20
"""Relaxation sweeps per round."""
TOLERANCE_MM = 1e-4
"""A round must shorten the path by more than this for another to follow."""


def path_length(x: FloatArray) -> float:
    """Configuration-metric length of ``(N, dim)`` configurations (mm)."""
    return float(np.sqrt((np.diff(x, axis=0) ** 2).sum(axis=1)).sum())


def relax_with_tail(
    ctx: Context, x: FloatArray, normal: FloatArray, sweeps: int, tolerance_mm: float
) -> FloatArray:
    """Validity-keeping red-black relaxation of every interior vertex, the last one kept
    on the docking tail.

    Each interior vertex moves a fraction ``alpha`` (doubled on success, halved on
    rejection) of the way to the midpoint of its neighbours, accepted when both new
    edges are valid; that never lengthens the path (convexity of ``|v - a| + |v - b|``).
    The last interior vertex is moved so, then put back on the tail: the goal's
    rotation part and the position ``p_goal + a n``, ``a >= MIN_TAIL_MM`` (``n`` the
    contact normal), accepted when also its two edges get shorter. So the final edge
    stays a pure translation along the normal. Sweeps stop when one gains less than
    ``tolerance_mm``.
    """
    p = np.array(x, dtype=float)
    n = p.shape[0]
    if n <= 2:
        return p
    goal = p[-1]
    alpha = np.ones(n)

    def two_edges(i: np.ndarray, v: FloatArray) -> FloatArray:
        return np.asarray(
            np.linalg.norm(v - p[i - 1], axis=1) + np.linalg.norm(p[i + 1] - v, axis=1),
            dtype=float,
        )

    for _ in range(sweeps):
        before = path_length(p)
        for first in (1, 2):
            idx = np.arange(first, n - 1, 2)
            if idx.size == 0:
                continue
            mid = 0.5 * (p[idx - 1] + p[idx + 1])
            cand = p[idx] + alpha[idx, None] * (mid - p[idx])
            last = idx == n - 2
            if last.any():
                c = cand[last][0]
                a = max(float((c[:3] - goal[:3]) @ normal), MIN_TAIL_MM)
                cand[last] = np.concatenate([goal[:3] + a * normal, goal[3:]])
            shorter = two_edges(idx, cand) <= two_edges(idx, p[idx]) - 1e-12
            m = idx.size
            ok = ctx.motions_valid(
                np.concatenate([p[idx - 1], cand]), np.concatenate([cand, p[idx + 1]])
            )
            good = ok[:m] & ok[m:] & shorter
            p[idx[good]] = cand[good]
            alpha[idx[good]] = np.minimum(1.0, alpha[idx[good]] * 2.0)
            alpha[idx[~good]] *= 0.5
        if before - path_length(p) < tolerance_mm:
            break
    return p


def polish_docked(ctx: Context, x: FloatArray) -> FloatArray:
    """Polish a docked orientation-"plan" path ``(N, dim)`` (see the module doc).

    Returns ``(N', dim)`` with the same ends, never longer in the configuration
    metric, every edge valid; the input unchanged in orientation "interpolate", when
    the goal is not docked, or when the path does not end with a pure translation
    along the contact normal.
    """
    # imported here: postprocess calls this module (one hook), so no import cycle
    from planning.planners.postprocess import docking_direction

    p = np.asarray(x, dtype=float).reshape(-1, ctx.dim)
    if not ctx.planned or p.shape[0] < 3:
        return p
    normal = docking_direction(ctx)
    if normal is None or not np.array_equal(p[-2, 3:], p[-1, 3:]):
        return p
    d = p[-2, :3] - p[-1, :3]
    a = float(d @ normal)
    if a <= 0.0 or np.linalg.norm(d - a * normal) > 1e-9 * max(1.0, a):
        return p
    best = p
    for edge_mm in EDGE_SCHEDULE_MM:
        q = densify_to(best, edge_mm)
        q = relax_with_tail(ctx, q, normal, SWEEPS, TOLERANCE_MM)
        q = _shortcut_head(ctx, q)
        if path_length(q) < path_length(best):
            best = q
    if best is p:
        return p
    # the whole result once more, every edge in one batch: valid and shorter, or the input
    if path_length(best) < path_length(p) and bool(ctx.motions_valid(best[:-1], best[1:]).all()):
        return best
    return p


def densify_to(x: FloatArray, edge_mm: float) -> FloatArray:
    """Halve edges until none is longer than ``edge_mm`` (at most 6 passes)."""
    from planning.planners.postprocess import densify as halve

    q = x
    for _ in range(6):
        if float(np.sqrt((np.diff(q, axis=0) ** 2).sum(axis=1)).max()) <= edge_mm:
            break
        q = halve(q, edge_mm)
    return q


def _shortcut_head(ctx: Context, x: FloatArray) -> FloatArray:
    """Shortcut everything but the final (tail) edge, which stays as it is."""
    from planning.planners.postprocess import shortcut as cut

    head = cut(ctx, x[:-1])
    return np.asarray(np.concatenate([head, x[-1:]]), dtype=float)
