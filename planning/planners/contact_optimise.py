"""Contact optimisation of a docked 6-DOF path: the shortest nearby path, judged by the validator.

The post-processing's local moves (midpoints of neighbours, line searches, shortcuts along
chart lines) keep each vertex's rotation close to where the planner put it, so a docked
path whose shortest neighbour *leaves* that rotation profile stays several per cent longer
than it need be: on ``sixdof_dock`` the short way leans the fragment further towards the
bone while it lowers (tilt 12 -> 22 deg), passes its near edge under the bone's edge and
slides under with the rim in contact while the lean is taken back; the polish
(:mod:`planning.planners.sixdof_polish`) ends every seed 1.06-1.09 x the best known path.
This step treats the path as a whole. :func:`~planning.planners.postprocess.postprocess`
runs it on a docked orientation-"plan" path after the docked runs, in place of the polish
(which runs only when this finds nothing):

1. The docking tail (the final pure translation into contact), when it runs along the
   contact normal, is shortened to ``tail_mm`` when that motion is valid, and the run before
   it is resampled as :data:`EDGES` motions of equal length in the configuration metric.
2. The interior vertices are moved by SLSQP to minimise the path's configuration length
   (plus a small spacing term that keeps them evenly spread, :func:`_objective`) subject to
   the state validator's own margins (:meth:`planning.validity.StateValidator.margins`:
   rods, hinges, rod gaps, fragment against spheres and bone, rods and rings against the
   obstacles and the fragment, :data:`CONSTRAINED_COLUMNS`) at least :data:`MARGINS_MM`
   (hinges :data:`HINGE_MARGIN_RAD`) at :data:`SAMPLES` points of every motion, gradients
   by central differences in the configuration, and the position coordinates that come
   near a face of the workspace box bounded by it. Semi-infinite exchange: after each solve
   every motion's fine grid (:data:`EXCHANGE_SAMPLES`) is evaluated, and where a margin
   falls below half its demand the motion's worst point becomes a constraint sample too;
   up to :data:`ROUNDS` solves (per margin and re-solve), at the looser
   :data:`FTOL_EXCHANGE` while the exchange adds samples and at :data:`FTOL` for the last.
   A first solve that does not make the path :data:`MIN_GAIN` shorter ends the step.
3. **The validator judges the result**: it is returned only when every motion passes
   :meth:`Context.motions_valid` (the continuous check itself, not a remembered verdict;
   the point model included) and the path is shorter than the input. Otherwise the
   motions it refused get constraint samples at every :data:`DENSE_STEP`-th point of their
   fine grid and the problem is solved again at the same margin (:data:`DENSE_RETRIES`);
   then the next margin of :data:`MARGINS_MM` is tried from that result, with the samples
   the smaller margin's solves had (a motion the validator cannot prove at a small margin
   usually passes at a larger one); when none
   passes, ``None``. (sixdof_dock, 100 seeds: one seed was refused at 0.01 mm and, without
   the densified re-solve, ended 0.2 % longer at 0.03 mm.)

The optimiser only proposes: nothing it computes is trusted, so a returned path is valid,
has the input's ends and is shorter. It is the planner's code; the suite's best known path
(``benchmarks/suite/optima.py``) is found by separate code (on the planners' clearance
function, judged by the validator), the suite's lower bound by a branch and bound, and the
certificate (:mod:`planning.certify`) is independent of all of them.

**Cost.** Each SLSQP iteration evaluates the margins of ``m`` states (the constraint
samples) and of their ``12 m`` central-difference neighbours, in two calls, in the
*active* columns only (:data:`ACTIVE_MM`: those near their limit somewhere along the run;
on the suite's docking and tilt cases the bone clearance alone). The neighbours'
fragment-bone clearance is the tangent at their sample
(:meth:`~planning.validity.StateValidator.margins_for_gradient`: the closest point moving
with the fragment, or the point that moves the bound where the bracket is loose or only
the axes bound is computed), not a bracket of its own. With both, sixdof_dock's plans take
~0.65 x the time at the same lengths (100 seeds: mean 1.00246 x the best known path, was
1.00257; max 1.00434). The margin evaluations count in the validator's ``states_checked``
(so a docked 6-DOF plan reports far more states than before this step). The deadline
(:meth:`Context.timed_out`) is polled every SLSQP iteration; the iterate reached is then
judged as any other.
"""

