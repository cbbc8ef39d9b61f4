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

1. The docking tail (the final pure translation into contact) is shortened to ``tail_mm``
   along the contact normal when that motion is valid, and the run before it is resampled
   as :data:`EDGES` motions of equal length in the configuration metric.
2. The interior vertices are moved by SLSQP to minimise the path's configuration length
   (plus a small spacing term that keeps them evenly spread and does not move the optimal
   shape, :func:`_objective`) subject to the state validator's own margins
   (:meth:`planning.validity.StateValidator.margins`, every column that is a condition,
   :data:`CONSTRAINED_COLUMNS`) ``>= margin`` at :data:`SAMPLES` points of every motion,
   gradients by central differences in the configuration. Semi-infinite exchange: after
   each solve every motion is sampled :data:`EXCHANGE_SAMPLES` times and where a margin
   falls below ``margin / 2`` its worst point becomes a constraint sample too; up to
   :data:`ROUNDS` solves. A first solve that does not shorten the path by
   :data:`MIN_GAIN` ends the step (a path the polish would already leave near its optimum).
3. **The validator judges the result**: it is returned only when every motion passes
   :meth:`Context.motions_valid` (the continuous check itself, not a remembered verdict)
   and the path is shorter than the input. Otherwise the next margin of
   :data:`MARGINS_MM` is tried from that result (a motion the validator cannot prove at a
   small margin usually passes at a larger one); when none passes, ``None``.

The optimiser only proposes: nothing it computes is trusted, so a returned path is valid,
has the input's ends and is shorter. It is the planner's code; the suite's best known path
(``benchmarks/suite/optima.py``) is found by separate code (on the planners' clearance
function, judged by the validator), the suite's lower bound by a branch and bound, and the
certificate (:mod:`planning.certify`) is independent of all of them.

**Cost.** Each SLSQP iteration evaluates the margins of ``13 m`` states (``m`` constraint
samples with their 12 central-difference neighbours) in one call. The deadline
(:meth:`Context.timed_out`) is polled between solves.
"""

from __future__ import annotations

import numpy as np

from planning.planners.base import Context
from planning.units import FloatArray
from planning.validity import MARGIN_COLUMNS

EDGES = 12
"""Motions of the resampled run before the docking tail (sixdof_dock, seeds 0-7: 10 motions
end 0.4 % longer on average and take longer; 16 end shorter but with motions the validator
refuses)."""
MARGINS_MM = (0.01, 0.03)
"""Demanded margin at the constraint samples (mm; rad for the hinge columns), tried in turn
until the validator accepts every motion (sixdof_dock: at 0.002 mm the validator refused
every seed's result, which cannot be proven between its samples so close to contact, and
the second solve at 0.01 doubled the time)."""
SAMPLES = 4
"""Constraint samples per motion (fractions ``1/4 .. 1``; the fixed tail vertex excluded)."""
EXCHANGE_SAMPLES = 32
"""Fine samples per motion after each solve (where the next constraint samples come from)."""
ROUNDS = 5
"""Most SLSQP solves per margin (exchange rounds)."""
ITERATIONS = 300
"""Most SLSQP iterations per solve."""
FTOL = 1e-5
"""SLSQP's tolerance on the objective (mm; sixdof_dock, seeds 0-7: the same lengths as
1e-7 to 2e-5 on average, in 0.7 x the time)."""
MIN_GAIN = 1e-3
"""The first solve must shorten the path by more than this fraction of its length, else the
step ends without further solves or a validator check (on a path already within 0.1 % of
a local optimum another solve costs more than it can gain: sixdof_tilt's polished path,
0.04 % above its exact optimum, gains 0.01 %)."""
SPACING = 0.01
"""Weight of the spacing term (see :func:`_objective`)."""
STEP = 1e-4
"""Central-difference step in the configuration (mm)."""
BIG = 1e6
"""Margins are clipped to ``[-BIG, BIG]`` (``inf``: nothing to hit; ``NaN``: violated)."""
CONSTRAINED_COLUMNS = tuple(
    i
    for i, name in enumerate(MARGIN_COLUMNS)
    if name not in ("shortest_rod_mm", "dock_distance_mm", "fragment_far_bone_clearance_mm")
)
"""The margin columns that are conditions (a state is valid iff each is ``>= 0``): all but
the shortest rod, the distance from the dock points and the far part's bound (which holds
whenever the bone clearance does)."""


def path_length(x: FloatArray) -> float:
    """Configuration length ``sum |x_{i+1} - x_i|`` of ``(N, dim)``."""
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum())


def resample(x: FloatArray, edges: int) -> FloatArray:
    """The polyline ``(M, dim)`` as ``edges`` motions of equal length (by arc length)."""
    cs = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
    t = np.linspace(0.0, cs[-1], edges + 1)
    out = np.stack([np.interp(t, cs, x[:, j]) for j in range(x.shape[1])], axis=1)
    out[0], out[-1] = x[0], x[-1]
    return np.asarray(out, dtype=float)


def _objective(q: FloatArray, n_free: int, spacing: float) -> tuple[float, FloatArray]:
    """Length of the polyline ``q`` ``(n + 1, dim)`` plus ``spacing / 2 * (n - 1) * sum
    |dq_i|^2``, and its gradient in the interior vertices ``q[1 : 1 + n_free]``.

    For a given shape the sum of squares is smallest, ``L^2 / n``, at equal spacing, where
    the objective is ``L + spacing (n - 1) L^2 / (2 n)``, increasing in the length ``L``:
    the term spreads the vertices evenly and does not move the optimal shape.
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


