"""6-DOF polish of a docked path: vertices pulled onto the contact, a short docking tail.

Orientation "plan" with a goal in bone contact: :func:`~planning.planners.postprocess.
postprocess` ends the path with a pure-translation approach along the contact normal
(:func:`~planning.planners.postprocess.with_docking_tail`) and relaxes the rest. On a
docking case the shortest motion often turns *while* in near-contact (``sixdof_tilt``:
the rim of a tilted fragment slides along the bone's end face as it rises), and the
tail alone can cost several per cent. This module, run after the post-processing (when
the contact optimisation, :mod:`planning.planners.contact_optimise`, finds nothing or is
switched off), first swings the path about the bone axis into the plane of its ends
(:func:`align_about_bone_axis`, kept when shorter and valid) and adds the valid
variants of its rotation profile (:func:`rotation_candidates`); all of them are
polished in lockstep (one validator call per step for all, the ``*_many`` functions)
and the shortest is kept. The polish works coarse to fine: for each edge length of
:data:`EDGE_SCHEDULE_MM` each path is

1. **densified** (edges halved until none is longer),
2. **relaxed with a line search** (:func:`relax_line_search`): red-black sweeps in which
   every interior vertex moves towards its *target* -- the midpoint of its neighbours
   (where the two edges are shortest, ``|b - a|``; over-relaxed past it, by
   :data:`OVER_RELAXATION`, for a vertex whose last move was the full one), and for the
   tail vertex ``w`` the tail of :func:`min_tail_mm` (the two edges only shorten as the tail does,
   see there) -- by the largest fraction of :data:`FRACTIONS` whose two new motions
   the validator accepts (one or two batches per half-sweep, see :func:`_line_search`),
   so vertices settle against the contact in
   one sweep instead of halving a step size over many;
3. **pruned** (:func:`prune`): vertices whose removal leaves a valid edge are dropped
   (non-adjacent ones at a time, batched; the tail stays),

and the level's result is kept when shorter. Lengths are Euclidean in configurations
``x`` (the planners' metric, ``sqrt(|dp|^2 + r^2 |dv|^2)`` per edge). Every accepted
change has passed the motion validator and is never longer (convexity of
``|v - a| + |v - b|``), and the result is re-checked as a whole (every edge, one batch):
the input is returned unless the polished path is shorter and every edge is valid or
an unchanged edge of the input.

The validator's halving below the resolution (:meth:`planning.validity.MotionValidator.
_grid_ok`) is what lets a turning motion come within a few micrometres of the bone, so
the vertices can reach the contact curve. The tail stays a pure translation along the
contact normal at least :func:`min_tail_mm` long: the final approach into contact is
then one whose clearance shrinks no faster than the motion, and every turning motion
ends outside the dock zone of a bone safety distance.

**Time budget.** Between sweeps and levels the polish polls the context's deadline
(:meth:`Context.timed_out`, the planner's ``time_limit_s`` from the start of the run)
and returns the best valid path so far (never longer than its input).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from planning.planners.base import Context
from planning.planners.verdicts import motions_valid
from planning.scene import DOCKING_TAPER
from planning.units import FloatArray

MIN_TAIL_MM = 0.01
"""Shortest docking tail (pure translation into contact along the normal) without a bone
safety distance (see :func:`min_tail_mm`)."""
EDGE_SCHEDULE_MM = (2.0,)
"""Coarse to fine: the path is densified to these edge lengths in turn and relaxed (one
level: near contact every check costs states in proportion to reach / clearance, and a
1 mm level gains 0.03 % on sixdof_tilt for 5x the states)."""
SWEEPS = 6
"""Largest number of relaxation sweeps per level. Near contact every check costs states in
proportion to reach / clearance, so the late sweeps, which bring the vertices the last
micrometres to the contact, cost the most: with :data:`OVER_RELAXATION` six sweeps reach
what twelve did without (seeds 0-19: sixdof_tilt 1.00041 x the optimum in 5 600 states
per plan against 1.00058 in 15 400; sixdof_dock 33.333 mm in 14 500 against 33.333 in
24 700)."""
TOLERANCE_MM = 1e-4
"""A sweep must shorten the path by more than this for another to follow."""
FRACTIONS = 4.0 ** -np.arange(4)
"""Line-search fractions of a vertex's move towards its target (1, 1/4, 1/16, 1/64;
sixdof_dock, seeds 0-29: the same lengths as the seven powers of 1/2 to within 2e-3 mm
on average, in 14 % fewer states)."""
OVER_RELAXATION = 1.5
"""A vertex whose last move was the full one (clear of contact) moves towards ``v +
OVER_RELAXATION (c - v)``, past the midpoint ``c`` of its neighbours ``a``, ``b``
(successive over-relaxation: the red-black sweeps of a long free run converge in fewer
sweeps). Never longer: ``g(v) = |v - a| + |b - v|`` is convex and ``g(2c - v) = g(v)``,
so ``g`` does not grow along ``v + t (c - v)`` for ``t`` in [0, 2]; the line search
checks the strict decrease anyway. The tail vertex keeps its own target."""
MIN_MOVE_MM = 1e-7
"""Vertices whose target is nearer than this are not moved."""


def min_tail_mm(ctx: Context) -> float:
    """Shortest docking tail the polish leaves, mm.

    :data:`MIN_TAIL_MM`; with a bone safety distance ``s > 0`` (tapered to 0 near the
    dock points, :func:`planning.scene.tapered_margin_mm`) at least ``s /
    DOCKING_TAPER`` plus one translation grid step, so every turning motion ends
    outside that dock zone. (This was needed while the motion validator judged the
    bone at its samples alone inside the dock zone; it now proves the tapered margin
    there too, :meth:`planning.validity.MotionValidator.certified`, and the floor is
    kept only so as not to change the paths.)
    """
    bone = ctx.problem.scene.bone
    sd = 0.0 if bone is None else float(bone.safety_distance_mm)
    if sd <= 0.0:
        return MIN_TAIL_MM
    return max(MIN_TAIL_MM, sd / DOCKING_TAPER + ctx.validator.resolution.translation_mm)


def translation_along(d: FloatArray, normal: FloatArray) -> bool:
    """Whether configuration difference ``d`` ``(dim,)`` is a pure translation by a positive
    multiple of ``normal`` ``(3,)`` (the rotation part exactly 0, the position part along
    ``normal`` to 1e-9 relative)."""
    a = float(d[:3] @ normal)
    return bool(
        a > 0.0
        and np.all(d[3:] == 0.0)
        and np.linalg.norm(d[:3] - a * normal) <= 1e-9 * max(1.0, a)
    )


def path_length(x: FloatArray) -> float:
    """Configuration-metric length of ``(N, dim)`` configurations (mm)."""
    return float(np.sqrt((np.diff(x, axis=0) ** 2).sum(axis=1)).sum())


def _edges(a: FloatArray, v: FloatArray, b: FloatArray) -> FloatArray:
    """``(..., )`` ``|v - a| + |b - v|`` over the last axis."""
    return np.asarray(
        np.sqrt(((v - a) ** 2).sum(axis=-1)) + np.sqrt(((b - v) ** 2).sum(axis=-1)),
        dtype=float,
    )


def _line_search(
    ctx: Context,
    a: FloatArray,
    v: FloatArray,
    target: FloatArray,
    b: FloatArray,
    free: np.ndarray | None = None,
) -> FloatArray:
    """``(M,)`` the largest fraction ``f`` of :data:`FRACTIONS` (0 for none) for which
    ``c = v + f (target - v)`` has both motions ``a -> c -> b`` valid and
    ``|c - a| + |b - c| < |v - a| + |b - v|``, in at most two batches.

    ``free`` ``(M,)`` bool (default none): the rows whose last move was the full one,
    clear of contact, where the full move will most likely pass again. The first batch
    checks their full move and every fraction of the other rows; the second the smaller
    fractions of the free rows whose full move failed. A validator call costs about a
    millisecond however few its motions (about 10 us per further state), so a row near
    contact gets all its fractions in one call (sixdof_dock, seeds 0-29: 50 against 75
    margin evaluations per plan with the full move first for every row, the same
    paths), while a free row costs one motion pair instead of four (sixdof_tilt: 890
    against 3 030 states in its relaxation)."""
    m = v.shape[0]
    nf = FRACTIONS.size
    free = np.zeros(m, dtype=bool) if free is None else np.asarray(free, dtype=bool)
    best = np.full(m, nf)
    two = _edges(a, v, b) - 1e-12

    def check(rows: np.ndarray, which: np.ndarray) -> None:
        if rows.size == 0:
            return
        f = FRACTIONS[which]
        c = v[rows] + f[:, None] * (target[rows] - v[rows])
        k = rows.size
        ok = motions_valid(ctx, np.concatenate([a[rows], c]), np.concatenate([c, b[rows]]))
        good = ok[:k] & ok[k:] & (_edges(a[rows], c, b[rows]) < two[rows])
        # the largest valid fraction of each row: its smallest index
        np.minimum.at(best, rows[good], which[good])

    near = np.flatnonzero(~free)
    first = np.flatnonzero(free)
    check(
        np.concatenate([first, np.repeat(near, nf)]),
        np.concatenate([np.zeros(first.size, dtype=int), np.tile(np.arange(nf), near.size)]),
    )
    again = first[best[first] == nf]
    check(np.repeat(again, nf - 1), np.tile(np.arange(1, nf), again.size))
    out = np.zeros(m)
    found = best < nf
    out[found] = FRACTIONS[best[found]]
    return out


def relax_line_search(
    ctx: Context,
    x: FloatArray,
    normal: FloatArray,
    sweeps: int | None = None,
    tolerance_mm: float | None = None,
) -> FloatArray:
    """Validity-keeping red-black relaxation with a batched line search.

    Every interior vertex ``v`` but the tail vertex gets the target ``c``, the midpoint
    of its neighbours ``a``, ``b`` (where ``|v - a| + |b - v|`` is smallest), or, when
    its last move was the full one, ``v +`` :data:`OVER_RELAXATION` ``(c - v)``; the tail
    vertex ``w = [p_goal + a n, v_goal]`` (``n`` the contact normal, the goal's rotation
    part) the target ``a =`` :func:`min_tail_mm` along the tail: its two edges
    ``|x_{N-3} - w| + a`` shrink with ``a`` (their derivative in ``a`` is
    ``1 - cos >= 0``), so the final edge stays a pure translation along the normal. The
    line search (:func:`_line_search`) gives each vertex the largest
    fraction ``f`` of :data:`FRACTIONS` for which ``v + f (c - v)`` has both new motions
    valid and shortens the two edges; by convexity of
    ``|v - a| + |v - b|`` no move lengthens the path. A vertex whose search found no
    move is skipped until it or a neighbour moves (the same candidates would get the
    same answer). Sweeps stop when one gains less than ``tolerance_mm`` (default
    :data:`TOLERANCE_MM`) or at the context's deadline, after at most ``sweeps``
    (default :data:`SWEEPS`). ``(N, dim)`` in and out.
    """
    return relax_line_search_many(ctx, [x], normal, sweeps, tolerance_mm)[0]


def relax_line_search_many(
    ctx: Context,
    xs: list[FloatArray],
    normal: FloatArray,
    sweeps: int | None = None,
    tolerance_mm: float | None = None,
) -> list[FloatArray]:
    """:func:`relax_line_search` of several paths in lockstep: each half-sweep's line
    search of every path still relaxing is one :func:`_line_search` (a validator call
    costs far more than a motion in it). Each path gets exactly what it gets alone (the
    line search decides each vertex from its own motions; each path stops on its own
    gain), all stop at the context's deadline."""
    sweeps = SWEEPS if sweeps is None else sweeps
    tolerance_mm = TOLERANCE_MM if tolerance_mm is None else tolerance_mm
    tail_mm = min_tail_mm(ctx)
    out = [np.array(x, dtype=float) for x in xs]
    live = [k for k, p in enumerate(out) if p.shape[0] > 2]
    # settled[k][i]: vertex i's last line search found no move and neither it nor a
    # neighbour has moved since -- the same candidates, the same (refused) answer
    settled = {k: np.zeros(out[k].shape[0], dtype=bool) for k in live}
    # free[k][i]: vertex i's last move was the full one (clear of contact): over-relaxed
    free = {k: np.zeros(out[k].shape[0], dtype=bool) for k in live}
    for _ in range(sweeps):
        if not live:
            break
        before = {k: path_length(out[k]) for k in live}
        for first in (1, 2):
            work = []
            for k in live:
                p, n = out[k], out[k].shape[0]
                idx = np.arange(first, n - 1, 2)
                idx = idx[~settled[k][idx]]
                if idx.size == 0:
                    continue
                a, v, b = p[idx - 1], p[idx], p[idx + 1]
                target = 0.5 * (a + b)
                over = free[k][idx, None]
                target = np.where(over, v + OVER_RELAXATION * (target - v), target)
                last = idx == n - 2
                if last.any():
                    target[last] = np.concatenate([p[-1, :3] + tail_mm * normal, p[-1, 3:]])
                move = np.sqrt(((target - v) ** 2).sum(axis=1))
                todo = np.flatnonzero(move > MIN_MOVE_MM)
                settled[k][idx] = True
                work.append((k, idx, todo, a, v, target, b))
            rows = [(a[t], v[t], g[t], b[t], free[k][i[t]]) for k, i, t, a, v, g, b in work]
            if not rows or sum(r[0].shape[0] for r in rows) == 0:
                continue
            f_all = _line_search(ctx, *(np.concatenate(c) for c in zip(*rows, strict=True)))
            at = 0
            for k, idx, todo, _, v, target, _ in work:
                if todo.size == 0:
                    continue
                f = f_all[at : at + todo.size]
                at += todo.size
                n = out[k].shape[0]
                moved = f > 0.0
                sel = todo[moved]
                out[k][idx[sel]] = v[sel] + f[moved, None] * (target[sel] - v[sel])
                went = idx[sel]
                free[k][idx] = False
                free[k][went] = f[moved] == 1.0
                settled[k][went] = False
                settled[k][went - 1] = False
                settled[k][np.minimum(went + 1, n - 1)] = False
        if ctx.timed_out():
            break
        live = [k for k in live if before[k] - path_length(out[k]) >= tolerance_mm]
    return out


