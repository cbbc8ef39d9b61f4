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
3. **Polish** (``polish``): one more densify-relax-shortcut where a rejected vertex
   may still move a single position coordinate when that shortens its edges.

Cost. A validator call costs far more than a motion in it (on the suite's solid
fragment ~0.12 ms for a call the cones certify, ~0.4 ms for one that needs the
grid, against 3-10 us per further motion in the same call), so the work is batched:
several paths (the candidate classes, the finalists) are relaxed in lockstep, one
call per half-sweep for all of them (:func:`relax_many`, the same result as one by
one), and the shortcuts after a relaxation are ``taut`` (:func:`shortcut`: one call
for all chords ``i -> i + 2`` first, so a vertex that cannot see two ahead costs no
call of its own).

Everything works on configurations ``x`` (:mod:`planning.planners.base`): in
orientation "interpolate" positions, whose rotations follow through the progress
coupling, so a moved vertex keeps a consistent orientation; in "plan" position and
weighted rotation vector, moved together. Lengths here are Euclidean in ``x``
(the translational length in "interpolate").
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planning.planners.base import Context, bounded
from planning.planners.contact_optimise import optimise_contact
from planning.planners.sixdof_polish import (
    align_about_bone_axis,
    min_tail_mm,
    polish_docked,
    translation_along,
)
from planning.planners.verdicts import motions_valid, recalled, remembered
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
    alternatives : int in [0, 50]
        Other homotopy classes tried: up to this many valid two-edge paths through
        via points (:func:`via_candidates`) are post-processed too and the shortest
        result is kept (0: the input's class only).
    via_directions : int in [1, 256]
        Directions of the via-point rings.
    polish : bool
        After the rounds, one more densify-relax-shortcut on the result in which a
        vertex whose move is rejected may still move one position coordinate
        (:func:`relax` ``coordinate_moves``): straightens a path taut against a solid
        in the directions that do not approach it (e.g. a height dip beside a vertical
        keep-out). Never lengthens the path.
    contact : bool
        Orientation "plan" with a docked goal: the contact optimisation
        (:func:`~planning.planners.contact_optimise.optimise_contact`: the whole path
        moved at once against the validator's margins, kept only when the validator
        accepts it and it is shorter) before the 6-DOF polish, which then runs only
        when the optimisation finds nothing (``False``: the polish alone).
    """

    enabled: bool = True
    rounds: int = 4
    sweeps: int = 25
    min_edge_mm: float = 0.5
    tolerance_mm: float = 1e-3
    alternatives: int = 3
    via_directions: int = 16
    polish: bool = True
    contact: bool = True

    def __post_init__(self) -> None:
        bounded("alternatives", self.alternatives, 0, 50)
        bounded("via_directions", self.via_directions, 1, 256)
        bounded("rounds", self.rounds, 0, 10)
        bounded("sweeps", self.sweeps, 1, 500)
        bounded("min_edge_mm", self.min_edge_mm, 0.0, 50.0, low_open=True)
        bounded("tolerance_mm", self.tolerance_mm, 0.0, 1.0, low_open=True)


def _length(p: FloatArray) -> float:
    return float(np.sqrt((np.diff(p, axis=0) ** 2).sum(axis=1)).sum())


def shortcut(ctx: Context, p: FloatArray, taut: bool = False) -> FloatArray:
    """Greedy farthest-valid-jump simplification; keeps the two ends.

    From each kept vertex ``i`` jump to the farthest later vertex ``j`` whose motion
    ``i -> j`` is valid (all candidates checked in one batch). With ``taut`` (for
    paths already relaxed against the obstacles, where a vertex that cannot see two
    ahead sees nothing farther either): first every chord ``i -> i + 2`` is checked in
    one batch, and a vertex whose chord is invalid steps to ``i + 1`` without its
    batch. Every kept motion is valid in both modes, so the result is valid and never
    longer than ``p``; ``taut`` may keep a vertex the full search would skip (when
    ``i -> i + 2`` is blocked but a farther vertex is visible).
    """
    n = p.shape[0]
    if n <= 2:
        return p
    two = motions_valid(ctx, p[:-2], p[2:]) if taut else None
    keep = [0]
    i = 0
    while i < n - 1:
        j = i + 1
        if two is None:
            js = np.arange(n - 1, i + 1, -1)
        elif i < n - 2 and two[i]:
            js = np.arange(n - 1, i + 2, -1)
            j = i + 2
        else:
            js = np.arange(0)
        if js.size:
            ok = motions_valid(ctx, np.broadcast_to(p[i], (js.size, p.shape[1])), p[js])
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


PERSIST_MOVE_MM = 0.5
""":func:`relax` with ``persist`` goes on while a rejected move was longer than this."""


def relax(
    ctx: Context,
    p: FloatArray,
    sweeps: int,
    tolerance_mm: float,
    coordinate_moves: bool = False,
    persist: bool = False,
) -> FloatArray:
    """Red-black validity-keeping relaxation of the interior vertices (see module doc).

    ``coordinate_moves``: where a vertex's move is rejected, also try moving one
    position coordinate alone (x, y, z in turn), accepted only when
    it shortens the vertex's two edges and they stay valid.

    The sweeps stop when one gains less than ``tolerance_mm``; with ``persist``
    only when, moreover, no rejected move was longer than :data:`PERSIST_MOVE_MM` (a
    two-edge path whose via vertex's first moves point into a solid would
    otherwise stop at once, unrelaxed). :func:`relax_many` with one path."""
    return relax_many(ctx, [p], sweeps, tolerance_mm, coordinate_moves, persist)[0]


def relax_many(
    ctx: Context,
    paths: list[FloatArray],
    sweeps: int,
    tolerance_mm: float,
    coordinate_moves: bool = False,
    persist: bool = False,
) -> list[FloatArray]:
    """:func:`relax` of several paths in lockstep: each half-sweep checks the moves of
    every path still relaxing in one batch of motions (fewer, larger validator calls).

    Each path gets exactly what :func:`relax` alone would give it (the same moves,
    step sizes and stopping sweep: a motion's verdict does not depend on the batch it
    is checked in). ``paths``: ``(N_k, dim)`` each; returns new arrays in the same
    order."""
    out = [np.array(p, dtype=float) for p in paths]
    live = [k for k, p in enumerate(out) if p.shape[0] > 2]
    alpha = {k: np.ones(out[k].shape[0]) for k in live}
    beta = {k: np.ones((out[k].shape[0], 3)) for k in live}
    for _ in range(sweeps):
        if not live:
            break
        before = {k: _length(out[k]) for k in live}
        pending = dict.fromkeys(live, False)
        for first in (1, 2):
            work = []
            for k in live:
                p = out[k]
                idx = np.arange(first, p.shape[0] - 1, 2)
                if idx.size == 0:
                    continue
                goal = 0.5 * (p[idx - 1] + p[idx + 1])
                cand = p[idx] + alpha[k][idx, None] * (goal - p[idx])
                work.append((k, idx, goal, cand))
            if not work:
                continue
            ok_all = motions_valid(
                ctx,
                np.concatenate([a for k, idx, _, c in work for a in (out[k][idx - 1], c)]),
                np.concatenate([b for k, idx, _, c in work for b in (c, out[k][idx + 1])]),
            )
            at = 0
            for k, idx, goal, cand in work:
                p, m = out[k], idx.size
                ok = ok_all[at : at + 2 * m]
                at += 2 * m
                good = ok[:m] & ok[m:]
                if persist and not good.all():
                    tried = np.sqrt(((cand[~good] - p[idx[~good]]) ** 2).sum(axis=1))
                    pending[k] = pending[k] or bool(np.any(tried > PERSIST_MOVE_MM))
                moved = idx[good]
                p[moved] = cand[good]
                alpha[k][moved] = np.minimum(1.0, alpha[k][moved] * 2.0)
                alpha[k][idx[~good]] *= 0.5
                if coordinate_moves:
                    for c in range(3):
                        _coordinate_moves(ctx, p, idx[~good], goal[~good], beta[k], c)
        live = [
            k for k in live if not (before[k] - _length(out[k]) < tolerance_mm and not pending[k])
        ]
    return out


def straighten_coordinates(ctx: Context, p: FloatArray) -> FloatArray:
    """Replace one position coordinate of the whole path by its straight profile.

    For ``c`` in x, y, z: coordinate ``c`` of every vertex becomes the linear
    interpolation between the ends' by the cumulative length of the other
    coordinates (the shortest profile of ``c`` over that arc), kept when the path
    gets shorter and all its edges are valid. Undoes a height dip of a path taut
    around a vertical solid, where single vertices cannot move (their relaxation
    moves point into the solid). ``(N, dim)`` in, ``(N, dim)`` out.
    """
    p = np.array(p, dtype=float)
    if p.shape[0] <= 2:
        return p
    for c in range(3):
        other = [k for k in range(p.shape[1]) if k != c]
        seg = np.sqrt((np.diff(p[:, other], axis=0) ** 2).sum(axis=1))
        total = float(seg.sum())
        if total <= 1e-12:
            continue
        s = np.concatenate([[0.0], np.cumsum(seg)]) / total
        q = np.array(p, dtype=float)
        q[1:-1, c] = p[0, c] + s[1:-1] * (p[-1, c] - p[0, c])
        if _length(q) < _length(p) - 1e-12 and motions_valid(ctx, q[:-1], q[1:]).all():
            p = q
    return p


def _coordinate_moves(
    ctx: Context, p: FloatArray, idx: np.ndarray, goal: FloatArray, beta: FloatArray, c: int
) -> None:
    """Vertices ``idx`` whose full relaxation move was rejected: move position
    coordinate ``c`` alone a fraction ``beta[idx, c]`` towards ``goal`` (their
    neighbours' midpoints), in place, where that shortens the two edges and both stay
    valid. Taut against a solid, the full move points into it; one coordinate (e.g.
    the height beside a vertical keep-out) may still straighten."""
    if idx.size == 0:
        return
    cand = np.array(p[idx], dtype=float)
    cand[:, c] += beta[idx, c] * (goal[:, c] - cand[:, c])

    def two_edges(v: FloatArray) -> FloatArray:
        a, b = p[idx - 1], p[idx + 1]
        return np.asarray(
            np.sqrt(((v - a) ** 2).sum(axis=1)) + np.sqrt(((b - v) ** 2).sum(axis=1)),
            dtype=float,
        )

    shorter = two_edges(cand) < two_edges(p[idx]) - 1e-12
    idx, cand = idx[shorter], cand[shorter]
    if idx.size == 0:
        return
    m = idx.size
    ok = motions_valid(ctx, np.concatenate([p[idx - 1], cand]), np.concatenate([cand, p[idx + 1]]))
    good = ok[:m] & ok[m:]
    p[idx[good]] = cand[good]
    beta[idx[good], c] = np.minimum(1.0, beta[idx[good], c] * 2.0)
    beta[idx[~good], c] *= 0.5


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
    :data:`DOCKED_CLEARANCE_MM`) or there is no bone or fragment. Computed once per
    :func:`postprocess` call (:func:`~planning.planners.verdicts.recalled`).
    """
    return recalled(ctx, "docking_direction", lambda: _docking_direction(ctx))


def _docking_direction(ctx: Context) -> FloatArray | None:
    scene = ctx.problem.scene
    if scene.bone is None or scene.fragment is None:
        return None
    col = MARGIN_COLUMNS.index("bone_clearance_mm")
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
    motions are valid), joined from the last vertex that still turns (the old
    pure-translation run replaced) or, when that motion is invalid, from the
    vertex before the goal (the run kept, ``w`` inserted before the goal: a
    translation that ends in a translation along the normal). Otherwise (no docked
    goal, or no valid normal tail), when the last edge turns, the vertex
    ``[p_{N-2}, v_goal]`` (finish the rotation in place, then translate). Each is
    inserted only when its motions are valid. A final approach into contact is then
    a translation, whose clearance shrinks no faster than the motion (see
    :meth:`Context.steer_to_goal`).
    """
    n = x.shape[0]
    if not ctx.planned or n < 2:
        return x
    k = docking_tail_start(ctx, x)
    normal = docking_direction(ctx)
    if normal is not None:
        # join from the last vertex that still turns (the old tail is replaced), else
        # from the vertex before the goal (the old tail kept)
        joins = sorted({max(k, 1) - 1 if k > 0 else 0, n - 2})
        a = DOCKING_TAIL_MM
        for _ in range(5):
            w = np.concatenate([ctx.goal_mm + a * normal, ctx.goal_x[3:]])
            starts = np.stack([x[j] for j in joins] + [w])
            ends = np.stack([w] * len(joins) + [x[-1]])
            ok = motions_valid(ctx, starts, ends)
            if ok[-1]:
                for j, good in zip(joins, ok[:-1], strict=True):
                    if good and not np.array_equal(x[j], w):
                        return np.asarray(
                            np.concatenate([x[: j + 1], w[None], x[-1:]]), dtype=float
                        )
            a *= 0.5
    if k < n - 1:
        return x
    w = np.concatenate([x[-2, :3], ctx.goal_x[3:]])
    if np.array_equal(w, x[-1]) or np.array_equal(w, x[-2]):
        return x
    ok = motions_valid(ctx, np.stack([x[-2], w]), np.stack([w, x[-1]]))
    if not ok.all():
        return x
    return np.asarray(np.concatenate([x[:-1], w[None], x[-1:]]), dtype=float)


def docked_run_config(cfg: PostprocessConfig) -> PostprocessConfig:
    """The settings of the head and tail runs of a docked 6-DOF path
    (:func:`postprocess`): ``cfg`` with at most :data:`DOCKED_ALTERNATIVES` other
    homotopy classes, a relaxation tolerance of at least :data:`DOCKED_TOLERANCE_MM`,
    at most :data:`DOCKED_VIA_DIRECTIONS` via-point directions and no generic polish
    (:data:`DOCKED_POLISH`): the 6-DOF polish follows and takes the path to the
    contact."""
    return replace(
        cfg,
        alternatives=min(cfg.alternatives, DOCKED_ALTERNATIVES),
        tolerance_mm=max(cfg.tolerance_mm, DOCKED_TOLERANCE_MM),
        via_directions=min(cfg.via_directions, DOCKED_VIA_DIRECTIONS),
        polish=cfg.polish and DOCKED_POLISH,
    )


DOCKED_ALTERNATIVES = 0
"""Other homotopy classes (:func:`via_candidates`, and the coupled orientation) a docked
6-DOF run tries. None: with the path swung into the plane of its ends first
(:func:`~planning.planners.sixdof_polish.align_about_bone_axis`) the input's class is
the short one; sixdof_dock, seeds 0-29: mean 33.032 mm, max 33.414 with none against
33.146 / 33.507 with one (the cheapest via point and the coupled orientation), at 60 %
of the validator calls."""
DOCKED_VIA_DIRECTIONS = 8
"""Via-point directions (:func:`via_candidates`) of a docked 6-DOF run, when it tries
other classes (:data:`DOCKED_ALTERNATIVES`): rings 45 deg apart."""
DOCKED_TOLERANCE_MM = 1e-2
"""Relaxation tolerance of a docked 6-DOF run: its sweeps stop when one gains less than
this; :func:`~planning.planners.sixdof_polish.polish_docked` relaxes on afterwards."""
DOCKED_POLISH = False
"""Whether a docked 6-DOF run ends with the generic polish (:class:`PostprocessConfig`
``polish``: coordinate moves). No: the 6-DOF polish follows; sixdof_dock, seeds 0-29:
mean 33.067 mm, max 33.416 without, 33.031 / 33.416 with, which costs a quarter of
the post-processing's validator calls (one per path and coordinate per half-sweep)."""


def _docked_shortcuts(ctx: Context, parts: list[FloatArray]) -> list[FloatArray]:
    """The shortcut of each of a docked path's parts (head, tail; each ``(M, dim)``) that
    has more than one motion (the others as they are): what the contact optimisation
    starts from, and the first step of :func:`_docked_runs`."""
    return [shortcut(ctx, q) if q.shape[0] > 2 else q for q in parts]


def _docked_runs(
    ctx: Context,
    parts: list[FloatArray],
    cfg: PostprocessConfig,
    shortcuts: list[FloatArray] | None = None,
) -> list[FloatArray]:
    """:func:`_postprocess_run` of each of a docked path's parts (head, tail; each
    ``(M, dim)``, the same ends), unless it shortcuts to one motion: a straight motion
    is the shortest path between its ends, no homotopy class or relaxation round can
    shorten it. Without other classes and the generic polish (the default
    :func:`docked_run_config`) the parts' relaxation rounds run in lockstep
    (:func:`_rounds_many`: one validator call per half-sweep for all of them), which
    gives each part exactly what :func:`_postprocess_run` gives it alone. ``shortcuts``:
    the parts' :func:`_docked_shortcuts`, when already computed."""
    out = list(_docked_shortcuts(ctx, parts) if shortcuts is None else shortcuts)
    todo = [i for i, q in enumerate(parts) if q.shape[0] > 2 and out[i].shape[0] > 2]
    if cfg.alternatives or cfg.polish:
        # the part itself, not its shortcut: the run's coupled-orientation candidate is
        # built on the part's own vertices
        for i in todo:
            out[i] = _postprocess_run(ctx, parts[i], cfg)
        return out
    relaxed = _rounds_many(ctx, [out[i] for i in todo], cfg, cfg.rounds)
    for i, r in zip(todo, relaxed, strict=True):
        out[i] = shortcut(ctx, r, True)
    return out


def postprocess(ctx: Context, x: FloatArray, cfg: PostprocessConfig) -> FloatArray:
    """The full post-processing pipeline on configurations ``(N, dim)``; returns
    ``(N', dim)`` with the same ends.

    Orientation "plan" with a docked goal (:func:`docking_direction`): the path gets
    its docking tail (:func:`with_docking_tail`) and is swung about the bone axis into
    the plane of its ends when that is shorter and valid
    (:func:`~planning.planners.sixdof_polish.align_about_bone_axis`); its final
    pure-translation run (the docking tail, :func:`docking_tail_start`) is
    post-processed apart from the rest, so shortcuts never merge the final approach
    with the rotation; its last edge, when a translation along the contact normal, is
    kept as it is. Both parts are shortcut; then (``cfg.contact``) the contact
    optimisation (:func:`~planning.planners.contact_optimise.optimise_contact`: the whole
    path moved at once, its tail shortened to
    :func:`~planning.planners.sixdof_polish.min_tail_mm`) starts from the shortcut parts.
    When it finds no valid shorter path (or is off) the parts get
    :func:`docked_run_config`'s relaxation (no other homotopy class, no generic polish, a
    coarser tolerance), in lockstep, a part that shortcuts to one motion left at that
    (:func:`_docked_runs`), and :func:`~planning.planners.sixdof_polish.polish_docked`
    follows; each unless the context's deadline has passed (:meth:`Context.timed_out`).
    (Relaxing the parts before the contact optimisation as well, sixdof_dock, 100 seeds:
    mean 1.00244 vs 1.00257 x the best known path, max 1.00435 both, ~1.2 x the time.)

    Within one call the motion verdicts are remembered (:func:`~planning.planners.
    verdicts.remembered`): a motion asked about again is answered without the
    validator, with the same verdict.
    """
    p = np.asarray(x, dtype=float).reshape(-1, ctx.dim)
    if not cfg.enabled or p.shape[0] < 2:
        return p
    with remembered(ctx):
        return _postprocess(ctx, p, cfg)


def _postprocess(ctx: Context, p: FloatArray, cfg: PostprocessConfig) -> FloatArray:
    """:func:`postprocess` of ``(N, dim)``, ``N >= 2``, with the motion verdicts
    remembered (:mod:`planning.planners.verdicts`)."""
    normal = docking_direction(ctx) if ctx.planned else None
    if normal is not None:
        p = align_about_bone_axis(ctx, with_docking_tail(ctx, p))
        k = docking_tail_start(ctx, p)
        n = p.shape[0]
        if 0 < k < n - 1:
            run_cfg = docked_run_config(cfg)
            # the run up to the normal tail's vertex, the tail kept as it is
            kept = k < n - 2 and translation_along(p[-2] - p[-1], normal)
            parts = [p[: k + 1], p[k:-1] if kept else p[k:]]

            def joined(head_run: list[FloatArray]) -> FloatArray:
                head, run = head_run
                tail = np.concatenate([run, p[-1:]]) if kept else run
                return np.asarray(np.concatenate([head, tail[1:]]), dtype=float)

            cuts = _docked_shortcuts(ctx, parts)
            if cfg.contact:
                # the contact optimisation moves every vertex at once: it starts from the
                # shortcut parts, and the relaxation rounds run only for the polish
                shortcut_only = joined(cuts)
                if ctx.timed_out():
                    return shortcut_only
                optimised = optimise_contact(ctx, shortcut_only, normal, min_tail_mm(ctx))
                if optimised is not None or ctx.timed_out():
                    return shortcut_only if optimised is None else optimised
            relaxed = joined(_docked_runs(ctx, parts, run_cfg, cuts))
            if ctx.timed_out():
                return relaxed
            return polish_docked(ctx, relaxed)
    return _postprocess_run(ctx, p, cfg)


POLISH_ROUNDS = 2
"""Densify-relax rounds of the polish step (:class:`PostprocessConfig` ``polish``)."""
SCREEN_ROUNDS = 2
"""Densify-relax rounds every candidate homotopy class gets before the shortest is
chosen (:func:`postprocess`)."""
FINALISTS = 2
"""Candidate classes post-processed to the end (the input's included)."""
SCREEN_SLACK = 0.002
"""An other class is finished only when its screened length is below ``1 + this``
times the input class's."""


VIA_RANKS_PER_BATCH = 3
""":func:`via_candidates` checks this many via points of each direction per batch."""


def via_candidates(ctx: Context, x: FloatArray, cfg: PostprocessConfig) -> list[FloatArray]:
    """Two-edge paths ``x_0 -> v -> x_N`` in other homotopy classes, shortest first.

    Via points ``v`` lie on rings around the end-to-end axis: ``cfg.via_directions``
    directions normal to the axis, at axial fractions 1/3, 1/2, 2/3 and at radii 0.5
    to 3 times the path's largest distance from the axis (the rotation part of
    ``v``, in "plan", at the same fraction between the ends). Cheapest first, the
    first valid via point (both motions checked in one batch) of each direction is
    taken, directions at least 90 deg apart, at most ``cfg.alternatives``: each the
    seed of another post-processing run.
    """
    a, b = x[0], x[-1]
    e = b[:3] - a[:3]
    span = float(np.sqrt(e @ e))
    if cfg.alternatives == 0 or span <= 1e-9:
        return []
    e_hat = e / span
    helper = np.eye(3)[int(np.argmin(np.abs(e_hat)))]
    u = np.cross(e_hat, helper)
    u /= np.linalg.norm(u)
    w = np.cross(e_hat, u)
    rel = x[:, :3] - a[:3]
    perp = rel - np.outer(rel @ e_hat, e_hat)
    dev = max(float(np.max(np.sqrt((perp**2).sum(axis=1)))), 0.05 * span)
    ang = 2.0 * np.pi * np.arange(cfg.via_directions) / cfg.via_directions
    dirs = np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w
    fr = np.array([1.0 / 3.0, 0.5, 2.0 / 3.0])
    radii = dev * np.array([0.5, 1.0, 1.5, 2.0, 3.0])
    f, r_mm, d = np.meshgrid(fr, radii, np.arange(dirs.shape[0]), indexing="ij")
    f, r_mm, d = f.ravel(), r_mm.ravel(), d.ravel()
    v = a + f[:, None] * (b - a)
    v[:, :3] += r_mm[:, None] * dirs[d]
    inside = np.all((v[:, :3] >= ctx.low) & (v[:, :3] <= ctx.high), axis=1)
    v, d = v[inside], d[inside]
    if v.shape[0] == 0:
        return []
    cost = np.sqrt(((v - a) ** 2).sum(axis=1)) + np.sqrt(((b - v) ** 2).sum(axis=1))
    keep = cost < 1.5 * _length(x)
    v, cost, d = v[keep], cost[keep], d[keep]
    # per direction, its via points cheapest first; a round checks the next
    # VIA_RANKS_PER_BATCH of every unresolved direction in one batch (a validator call
    # costs far more than a motion in it); a direction's first valid one is its choice
    order = np.lexsort((cost, d))
    dsorted = d[order]
    first = np.searchsorted(dsorted, np.arange(cfg.via_directions))
    count = np.bincount(dsorted, minlength=cfg.via_directions)
    choice = np.full(cfg.via_directions, -1)
    for k0 in range(0, int(count.max(initial=0)), VIA_RANKS_PER_BATCH):
        todo = np.flatnonzero((choice < 0) & (count > k0))
        if todo.size == 0:
            break
        # (direction, rank) pairs of this round, rank-major
        pairs = [(todo[count[todo] > k], k) for k in range(k0, k0 + VIA_RANKS_PER_BATCH)]
        dirs = np.concatenate([t for t, _ in pairs])
        idx = np.concatenate([order[first[t] + k] for t, k in pairs])
        m = idx.size
        ok = motions_valid(
            ctx,
            np.concatenate([np.broadcast_to(a, (m, a.size)), v[idx]]),
            np.concatenate([v[idx], np.broadcast_to(b, (m, b.size))]),
        )
        good = np.flatnonzero(ok[:m] & ok[m:])
        # the lowest valid rank of each direction (rank-major order: the first hit)
        dirs_good, at = np.unique(dirs[good], return_index=True)
        choice[dirs_good] = idx[good[at]]
    # cheapest directions first, at least 90 deg apart
    resolved = np.flatnonzero(choice >= 0)
    out: list[FloatArray] = []
    taken: list[int] = []
    min_sep = max(1, cfg.via_directions // 4)
    for k in resolved[np.argsort(cost[choice[resolved]], kind="stable")]:
        if len(out) >= cfg.alternatives:
            break
        sep = [min((k - t) % cfg.via_directions, (t - k) % cfg.via_directions) for t in taken]
        if any(s < min_sep for s in sep):
            continue
        out.append(np.stack([a, v[choice[k]], b]))
        taken.append(int(k))
    return out


def _postprocess_run(ctx: Context, p: FloatArray, cfg: PostprocessConfig) -> FloatArray:
    """Shortcut and densify-relax rounds. With alternatives, every candidate class
    (the input's and :func:`via_candidates`') gets the first ``SCREEN_ROUNDS`` rounds
    (few vertices, cheap); the input's class and the shortest other one go on with
    the rest and the shorter result is returned: never longer than without
    alternatives."""
    if p.shape[0] < 2:
        return p
    screen = min(SCREEN_ROUNDS, cfg.rounds)
    runs = [_rounds(ctx, shortcut(ctx, p), cfg, screen)]
    if cfg.alternatives:
        cands = via_candidates(ctx, runs[0], cfg)
        coupled = _coupled_candidate(ctx, p)
        if coupled is not None:
            cands.append(coupled)
        # candidates (few vertices, cheap): their coordinates straightened, all the
        # rounds, relaxed persistently (a via vertex's first moves often hit a solid)
        starts = [straighten_coordinates(ctx, shortcut(ctx, c)) for c in cands]
        runs += _rounds_many(ctx, starts, cfg, screen, True)
    # the input's class always goes on (so alternatives never make a path longer),
    # with the shortest other one
    # (an other class only when its screened length is within SCREEN_SLACK of the input's)
    limit = (1.0 + SCREEN_SLACK) * _length(runs[0])
    others = [q for q in sorted(runs[1:], key=_length) if _length(q) < limit]
    finalists = runs[:1] + others[: FINALISTS - 1]
    done = [shortcut(ctx, q, True) for q in _rounds_many(ctx, finalists, cfg, cfg.rounds - screen)]
    best = min(done, key=_length)
    if cfg.polish:
        # never longer: every relaxation move and shortcut only shortens
        best = straighten_coordinates(ctx, best)
        for _ in range(POLISH_ROUNDS):
            best = relax(
                ctx,
                densify(best, cfg.min_edge_mm),
                cfg.sweeps,
                cfg.tolerance_mm,
                coordinate_moves=True,
            )
        best = shortcut(ctx, best, True)
    return best


def _coupled_candidate(ctx: Context, p: FloatArray) -> FloatArray | None:
    """Orientation "plan": the path's positions with the progress-coupled rotation of
    orientation "interpolate" (the paper's mode), when all its motions are valid; so
    a 6-DOF plan also considers the interpolated orientation."""
    if not ctx.planned or p.shape[0] < 2:
        return None
    c = ctx.configurations(p[:, :3])
    # the run's own ends (a docked head run ends at the docking tail's start, not the goal)
    c[0], c[-1] = p[0], p[-1]
    if not motions_valid(ctx, c[:-1], c[1:]).all():
        return None
    return np.asarray(c, dtype=float)


def _rounds(
    ctx: Context, q: FloatArray, cfg: PostprocessConfig, rounds: int, persist: bool = False
) -> FloatArray:
    return _rounds_many(ctx, [q], cfg, rounds, persist)[0]


def _rounds_many(
    ctx: Context, qs: list[FloatArray], cfg: PostprocessConfig, rounds: int, persist: bool = False
) -> list[FloatArray]:
    """``rounds`` densify-relax rounds of every path of ``qs``, relaxed in lockstep
    (:func:`relax_many`: the same result as one by one)."""
    for _ in range(rounds):
        qs = relax_many(
            ctx,
            [densify(q, cfg.min_edge_mm) for q in qs],
            cfg.sweeps,
            cfg.tolerance_mm,
            persist=persist,
        )
    return qs