class _Problem:
    """The SLSQP problem of one margin: vertices ``0`` and ``n`` fixed (the run's ends)."""

    def __init__(self, ctx: Context, q: FloatArray, margin: float) -> None:
        self.ctx = ctx
        self.q = np.array(q, dtype=float)
        self.n = self.q.shape[0] - 1
        self.dim = self.q.shape[1]
        self.margin = margin
        self.cols = list(CONSTRAINED_COLUMNS)
        self.eye = np.eye(self.dim) * STEP

    def full(self, z: FloatArray) -> FloatArray:
        out = self.q.copy()
        out[1 : self.n] = z.reshape(self.n - 1, self.dim)
        return out

    def margins(self, x: FloatArray) -> FloatArray:
        """``(M, C)`` constrained margins of configurations ``(M, dim)``."""
        p, r = self.ctx.poses(x)
        m = self.ctx.validator.states.margins(p, r)[:, self.cols]
        # +inf: nothing to hit (a constant the solver may ignore); NaN counts as violated
        return np.asarray(np.clip(np.where(np.isnan(m), -BIG, m), -BIG, BIG), dtype=float)

    def constraint(self, e: np.ndarray, f: FloatArray) -> dict[str, object]:
        n, dim = self.n, self.dim

        def points(z: FloatArray) -> FloatArray:
            q = self.full(z)
            return np.asarray(q[e] + f[:, None] * (q[e + 1] - q[e]), dtype=float)

        def cons(z: FloatArray) -> FloatArray:
            return np.asarray((self.margins(points(z)) - self.margin).ravel(), dtype=float)

        def jac(z: FloatArray) -> FloatArray:
            pts = points(z)
            m = pts.shape[0]
            c = len(self.cols)
            probe = np.concatenate([pts[:, None] + self.eye[None], pts[:, None] - self.eye[None]])
            vals = self.margins(probe.reshape(-1, dim)).reshape(2, m, dim, c)
            g = (vals[0] - vals[1]) / (2.0 * STEP)  # (m, dim, c)
            out = np.zeros((m, c, n + 1, dim))
            rows = np.arange(m)
            out[rows, :, e] += ((1.0 - f)[:, None, None] * g).transpose(0, 2, 1)
            out[rows, :, e + 1] += (f[:, None, None] * g).transpose(0, 2, 1)
            return np.asarray(out[:, :, 1:n].reshape(m * c, -1), dtype=float)

        return {"type": "ineq", "fun": cons, "jac": jac}

    def solve(self, give_up_above_mm: float = np.inf) -> FloatArray | None:
        """The optimised run, or ``None`` when the first solve's is longer than
        ``give_up_above_mm``."""

        from scipy.optimize import minimize

        n = self.n
        base = np.arange(1, SAMPLES + 1) / SAMPLES
        e = np.repeat(np.arange(n), SAMPLES)
        f = np.tile(base, n)
        keep = ~((e == n - 1) & (f == 1.0))  # the run's last vertex is fixed
        e, f = e[keep], f[keep]
        fine = np.linspace(0.0, 1.0, EXCHANGE_SAMPLES + 1)[1:-1]
        y = self.q
        for round_no in range(ROUNDS):
            res = minimize(
                lambda z: _objective(self.full(z), n - 1, SPACING),
                y[1:n].ravel(),
                jac=True,
                method="SLSQP",
                constraints=[self.constraint(e.copy(), f.copy())],
                options={"maxiter": ITERATIONS, "ftol": FTOL},
            )
            y = self.full(np.asarray(res.x, dtype=float))
            self.q = y
            if round_no == 0 and path_length(y) > give_up_above_mm:
                return None
            if self.ctx.timed_out():
                break
            grid = y[:-1, None] + fine[None, :, None] * (y[1:] - y[:-1])[:, None]
            worst = self.margins(grid.reshape(-1, self.dim)).min(axis=1).reshape(n, -1)
            add = np.flatnonzero(worst.min(axis=1) < 0.5 * self.margin)
            if add.size == 0:
                break
            e = np.concatenate([e, add])
            f = np.concatenate([f, fine[worst[add].argmin(axis=1)]])
        return y