def prune(ctx: Context, x: FloatArray) -> FloatArray:
    """Drop interior vertices whose two edges can be replaced by one valid edge.

    Red-black: the even (then odd) interior vertices of a pass are tried at once (one
    batch, their neighbours fixed), each removal never lengthens the path (triangle
    inequality); passes repeat while a vertex goes. The last interior vertex (the
    docking tail's start) and the ends stay. :func:`prune_many` of one path."""
    return prune_many(ctx, [x])[0]


def prune_many(ctx: Context, xs: list[FloatArray]) -> list[FloatArray]:
    """:func:`prune` of several paths in lockstep (one batch per half-pass for all;
    each path gets what it gets alone)."""
    out = [np.array(x, dtype=float) for x in xs]
    live = [k for k, p in enumerate(out) if p.shape[0] > 3]
    while live:
        removed = dict.fromkeys(live, False)
        for first in (1, 2):
            work = [(k, np.arange(first, out[k].shape[0] - 2, 2)) for k in live]
            work = [(k, idx) for k, idx in work if idx.size]
            if not work:
                continue
            ok_all = motions_valid(
                ctx,
                np.concatenate([out[k][idx - 1] for k, idx in work]),
                np.concatenate([out[k][idx + 1] for k, idx in work]),
            )
            at = 0
            for k, idx in work:
                ok = ok_all[at : at + idx.size]
                at += idx.size
                if ok.any():
                    out[k] = np.delete(out[k], idx[ok], axis=0)
                    removed[k] = True
        if ctx.timed_out():
            break
        live = [k for k in live if removed[k] and out[k].shape[0] > 3]
    return out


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
    if normal is None or not translation_along(p[-2] - p[-1], normal):
        return p
    if ctx.timed_out():
        return p
    bests = rotation_candidates(ctx, align_about_bone_axis(ctx, p))
    for edge_mm in EDGE_SCHEDULE_MM:
        if ctx.timed_out():
            break
        qs = densify_to_many(ctx, bests, edge_mm)
        qs = relax_line_search_many(ctx, qs, normal)
        qs = prune_many(ctx, qs)
        bests = [
            q if path_length(q) < path_length(b) else b for q, b in zip(qs, bests, strict=True)
        ]
    best = min(bests, key=path_length)
    if best is p or path_length(best) >= path_length(p):
        return p
    # the whole result once more, every edge in one batch: valid (or an edge of the
    # input, unchanged) and shorter, or the input
    ok = ctx.motions_valid(best[:-1], best[1:])  # the validator itself, not its memory
    if bool(ok.all()) or all(_is_edge_of(best[i], best[i + 1], p) for i in np.flatnonzero(~ok)):
        return best
    return p