from __future__ import annotations

import numpy as np

from planning.planners.base import Context
from planning.planners.sixdof_polish import path_length, translation_along
from planning.planners.verdicts import motions_valid
from planning.units import FloatArray
from planning.validity import MARGIN_COLUMNS

EDGES = 12
"""Motions of the resampled run before the docking tail (sixdof_dock, seeds 0-7: 10 motions
end 0.4 % longer on average and take longer; 16 end shorter but with motions the validator
refuses)."""
MARGINS_MM = (0.01, 0.03)
"""Demanded clearance margin at the constraint samples (mm; the mm columns of
:data:`CONSTRAINED_COLUMNS`), tried in turn until the validator accepts every motion
(sixdof_dock: at 0.002 mm the validator refused every seed's result, which cannot be proven
between its samples so close to contact, and the second solve at 0.01 doubled the time)."""
HINGE_MARGIN_RAD = 1e-3
"""Demanded hinge margin at the constraint samples (rad, 0.06 deg; the two hinge columns)."""
SAMPLES = 4
"""Constraint samples per motion (fractions ``1/4 .. 1``; the fixed tail vertex excluded)."""
EXCHANGE_SAMPLES = 32
"""The fine grid of each motion after a solve: its ``EXCHANGE_SAMPLES - 1`` interior points
at ``k / EXCHANGE_SAMPLES`` (where the next constraint samples come from)."""
ROUNDS = 5
"""Most SLSQP solves per margin (exchange rounds)."""
DENSE_RETRIES = 1
"""Solves more at the same margin when the validator refuses motions of the result, with
those motions' constraint samples densified (:data:`DENSE_STEP`), before the next margin."""
DENSE_STEP = 4
"""A refused motion's constraint samples are every this-th point of its fine grid."""
ITERATIONS = 300
"""Most SLSQP iterations per solve."""
FTOL = 1e-5
"""SLSQP's tolerance on the objective (mm) of the last solve (sixdof_dock, seeds 0-7: the
same lengths as 1e-7 to 2e-5 on average, in 0.7 x the time)."""
FTOL_EXCHANGE = 1e-3
"""SLSQP's tolerance (mm) of the solves while the exchange is still adding samples: their
results only seed the next solve, and once the exchange adds none one more solve at
:data:`FTOL` ends the step (sixdof_dock, 100 seeds: mean 1.00281 -> 1.00254 x the best known
path, max 1.00473 -> 1.00435, in ~0.75 x the time; all solves at FTOL: the first of them
~30 iterations, each later one 6-33)."""
MIN_GAIN = 1e-3
"""The result must be shorter than the input by more than this fraction of its length; a
first solve that is not ends the step without further solves or a check of the candidate
(another solve costs more than it can gain)."""
SPACING = 0.01
"""Weight of the spacing term (see :func:`_objective`)."""
STEP = 1e-4
"""Central-difference step in the configuration (mm)."""
WORKSPACE_NEAR_MM = 5.0
"""A position coordinate is bounded by the workspace box when the run comes this close to
one of its faces (bounding every coordinate costs sixdof_dock 7 % of the time for nothing)."""
BIG = 1e6
"""Margins are clipped to ``[-BIG, BIG]`` (``inf``: nothing to hit; ``NaN``: violated); a
clipped probe contributes no gradient."""
CONSTRAINED_COLUMNS = tuple(
    i
    for i, name in enumerate(MARGIN_COLUMNS)
    if name not in ("shortest_rod_mm", "dock_distance_mm", "fragment_far_bone_clearance_mm")
)
"""The state validator's margin columns that are conditions: all but the shortest rod, the
distance from the dock points and the far part's bound (which holds whenever the bone
clearance does). The workspace box bounds the positions near its faces; the point model
(the reference point against spheres and bone,
:meth:`planning.validity.MotionValidator.point_model_ok`) is left to the validator's
judgement of the result."""
ACTIVE_MM = 5.0
"""A column in mm of :data:`CONSTRAINED_COLUMNS` is a constraint of a solve when its smallest
margin along the run (every motion's fine grid) is below this (see :data:`ACTIVE_RAD`)."""
ACTIVE_RAD = 0.1
"""The same for the hinge columns (rad, 5.7 deg). The others are far from their limits and
are neither evaluated nor differentiated in the solve (on sixdof_dock and sixdof_tilt only
the bone clearance is near: the probes then need no inverse kinematics, and SLSQP's problem
has one constraint per sample, not ten); after every solve the whole grid is evaluated in
every column and a column that came near joins the constraints for the next solve, and the
validator judges the result in all of them. The same paths as constraining every column
(tests/planning/test_contact_optimise.py)."""


