"""Improved RRT* of the seed paper (section 3, Algorithm 1).

On top of the RRT* loop of :mod:`planning.planners.rrt_star`:

* target-bias sampling (eq. 2) with a larger ``p_a``;
* sampling constraint (3.1): a new random sample may not be farther from the goal,
  measured along the start-goal axis, than the last accepted random sample; it is
  re-sampled until that holds. Re-sampling uniformly in the box until the
  constraint holds is the same distribution as sampling uniformly in the part of
  the box inside the slab ``|(x_goal - x) . e| <= a_last``, which is how it is drawn
  (rejection from that slab's bounding prism, so it stays fast when the slab is thin);
* extension strategy (eq. 3-5): ``x_new = x_nearest + s (xi n_goal + (1 - xi) n_rand)``
  with ``s = min(sigma, |x_rand - x_nearest|)``;
* variable weight (eq. 6): after iteration ``K``, ``xi <- xi (attempt_max - K) / attempt_max``
  (the recursion as printed, so ``xi_K = xi_0 prod_k (1 - k / attempt_max)``).

One addition, not in the paper: **stall reset**. Each accepted sample is uniform in
the allowed slab, so the slab half-width ``a_last`` shrinks geometrically (about a
factor e per sample) and after some twenty random samples every sample lies on the
plane through the goal normal to the start-goal axis. When an obstacle sits on
that axis (as in the paper case's stand-in sphere, whose centre is on the
start-goal segment) the tree's frontier node behind it is then the nearest node to
every sample and every extension from it is blocked: the literal method stalls
for good (on the paper case 72 of 100 seeds end APPROXIMATE after
attempt_max; see ``benchmarks/bench_planners.py``). With
``stall_reset_iterations = n > 0``, after ``n`` consecutive iterations that add no
node, ``a_last`` is reset to the start's axial distance (the whole box) and the
shrinking begins again. ``0`` is the literal paper method. In orientation "plan" a
stall reset also switches to unconstrained (uniform) samples until the tree grows
again: in 6-D the slab's samples make the nodes nearest the goal (e.g. a fragment
turned early and jammed beside the bone on ``benchmarks/suite/sixdof_dock.json``)
the nearest node of almost every sample, and the re-shrinking slab keeps them so.

Two more additions, orientation "plan" only (6-DOF; "interpolate" is the paper's loop):

* **Blocked goal weight.** Eq. 6 decays ``xi`` with the iteration count alone
  (``xi_K ~ xi_0 exp(-K^2 / (2 attempt_max))``: still 0.18 at K = 100). In 6-D the
  start is often jammed, e.g. a bayonet overlap beside the bone, where every step
  with a goal component hits the bone until the fragment has pulled out to length;
  the weighted extension keeps pulling into it. So each iteration that adds no node
  also multiplies ``xi`` by ``blocked_xi_factor`` (0.5): a blocked goal direction
  stops steering the random extensions. On ``benchmarks/suite/sixdof_dock.json``
  the tree's iterations went from a median 186 to 80 (20 seeds) and a whole plan
  takes about 0.7 x the time, at post-processed lengths 1.0885 vs 1.0867 x the
  lower bound (mean, 60 seeds; max 1.105 vs 1.098).
* **Goal connect** (8 steps by default). A goal-biased node goes on towards the goal
  (the docking approach pose) in up to ``goal_connect_steps`` more rotation-first
  steps, the chain checked in one validator call and its valid prefix added as a
  chain (:func:`planning.planners.rrt_star._connect`), as RRT-Connect's CONNECT does:
  the last stretch, once clear, costs one iteration instead of one per step. With 8
  steps and the blocked goal weight the dock's iterations are a median 28 (the
  states checked 4000 -> 1030). It was off by default while the local post-processing
  left more of its raw paths (which finish their turn early) in a longer local minimum
  (60 seeds: 1.0919 vs 1.0885 x the lower bound); the contact optimisation now finds
  the same short path from either (sixdof_dock, 100 seeds: mean 1.00244 vs 1.00254 x
  the best known path, max 1.00435 both), with the plan about 0.8 x the time; the
  docking cases certify as often (72 % without recovery, 100 % with, 20 seeds each)
  and the tilt's paths are as short. Without the contact optimisation the polished
  dock paths stay a little longer (five dock variants: -0.2 to +0.6 %).

Orientation "plan" (6-DOF, :mod:`planning.planners.base`): configurations are
``[position, r rotvec]``; the sampling constraint applies to the position part as
above (the axial slab), the rotation part is uniform in its box; the target bias
and the weighted extension (eq. 3-5) act on the whole configuration, so the goal
direction ``n_goal`` also turns the fragment towards the goal rotation. A
goal-biased target (``x_rand = x_goal``) is stepped rotation first
(:meth:`~planning.planners.base.Context.steer_to_goal`), so docking ends in a
pure translation.

Docked goals in "plan" (``dock_approach_mm > 0``): when the goal pose is in bone
contact (:func:`planning.planners.postprocess.docking_direction`), the tree aims at
the *approach pose* ``[p_goal + a n, v_goal]`` (``a`` = ``dock_approach_mm`` along
the contact normal ``n``, the goal rotation) instead, and the path ends with the
straight docking translation from it (checked once, before the tree grows). A tree
asked for the docked goal itself must arrive within ``u`` with the goal rotation
already next to the bone, where a turning step hits it: on
``benchmarks/suite/sixdof_dock.json`` 23 of 100 seeds reached the goal in 10 s.
When the approach pose or its docking motion is invalid, the goal is planned to
directly, as before. Orientation "interpolate" is unchanged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from planning.planners.base import CommonConfig, Context, PlanResult, bounded
from planning.planners.postprocess import docking_direction
from planning.planners.rrt_star import RRTStarConfig, grow_rrt_star
from planning.units import FloatArray


@dataclass(frozen=True)
class ImprovedRRTStarConfig:
    """Improved RRT* settings (paper names in brackets).

    Attributes
    ----------
    step_mm, rewire_radius_mm, attempt_max, goal_tolerance_mm :
        As :class:`~planning.planners.rrt_star.RRTStarConfig` (same defaults, so the
        comparison with RRT* isolates the improvements).
    goal_bias : float in [0, 1)
        Target bias [p_a], "set larger" than RRT*'s: 0.2.
    xi0 : float in [0, 1]
        Initial goal weight [xi] of the extension strategy.
    sampling_constraint : bool
        Apply the axial sampling constraint of section 3.1.
    max_resample_batches : int
        Safety cap on re-sampling (16 draws per batch); when exhausted the goal is
        used as the target. Not reached in practice.
    stall_reset_iterations : int in [0, 10^6]
        Reset the sampling constraint after this many consecutive iterations without
        a new node (see the module docstring); 0 disables (the literal paper method).
    dock_approach_mm : float in [0, 100]
        Orientation "plan", docked goal: plan to the approach pose this far back along
        the contact normal, then dock straight (module docstring); 0 disables.
    goal_connect_steps : int in [0, 1000]
        Orientation "plan": a goal-biased node goes on towards the goal in up to this
        many more steps, one validator call (module docstring, "Goal connect"); 8 by
        default, 0 disables. Orientation "interpolate" is the paper's loop whatever the
        value.
    blocked_xi_factor : float in (0, 1]
        Orientation "plan": each iteration that adds no node also multiplies the goal
        weight ``xi`` by this (module docstring, "Blocked goal weight"); 1 disables.
    """

    step_mm: float = 2.0
    rewire_radius_mm: float = 10.0
    goal_bias: float = 0.2
    attempt_max: int = 5000
    goal_tolerance_mm: float | None = None
    xi0: float = 0.5
    sampling_constraint: bool = True
    max_resample_batches: int = 1000
    stall_reset_iterations: int = 25
    dock_approach_mm: float = 4.0
    goal_connect_steps: int = 8
    blocked_xi_factor: float = 0.5
    common: CommonConfig = field(default_factory=CommonConfig)

    def __post_init__(self) -> None:
        bounded("xi0", self.xi0, 0.0, 1.0)
        bounded("max_resample_batches", self.max_resample_batches, 1, 10**6)
        bounded("stall_reset_iterations", self.stall_reset_iterations, 0, 10**6)
        bounded("dock_approach_mm", self.dock_approach_mm, 0.0, 100.0)
        bounded("goal_connect_steps", self.goal_connect_steps, 0, 1000)
        bounded("blocked_xi_factor", self.blocked_xi_factor, 0.0, 1.0, low_open=True)
        self.as_rrt_star()  # validates the shared fields

    def as_rrt_star(self) -> RRTStarConfig:
        return RRTStarConfig(
            step_mm=self.step_mm,
            rewire_radius_mm=self.rewire_radius_mm,
            goal_bias=self.goal_bias,
            attempt_max=self.attempt_max,
            goal_tolerance_mm=self.goal_tolerance_mm,
            common=self.common,
        )


class AxialSampler:
    """Uniform samples in the box, constrained to ``|(x_goal - x) . e| <= a_last``.

    ``e`` is the unit start-goal direction, ``a_last`` the axial distance of the last
    accepted sample (initially the start's).
    """

    def __init__(self, ctx: Context, rng: np.random.Generator, max_batches: int) -> None:
        self.ctx = ctx
        self.rng = rng
        self.max_batches = max_batches
        e = ctx.axis
        helper = np.eye(3)[int(np.argmin(np.abs(e)))]
        u = np.cross(e, helper)
        u /= np.linalg.norm(u)
        v = np.cross(e, u)
        self.frame = np.stack([e, u, v])  # rows
        corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
        corners = ctx.low + corners * (ctx.high - ctx.low)
        local = (corners - ctx.goal_mm) @ self.frame.T
        self.lo = local.min(axis=0)
        self.hi = local.max(axis=0)
        self._box = (tuple(float(v) for v in ctx.low), tuple(float(v) for v in ctx.high))
        self.a_start = float(abs((ctx.goal_mm - ctx.start_mm) @ e))
        self.a_last = self.a_start
        self.resets = 0

    def reset(self) -> None:
        """Lift the constraint back to the whole box (stall reset)."""
        self.a_last = self.a_start
        self.resets += 1

    def axial(self, x: FloatArray) -> float:
        return float(abs((self.ctx.goal_mm - x) @ self.ctx.axis))

    def sample(self) -> FloatArray | None:
        """A configuration: the constrained position, then (in "plan") the rotation part."""
        p = self._sample_position()
        if p is None:
            return None
        if not self.ctx.planned:
            return p
        return np.concatenate([p, self.ctx.sample_rotation_part(self.rng, 1)[0]])

    def _sample_position(self) -> FloatArray | None:
        """The first of 16 draws in the slab's prism that lies in the box, per batch.

        ``lo + (hi - lo) * random`` is what ``rng.uniform(lo, hi)`` computes, draw for
        draw (the same stream and values, cheaper with array bounds), and the box
        test is the same comparisons in plain floats, stopping at the first hit."""
        lo = self.lo.copy()
        hi = self.hi.copy()
        lo[0] = max(lo[0], -self.a_last)
        hi[0] = min(hi[0], self.a_last)
        width = hi - lo
        (lx, ly, lz), (hx, hy, hz) = self._box
        for _ in range(self.max_batches):
            local = lo + width * self.rng.random((16, 3))
            pts = self.ctx.goal_mm + local @ self.frame
            for k, (x0, x1, x2) in enumerate(pts.tolist()):
                if lx <= x0 <= hx and ly <= x1 <= hy and lz <= x2 <= hz:
                    x = np.asarray(pts[k], dtype=float)
                    self.a_last = self.axial(x)
                    return x
        return None


def docking_approach(ctx: Context, approach_mm: float) -> FloatArray | None:
    """``(dim,)`` approach configuration of a docked goal, or ``None``.

    Orientation "plan" only: ``[p_goal + approach_mm n, v_goal]`` with ``n`` the unit
    contact normal at the goal (:func:`~planning.planners.postprocess.docking_direction`),
    when that pose is valid and inside the workspace box and the pure translation
    from it to the goal passes the motion validator; else ``None`` (also for
    ``approach_mm = 0`` or a goal not in bone contact).
    """
    if not ctx.planned or approach_mm <= 0.0:
        return None
    normal = docking_direction(ctx)
    if normal is None:
        return None
    w = np.concatenate([ctx.goal_mm + approach_mm * normal, ctx.goal_x[3:]])
    if np.any(w[:3] < ctx.low) or np.any(w[:3] > ctx.high):
        return None
    if not (ctx.states_valid(w[None])[0] and ctx.motions_valid(w, ctx.goal_x)[0]):
        return None
    return np.asarray(w, dtype=float)


def improved_rrt_star(
    ctx: Context,
    rng: np.random.Generator,
    cfg: ImprovedRRTStarConfig,
    name: str,
    seed: int | None,
) -> PlanResult:
    """Improved RRT* (paper Algorithm 1)."""
    sampler = AxialSampler(ctx, rng, cfg.max_resample_batches)
    approach = docking_approach(ctx, cfg.dock_approach_mm)
    goal = ctx.goal_x if approach is None else approach
    state = {"xi": cfg.xi0, "stalled": 0.0, "explore": 0.0}
    a = float(cfg.attempt_max)

    def target(k: int) -> tuple[FloatArray, bool]:
        if rng.random() < cfg.goal_bias:
            return goal, True
        if cfg.sampling_constraint and not state["explore"]:
            x = sampler.sample()
            if x is None:  # pragma: no cover - cap not reached in practice
                return goal, True
            return x, False
        return ctx.sample_uniform(rng, 1)[0], False

    def extend(x_near: FloatArray, x_rand: FloatArray, is_goal: bool, k: int) -> FloatArray:
        xi = state["xi"]
        state["xi"] = xi * max(a - k, 0.0) / a  # eq. 6, for the next iteration
        if is_goal and ctx.planned:  # 6-DOF goal step: rotation first (Context.steer_to_goal)
            return ctx.steer_to_goal(x_near, cfg.step_mm, goal)
        to_goal = goal - x_near
        dg = float(np.sqrt(to_goal @ to_goal))
        to_rand = x_rand - x_near
        dr = float(np.sqrt(to_rand @ to_rand))
        if dg < 1e-12 or dr < 1e-12:
            return np.array(x_near, dtype=float)
        n_goal = to_goal / dg
        n_rand = to_rand / dr
        direction = xi * n_goal + (1.0 - xi) * n_rand
        return np.asarray(x_near + min(cfg.step_mm, dr) * direction, dtype=float)

    def feedback(added: bool) -> None:
        if ctx.planned and not added:
            state["xi"] *= cfg.blocked_xi_factor  # blocked goal weight (6-DOF)
        state["stalled"] = 0.0 if added else state["stalled"] + 1.0
        if added:
            state["explore"] = 0.0
        n = cfg.stall_reset_iterations
        if n and state["stalled"] >= n:
            sampler.reset()
            state["stalled"] = 0.0
            # 6-DOF: explore (unconstrained samples) until the tree grows again
            state["explore"] = 1.0 if ctx.planned else 0.0

    result = grow_rrt_star(
        ctx,
        name,
        seed,
        cfg.as_rrt_star(),
        target,
        extend,
        feedback,
        approach=approach,
        connect_steps=cfg.goal_connect_steps if ctx.planned else 0,
    )
    if sampler.resets:
        result = dataclasses.replace(
            result, reason=f"{result.reason} ({sampler.resets} stall resets)"
        )
    return result