def rotation_candidates(ctx: Context, x: FloatArray) -> list[FloatArray]:
    """``x`` ``(N, dim)`` and the valid ones of two variants of its rotation profile,
    for :func:`polish_docked` to polish in lockstep and keep the shortest.

    The polish moves vertices locally; where the path's turning happens is a global
    choice it rarely changes once the vertices rest against the contact (sixdof_dock:
    paths that turn while passing under the bone's end face dip below it, those that
    turn beside the bone slide under it flush). The variants give every vertex ``1 ..
    N - 3`` (the docking tail and the ends stay) the goal's rotation part (*turned
    first*: the whole turn on the first edge) or the rotation part linear in the
    position part's arc length (*turned evenly*: the shortest rotation profile over
    those positions). Their edges are checked in one batch; a variant is kept only when
    every edge is valid. Each candidate costs motions, not validator calls, in the
    lockstep polish."""
    p = np.asarray(x, dtype=float)
    n = p.shape[0]
    if n < 4:
        return [p]
    seg = np.sqrt((np.diff(p[:, :3], axis=0) ** 2).sum(axis=1))
    total = float(seg.sum())
    if total <= 0.0:
        return [p]
    arc = np.concatenate([[0.0], np.cumsum(seg)]) / total
    first = np.array(p)
    first[1 : n - 2, 3:] = p[-1, 3:]
    even = np.array(p)
    even[1 : n - 2, 3:] = p[0, 3:] + arc[1 : n - 2, None] * (p[-1, 3:] - p[0, 3:])
    variants = [q for q in (first, even) if not np.array_equal(q, p)]
    if not variants:
        return [p]
    ok = motions_valid(
        ctx,
        np.concatenate([q[:-1] for q in variants]),
        np.concatenate([q[1:] for q in variants]),
    ).reshape(len(variants), n - 1)
    return [p] + [q for q, good in zip(variants, ok, strict=True) if good.all()]