def resample(x: FloatArray, edges: int) -> FloatArray:
    """The polyline ``(M, dim)`` as ``edges + 1`` vertices equally spaced along its arc
    length (ends kept exactly)."""
    cs = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
    t = np.linspace(0.0, cs[-1], edges + 1)
    out = np.stack([np.interp(t, cs, x[:, j]) for j in range(x.shape[1])], axis=1)
    out[0], out[-1] = x[0], x[-1]
    return np.asarray(out, dtype=float)


def _objective(q: FloatArray, n_free: int, spacing: float) -> tuple[float, FloatArray]:
    """Length of the polyline ``q`` ``(n + 1, dim)`` plus ``spacing / 2 * (n - 1) * sum
    |dq_i|^2``, and its gradient in the interior vertices ``q[1 : 1 + n_free]``.

    The sum of squares of ``n`` motions of total length ``L`` is at least ``L^2 / n``, with
    equality at equal motions, where the objective is ``L + spacing (n - 1) L^2 / (2 n)``,
    increasing in ``L``: the term spreads the vertices evenly and, being small, barely moves
    the shortest shape (a polyline's vertices are not free to slide along it under the
    constraints, so "barely", not "not at all").
    """
    n = q.shape[0] - 1
    d = np.diff(q, axis=0)
    length = np.sqrt((d * d).sum(axis=1) + 1e-12)
    u = d / length[:, None] + spacing * (n - 1) * d
    g = np.zeros_like(q)
    g[1:] += u
    g[:-1] -= u
    value = float(length.sum() + 0.5 * spacing * (n - 1) * (d * d).sum())
    return value, np.asarray(g[1 : 1 + n_free].ravel(), dtype=float)


class _Deadline(Exception):
    """The context's deadline passed during a solve."""