def optimise_contact(
    ctx: Context, x: FloatArray, normal: FloatArray, tail_mm: float
) -> FloatArray | None:
    """The contact optimisation of a docked orientation-"plan" path ``(N, dim)`` (module doc).

    ``x`` ends with a pure translation into contact (its docking tail); ``normal`` is the
    direction out of contact at the goal. The tail is shortened to ``tail_mm`` along
    ``normal`` when that motion is valid (else kept) and the run before it is optimised.
    Returns ``(N', dim)`` with the same ends, at least :data:`MIN_GAIN` shorter in the
    configuration metric and every motion valid; ``None`` (keep ``x``) when orientation is
    "interpolate", ``x`` has fewer than three vertices or does not end with a pure
    translation, the deadline has passed, or no optimised path is valid and shorter.
    """
    p = np.asarray(x, dtype=float).reshape(-1, ctx.dim)
    if not ctx.planned or p.shape[0] < 3 or ctx.timed_out():
        return None
    if not np.array_equal(p[-2, 3:], p[-1, 3:]):
        return None
    head = p[:-1]
    before = path_length(p)
    w = np.concatenate([ctx.goal_mm + tail_mm * np.asarray(normal, dtype=float), ctx.goal_x[3:]])
    if bool(ctx.motions_valid(w[None], p[-1:])[0]):
        head = np.concatenate([p[:-2], w[None]])
    q = resample(head, EDGES)
    # the whole path must end MIN_GAIN shorter than the input (the resampled run's
    # chords, or the shorter tail, may be shorter than the input without being valid)
    give_up = before * (1.0 - MIN_GAIN) - float(np.linalg.norm(p[-1] - head[-1]))
    for margin in MARGINS_MM:
        solved = _Problem(ctx, q, margin).solve(give_up)
        if solved is None:
            return None
        q, give_up = solved, np.inf
        cand = np.asarray(np.concatenate([q, p[-1:]]), dtype=float)
        if path_length(cand) > before * (1.0 - MIN_GAIN):
            return None
        if bool(ctx.motions_valid(cand[:-1], cand[1:]).all()):
            return cand
        if ctx.timed_out():
            break
    return None