AXIS_MM = 1e-6
"""A reference point within this distance of the bone axis has no azimuth about it."""


def bone_axis_aligned(ctx: Context, x: FloatArray) -> FloatArray | None:
    """The path's turning vertices swung about the bone axis into the ends' plane.

    The fragment-bone clearance of a solid cylinder fragment (no mesh) depends only on
    its axis line (reference point and axis direction, platform ``z``): the bone is a
    cylinder about its own axis, so turning a pose rigidly about the bone axis keeps
    it, and so does any twist of the fragment about its own axis. Every vertex
    ``1 .. N - 3`` (the docking tail's vertex ``N - 2`` and the ends stay) whose
    reference point lies off the bone axis is turned about it to the target azimuth -- the start's
    when the goal lies on the axis (a docking goal on the end face's centre), the
    goal's when the start does, else the two interpolated by the vertex's fraction of
    the path's length -- keeping its distance from the axis and its height; its
    rotation becomes the one with the turned fragment axis nearest its own (the
    swing: the original rotation followed by the shortest turn of its axis; a vertex
    whose axis is the bone's, e.g. at the goal rotation, keeps its rotation part bit
    for bit, so a pure-translation run stays one). A path
    that winds round the bone out of the plane of its ends (the way a raw 6-D plan
    often passes it) so loses the detour; its clearance to the bone is unchanged, the
    robot's conditions are not, so the caller validates the result.

    Returns ``(N, dim)``, or ``None`` in orientation "interpolate", without a bone or
    a cylinder fragment, when both ends lie on the bone axis, or when no vertex moves.
    """
    scene = ctx.problem.scene
    bone, frag = scene.bone, scene.fragment
    p = np.asarray(x, dtype=float)
    if not ctx.planned or bone is None or frag is None or frag.mesh is not None:
        return None
    n = p.shape[0]
    if n < 4:
        return None
    centre = np.asarray(bone.center_xy_mm, dtype=float)
    rel = p[:, :2] - centre
    rho = np.hypot(rel[:, 0], rel[:, 1])
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    if rho[-1] <= AXIS_MM and rho[0] <= AXIS_MM:
        return None
    if rho[-1] <= AXIS_MM:
        target = np.full(p.shape[0], phi[0])
    elif rho[0] <= AXIS_MM:
        target = np.full(p.shape[0], phi[-1])
    else:
        seg = np.sqrt((np.diff(p, axis=0) ** 2).sum(axis=1))
        s = np.concatenate([[0.0], np.cumsum(seg)]) / max(float(seg.sum()), 1e-300)
        turn = (phi[-1] - phi[0] + np.pi) % (2.0 * np.pi) - np.pi
        target = phi[0] + s * turn
    idx = np.arange(1, n - 2)
    idx = idx[rho[idx] > AXIS_MM]
    turn = (target[idx] - phi[idx] + np.pi) % (2.0 * np.pi) - np.pi
    idx, turn = idx[turn != 0.0], turn[turn != 0.0]
    if idx.size == 0:
        return None
    c, s_ = np.cos(turn), np.sin(turn)
    q = np.array(p, dtype=float)
    q[idx, 0] = centre[0] + c * rel[idx, 0] - s_ * rel[idx, 1]
    q[idx, 1] = centre[1] + s_ * rel[idx, 0] + c * rel[idx, 1]
    _, rot = ctx.poses(p[idx])
    n0 = rot[:, :, 2]
    n1 = np.stack([c * n0[:, 0] - s_ * n0[:, 1], s_ * n0[:, 0] + c * n0[:, 1], n0[:, 2]], axis=1)
    # the shortest turn from n0 to n1: about n0 x n1 by their angle
    axis = np.cross(n0, n1)
    sin_a = np.linalg.norm(axis, axis=1)
    ang = np.arctan2(sin_a, (n0 * n1).sum(axis=1))
    nz = sin_a > 1e-15
    if nz.any():
        # an axis along the bone's keeps its rotation bit for bit (e.g. the goal's)
        vec = axis[nz] / sin_a[nz, None] * ang[nz, None]
        swung = Rotation.from_rotvec(vec).as_matrix().reshape(-1, 3, 3) @ rot[nz]
        chart = np.asarray(ctx.problem.start.rotation, dtype=float).T[None] @ swung
        v = Rotation.from_matrix(chart).as_rotvec().reshape(-1, 3)
        q[idx[nz], 3:] = ctx.rotation_metric_mm_per_rad * v
    return q