class _Problem:
    """The SLSQP problem of one margin: vertices ``0`` and ``n`` fixed (the run's ends)."""

    def __init__(self, ctx: Context, q: FloatArray, margin_mm: float) -> None:
        self.ctx = ctx
        self.q = np.array(q, dtype=float)
        self.n = self.q.shape[0] - 1
        self.dim = self.q.shape[1]
        self.margin_mm = margin_mm
        # the constrained columns: those near their limit somewhere along the run
        # (:meth:`activate`, before every solve)
        self.cols: list[int] = []
        self.demand = np.zeros(0)
        self.eye = np.eye(self.dim) * STEP
        # the workspace box bounds the position coordinates the run comes within
        # WORKSPACE_NEAR_MM of (the box is convex: vertices inside keep the motions inside)
        ws = ctx.problem.scene.workspace
        lo, hi = np.asarray(ws.low_mm, dtype=float), np.asarray(ws.high_mm, dtype=float)
        near = (self.q[:, :3].min(axis=0) - lo < WORKSPACE_NEAR_MM) | (
            hi - self.q[:, :3].max(axis=0) < WORKSPACE_NEAR_MM
        )
        self.bounds: list[tuple[float | None, float | None]] | None = None
        if near.any():
            one: list[tuple[float | None, float | None]] = [
                (float(lo[j]), float(hi[j])) if j < 3 and near[j] else (None, None)
                for j in range(self.dim)
            ]
            self.bounds = one * (self.n - 1)
        # constraint samples: motion e at fraction k / EXCHANGE_SAMPLES of the fine grid
        n = self.n
        e = np.repeat(np.arange(n), SAMPLES)
        k = np.tile(np.arange(1, SAMPLES + 1) * (EXCHANGE_SAMPLES // SAMPLES), n)
        keep = ~((e == n - 1) & (k == EXCHANGE_SAMPLES))  # the run's last vertex is fixed
        self.e, self.k = e[keep], k[keep]

    def full(self, z: FloatArray) -> FloatArray:
        """The run ``(n + 1, dim)`` with interior vertices ``z`` (flattened)."""
        out = self.q.copy()
        out[1 : self.n] = z.reshape(self.n - 1, self.dim)
        return out

    def activate(self, grid_margins: FloatArray) -> bool:
        """Add the columns whose smallest value in ``grid_margins`` ``(M, len(
        CONSTRAINED_COLUMNS))`` (the run's fine grid, :meth:`grid_margins`) is below
        :data:`ACTIVE_MM` (hinges :data:`ACTIVE_RAD`) to the constraints; whether any was
        added. A column once constrained stays so for the problem's later solves."""
        low = grid_margins.min(axis=0, initial=np.inf)
        added = False
        for k, i in enumerate(CONSTRAINED_COLUMNS):
            rad = MARGIN_COLUMNS[i].endswith("_rad")
            if i not in self.cols and low[k] < (ACTIVE_RAD if rad else ACTIVE_MM):
                self.cols.append(i)
                added = True
        if added:
            self.cols.sort()
            self.demand = np.array(
                [
                    HINGE_MARGIN_RAD if MARGIN_COLUMNS[i].endswith("_rad") else self.margin_mm
                    for i in self.cols
                ]
            )
        return added

    def grid_margins(self, y: FloatArray) -> FloatArray:
        """``(n, EXCHANGE_SAMPLES - 1, len(CONSTRAINED_COLUMNS))``: every constrained column
        (active or not) at the interior points of every motion's fine grid of the run ``y``."""
        fine = np.arange(1, EXCHANGE_SAMPLES) / EXCHANGE_SAMPLES
        grid = y[:-1, None] + fine[None, :, None] * (y[1:] - y[:-1])[:, None]
        m, _ = self.margins(grid.reshape(-1, self.dim), all_columns=True)
        return m.reshape(self.n, fine.size, -1)

    def margins(
        self,
        x: FloatArray,
        bone_linearisation: FloatArray | None = None,
        all_columns: bool = False,
    ) -> tuple[FloatArray, FloatArray | None]:
        """``(M, C)`` constrained margins of configurations ``(M, dim)`` (the active columns,
        or with ``all_columns`` every one of :data:`CONSTRAINED_COLUMNS`), and the bone
        clearance's linearisation (:meth:`~planning.validity.StateValidator.margins_for_gradient`:
        exact margins without ``bone_linearisation``, its tangent where given)."""
        cols = list(CONSTRAINED_COLUMNS) if all_columns else self.cols
        p, r = self.ctx.poses(x)
        states = self.ctx.validator.states
        lin: FloatArray | None = None
        if all_columns:  # the grid's check: no linearisation wanted
            m = states.margins(p, r)
        else:
            m, lin = states.margins_for_gradient(p, r, bone_linearisation, frozenset(cols))
        m = m[:, cols]
        # +inf: nothing to hit (a constant the solver may ignore); NaN counts as violated
        return np.asarray(np.clip(np.where(np.isnan(m), -BIG, m), -BIG, BIG), dtype=float), lin

    def constraint(self, e: np.ndarray, f: FloatArray) -> dict[str, object]:
        """SLSQP's inequality: the margins less the demand at fractions ``f`` of motions
        ``e`` (``(m C,)``), with the central-difference Jacobian in the interior vertices
        (the ``12 m`` probes in one :meth:`margins` call; their bone clearance is the
        tangent at their sample, from the linearisation the values at the same ``z``
        returned, so the probes need no bracket of their own)."""
        n, dim = self.n, self.dim
        seen: dict[bytes, FloatArray | None] = {}  # z -> its samples' bone linearisation

        def points(z: FloatArray) -> FloatArray:
            q = self.full(z)
            return np.asarray(q[e] + f[:, None] * (q[e + 1] - q[e]), dtype=float)

        def cons(z: FloatArray) -> FloatArray:
            m, lin = self.margins(points(z))
            seen.clear()
            seen[z.tobytes()] = lin
            return np.asarray((m - self.demand).ravel(), dtype=float)

        def jac(z: FloatArray) -> FloatArray:
            pts = points(z)
            m = pts.shape[0]
            c = len(self.cols)
            key = z.tobytes()
            lin = seen[key] if key in seen else self.margins(pts)[1]
            probe = np.concatenate([pts[:, None] + self.eye[None], pts[:, None] - self.eye[None]])
            # probe row (s, i, j) belongs to sample i
            lin_probe = None if lin is None else np.tile(np.repeat(lin, dim, axis=0), (2, 1))
            vals = self.margins(probe.reshape(-1, dim), lin_probe)[0].reshape(2, m, dim, c)
            g = (vals[0] - vals[1]) / (2.0 * STEP)  # (m, dim, c)
            g[(np.abs(vals[0]) >= BIG) | (np.abs(vals[1]) >= BIG)] = 0.0
            out = np.zeros((m, c, n + 1, dim))
            rows = np.arange(m)
            out[rows, :, e] += ((1.0 - f)[:, None, None] * g).transpose(0, 2, 1)
            out[rows, :, e + 1] += (f[:, None, None] * g).transpose(0, 2, 1)
            return np.asarray(out[:, :, 1:n].reshape(m * c, -1), dtype=float)

        return {"type": "ineq", "fun": cons, "jac": jac}

    def solve(self, give_up_above_mm: float = np.inf) -> FloatArray | None:
        """The optimised run, or ``None`` when the first solve's is longer than
        ``give_up_above_mm``. Stops at the context's deadline, polled every iteration (the
        iterate then reached is returned)."""
        from scipy.optimize import minimize

        n = self.n
        e, k = self.e, self.k
        y = self.q
        reached = [y[1:n].ravel()]
        self.activate(self.grid_margins(y).reshape(-1, len(CONSTRAINED_COLUMNS)))

        def poll(z: FloatArray) -> None:
            reached[0] = np.array(z, dtype=float)
            if self.ctx.timed_out():
                raise _Deadline

        exchanging = True  # the exchange is adding samples: the looser tolerance
        for round_no in range(ROUNDS):
            last = not exchanging or round_no == ROUNDS - 1
            try:
                res = minimize(
                    lambda z: _objective(self.full(z), n - 1, SPACING),
                    y[1:n].ravel(),
                    jac=True,
                    method="SLSQP",
                    bounds=self.bounds,
                    constraints=(
                        [self.constraint(e.copy(), k / EXCHANGE_SAMPLES)] if self.cols else []
                    ),
                    callback=poll,
                    options={"maxiter": ITERATIONS, "ftol": FTOL if last else FTOL_EXCHANGE},
                )
                z = np.asarray(res.x, dtype=float)
            except _Deadline:
                z = reached[0]
            y = self.full(z)
            self.q = y
            if round_no == 0 and path_length(y) > give_up_above_mm:
                return None
            if self.ctx.timed_out() or round_no == ROUNDS - 1:
                break
            every = self.grid_margins(y)
            # a column that came near its limit is a constraint from the next solve on
            joined = self.activate(every.reshape(-1, every.shape[-1]))
            if last and not joined:
                break
            # each column's margin as a fraction of its demand; below 1/2 is a new sample
            at = [CONSTRAINED_COLUMNS.index(i) for i in self.cols]
            worst = (every[:, :, at] / self.demand).min(axis=2, initial=np.inf)
            add = np.flatnonzero(worst.min(axis=1) < 0.5)
            kk = worst[add].argmin(axis=1) + 1  # grid index k of fraction k / EXCHANGE_SAMPLES
            new = ~np.isin(add * EXCHANGE_SAMPLES + kk, e * EXCHANGE_SAMPLES + k)
            if not new.any() and not joined:
                exchanging = False  # one more solve, at FTOL, on these samples
                continue
            exchanging = True
            e = np.concatenate([e, add[new]])
            k = np.concatenate([k, kk[new]])
        self.e, self.k = e, k
        return y

    def densify(self, motions: np.ndarray) -> None:
        """Constraint samples at every :data:`DENSE_STEP`-th point of the fine grid of the
        run's ``motions`` (those the validator refused), besides those they have."""
        kk = np.arange(DENSE_STEP, EXCHANGE_SAMPLES, DENSE_STEP)
        e = np.repeat(np.asarray(motions, dtype=int), kk.size)
        k = np.tile(kk, len(motions))
        new = ~np.isin(e * EXCHANGE_SAMPLES + k, self.e * EXCHANGE_SAMPLES + self.k)
        self.e = np.concatenate([self.e, e[new]])
        self.k = np.concatenate([self.k, k[new]])


def optimise_contact(
    ctx: Context, x: FloatArray, normal: FloatArray, tail_mm: float
) -> FloatArray | None:
    """The contact optimisation of a docked orientation-"plan" path ``(N, dim)`` (module doc).

    ``x`` ends with a pure translation into contact (its docking tail); ``normal`` is the
    direction out of contact at the goal. A tail along ``normal`` longer than ``tail_mm`` is
    shortened to ``tail_mm`` when that motion is valid (another tail is kept as it is) and
    the run before it is optimised. Returns ``(N', dim)`` with the same ends, more than
    :data:`MIN_GAIN` shorter in the configuration metric and every motion valid; ``None``
    (keep ``x``) when orientation is "interpolate", ``x`` has fewer than three vertices or
    does not end with a pure translation, the deadline has passed, or no optimised path is
    valid and shorter.
    """
    p = np.asarray(x, dtype=float).reshape(-1, ctx.dim)
    if not ctx.planned or p.shape[0] < 3 or ctx.timed_out():
        return None
    if not np.array_equal(p[-2, 3:], p[-1, 3:]):
        return None
    head = p[:-1]
    before = path_length(p)
    n_hat = np.asarray(normal, dtype=float)
    w = np.concatenate([ctx.goal_mm + tail_mm * n_hat, ctx.goal_x[3:]])
    d = p[-2] - p[-1]
    shorter_tail = translation_along(d, n_hat) and float(d[:3] @ n_hat) > tail_mm
    if shorter_tail and bool(motions_valid(ctx, w[None], p[-1:])[0]):
        head = np.concatenate([p[:-2], w[None]])
    q = resample(head, EDGES)
    # the whole path must end MIN_GAIN shorter than the input (the resampled run's
    # chords, or the shorter tail, may be shorter than the input without being valid)
    goal_length = before * (1.0 - MIN_GAIN)
    give_up = goal_length - float(np.linalg.norm(p[-1] - head[-1]))
    problem: _Problem | None = None
    for margin in MARGINS_MM:
        smaller = problem
        problem = _Problem(ctx, q, margin)
        if smaller is not None:
            # the samples the smaller margin's exchange and densification found needed
            problem.e, problem.k = smaller.e, smaller.k
        for attempt in range(1 + DENSE_RETRIES):
            solved = problem.solve(give_up)
            if solved is None:
                return None
            q, give_up = solved, np.inf
            cand = np.asarray(np.concatenate([q, p[-1:]]), dtype=float)
            if path_length(cand) > goal_length:
                return None
            # the validator itself (not a remembered verdict) judges the candidate
            ok = np.asarray(ctx.motions_valid(cand[:-1], cand[1:]), dtype=bool)
            if ok.all():
                return cand
            refused = np.flatnonzero(~ok[:-1])  # the run's motions (the tail is fixed)
            if ctx.timed_out() or refused.size == 0 or attempt == DENSE_RETRIES:
                break
            problem.densify(refused)
        if ctx.timed_out():
            break
    return None