def align_about_bone_axis(ctx: Context, x: FloatArray) -> FloatArray:
    """:func:`bone_axis_aligned` when it is shorter and every edge is a valid motion
    (one batch), else ``x``."""
    q = bone_axis_aligned(ctx, x)
    if q is None or path_length(q) >= path_length(x):
        return np.asarray(x, dtype=float)
    if not bool(motions_valid(ctx, q[:-1], q[1:]).all()):
        return np.asarray(x, dtype=float)
    return q


def _is_edge_of(a: FloatArray, b: FloatArray, x: FloatArray) -> bool:
    """Whether ``a -> b`` is, bit for bit, an edge of the path ``x`` ``(N, dim)``: the
    generic post-processing may hand over an edge the validator does not prove when
    asked again (a half of a proven motion has another grid; densify does not re-check
    it), which the polish then leaves as it was."""
    hit = np.flatnonzero(np.all(x[:-1] == a, axis=1) & np.all(x[1:] == b, axis=1))
    return bool(hit.size)


def densify_to(ctx: Context, x: FloatArray, edge_mm: float) -> FloatArray:
    """Halve edges until none is longer than ``edge_mm`` (at most 6 passes), each
    midpoint kept only when both halves are valid motions (one batch per pass): the
    validator's grid on a half differs from the whole's, so a half of a valid motion
    is not always proven valid. :func:`densify_to_many` of one path."""
    return densify_to_many(ctx, [x], edge_mm)[0]


def densify_to_many(ctx: Context, xs: list[FloatArray], edge_mm: float) -> list[FloatArray]:
    """:func:`densify_to` of several paths in lockstep (one batch per pass for all; each
    path gets what it gets alone)."""
    out = [np.asarray(x, dtype=float) for x in xs]
    live = list(range(len(out)))
    for _ in range(6):
        work = []
        for k in live:
            q = out[k]
            seg = np.sqrt((np.diff(q, axis=0) ** 2).sum(axis=1))
            long = np.flatnonzero(seg > edge_mm)
            if long.size:
                work.append((k, long, 0.5 * (q[long] + q[long + 1])))
        if not work:
            break
        ok_all = motions_valid(
            ctx,
            np.concatenate([a for k, long, mid in work for a in (out[k][long], mid)]),
            np.concatenate([b for k, long, mid in work for b in (mid, out[k][long + 1])]),
        )
        at = 0
        live = []
        for k, long, mid in work:
            m = long.size
            ok = ok_all[at : at + 2 * m]
            at += 2 * m
            good = ok[:m] & ok[m:]
            if good.any():
                out[k] = np.insert(out[k], long[good] + 1, mid[good], axis=0)
                live.append(k)
    return out
