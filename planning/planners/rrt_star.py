"""RRT* (Karaman & Frazzoli), the paper's baseline, and the tree core it shares with
improved RRT* (:mod:`planning.planners.improved_rrt_star`).

One iteration (paper Algorithm 1 without the two improvements):

1. target: the goal with probability ``goal_bias`` (eq. 2), else uniform in the box;
2. ``x_nearest``: the tree node nearest to the target (the configuration metric);
3. ``x_new``: a step of at most ``step_mm`` (sigma) from ``x_nearest`` towards the target;
4. discard unless the motion ``x_nearest -> x_new`` is valid;
5. choose-parent: among the nodes within ``rewire_radius_mm`` (r; in orientation
   "plan" ``Context.ball_radius(n, r)``, the d-dimensional RRT* radius capped by r), the one giving
   ``x_new`` the lowest cost through a valid motion;
6. rewire: nodes within r that get cheaper through ``x_new`` (valid motion) are re-parented
   (steps 4-6 check only the motions that can change their outcome:
   :func:`_choose_parent_and_rewire`; a new node the validator's cheap screen proves
   invalid ends the iteration before them);
7. stop when ``|x_new - x_goal| < u`` (the goal tolerance, in the configuration
   metric, so in "plan" the rotation must be close too) and the final motion to
   the goal is valid; the goal becomes the last node of the path.

Everything is in configurations ``x`` (:mod:`planning.planners.base`): positions
in orientation "interpolate", position and weighted rotation vector in "plan".

After ``attempt_max`` iterations without reaching the goal the result is APPROXIMATE
(path to the node nearest the goal).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from planning.planners.base import (
    CommonConfig,
    Context,
    PlanResult,
    Status,
    Tree,
    bounded,
    finish,
)
from planning.units import FloatArray

Target = Callable[[int], tuple[FloatArray, bool]]
"""``target(k) -> (x_rand, is_goal)`` for iteration ``k`` (1-based)."""
Extend = Callable[[FloatArray, FloatArray, bool, int], FloatArray]
"""``extend(x_nearest, x_rand, is_goal, k) -> x_new``."""


@dataclass(frozen=True)
class RRTStarConfig:
    """RRT* settings (paper section 3 names in brackets).

    Attributes
    ----------
    step_mm : float in (0, 100]
        Extension step [sigma]. The paper does not give it; 2 mm with r = 10 mm gives
        rewired paths of about nine nodes on the paper case, as its Table 2 reports.
    rewire_radius_mm : float in (0, 200]
        Choose-parent and rewire radius [r] in the pose metric.
    goal_bias : float in [0, 1)
        Target-bias probability [p_a]; 0.05 is the common RRT default.
    attempt_max : int in [1, 10^6]
        Iterations [attempt_max].
    goal_tolerance_mm : float or None
        Stop distance [u]; ``None`` takes the scene's ``goal_tolerance_mm``.
    common : CommonConfig
    """

    step_mm: float = 2.0
    rewire_radius_mm: float = 10.0
    goal_bias: float = 0.05
    attempt_max: int = 5000
    goal_tolerance_mm: float | None = None
    common: CommonConfig = field(default_factory=CommonConfig)

    def __post_init__(self) -> None:
        bounded("step_mm", self.step_mm, 0.0, 100.0, low_open=True)
        bounded("rewire_radius_mm", self.rewire_radius_mm, 0.0, 200.0, low_open=True)
        bounded("goal_bias", self.goal_bias, 0.0, 0.999)
        bounded("attempt_max", self.attempt_max, 1, 1_000_000)
        if self.goal_tolerance_mm is not None:
            bounded("goal_tolerance_mm", self.goal_tolerance_mm, 0.0, 50.0, low_open=True)


def steer(x_from: FloatArray, x_to: FloatArray, step_mm: float) -> FloatArray:
    """At most ``step_mm`` from ``x_from`` towards ``x_to`` (``x_to`` itself when closer)."""
    d = x_to - x_from
    dist = float(np.sqrt(d @ d))
    if dist <= step_mm:
        return np.array(x_to, dtype=float)
    return np.asarray(x_from + (step_mm / dist) * d, dtype=float)


def uniform_target(ctx: Context, rng: np.random.Generator, goal_bias: float) -> Target:
    """Eq. 2 with uniform random samples (configurations): the goal with probability
    ``goal_bias``."""

    def target(k: int) -> tuple[FloatArray, bool]:
        if rng.random() < goal_bias:
            return ctx.goal_x, True
        return ctx.sample_uniform(rng, 1)[0], False

    return target


def grow_rrt_star(
    ctx: Context,
    name: str,
    seed: int | None,
    cfg: RRTStarConfig,
    target: Target,
    extend: Extend,
    feedback: Callable[[bool], None] | None = None,
    approach: FloatArray | None = None,
    connect_steps: int = 0,
) -> PlanResult:
    """The RRT* loop shared by RRT* and improved RRT* (see the module docstring).

    ``feedback(added)`` is told after every iteration whether it added a node.
    ``connect_steps`` : int
        Goal connect (improved RRT* in orientation "plan"): a goal-biased iteration
        whose node is added goes on towards the goal (or ``approach``) in up to this
        many more :meth:`~planning.planners.base.Context.steer_to_goal` steps, see
        :func:`_connect`. 0 (RRT*'s and the paper's loop) disables.
    ``approach`` : (dim,) float, optional
        A configuration whose motion to the goal the caller has checked valid (a
        docking approach pose, :func:`planning.planners.improved_rrt_star.docking_approach`):
        the tree then stops within ``u`` of it instead of the goal, and the path ends
        ``... -> approach -> goal``. ``target``/``extend`` should aim at it too.
    """
    tree = Tree(ctx, ctx.start_x)
    goal = ctx.goal_x if approach is None else np.asarray(approach, dtype=float)
    u = ctx.goal_tolerance_mm(cfg.goal_tolerance_mm)
    leaf = -1
    status = Status.APPROXIMATE
    k = 0
    for k in range(1, cfg.attempt_max + 1):
        if (k & 15) == 0 and ctx.timed_out():
            status = Status.TIMEOUT
            break
        x_rand, is_goal = target(k)
        i_near = tree.nearest(x_rand)
        x_near = tree.pos[i_near]
        x_new = extend(x_near, x_rand, is_goal, k)
        if float(np.sum((x_new - x_near) ** 2)) < 1e-18:
            if feedback is not None:
                feedback(False)
            continue
        # a new node the validator's cheap screen proves invalid fails every motion
        # (the nearest's first): the iteration ends as the full check would end it
        if ctx.shared_end_invalid(x_new[None], x_new[None]):
            if feedback is not None:
                feedback(False)
            continue
        d = tree.distances(x_new)
        near = np.flatnonzero(d <= ctx.ball_radius(tree.n, cfg.rewire_radius_mm))
        if not np.any(near == i_near):
            near = np.append(near, i_near)
        best, best_cost, rew = _choose_parent_and_rewire(ctx, tree, near, i_near, d, x_new)
        if feedback is not None:
            feedback(best >= 0)
        if best < 0:
            continue
        new = tree.add(x_new, best, best_cost)
        for j in rew:
            tree.reparent(int(j), new, best_cost + float(d[j]))
        if is_goal and connect_steps > 0:
            new, x_new = _connect(ctx, tree, new, goal, cfg.step_mm, connect_steps)
        # stop within u of the goal; the final connection is part of the path
        gap = float(np.sqrt(np.sum((x_new - goal) ** 2)))
        if gap < u:
            if gap == 0.0:
                leaf = new
            elif ctx.motions_valid(x_new, goal)[0]:
                to_goal = float(ctx.metric(x_new, goal))
                leaf = tree.add(goal, new, float(tree.cost[new]) + to_goal)
            if leaf >= 0 and approach is not None:
                to_goal = float(ctx.metric(tree.pos[leaf], ctx.goal_x))
                leaf = tree.add(ctx.goal_x, leaf, float(tree.cost[leaf]) + to_goal)
            if leaf >= 0:
                status = Status.EXACT
                break
    return tree_result(ctx, name, seed, tree, leaf, status, k, cfg.attempt_max)


def _connect(
    ctx: Context, tree: Tree, node: int, goal: FloatArray, step_mm: float, steps: int
) -> tuple[int, FloatArray]:
    """Go on from ``node`` towards ``goal``: ``(last node added, its configuration)``.

    The chain of up to ``steps`` goal steps (``Context.steer_to_goal``, each at most
    ``step_mm``; it stops at the goal) is checked in one validator call, and its
    valid prefix (up to the first invalid motion) is added, each node the child of
    the one before at its cost along the chain. The chain's nodes get no
    choose-parent or rewiring of their own (later nodes may still rewire them), so
    the tree's costs stay exact; the raw path may be a little longer than RRT*
    would make it, which the post-processing takes out. Batching the chain keeps
    it at one validator call: a call costs 0.1-0.8 ms, each further motion in it
    some microseconds.
    """
    chain = [np.array(tree.pos[node], dtype=float)]
    for _ in range(steps):
        nxt = ctx.steer_to_goal(chain[-1], step_mm, goal)
        if float(np.sum((nxt - chain[-1]) ** 2)) < 1e-18:
            break
        chain.append(nxt)
    if len(chain) == 1:
        return node, chain[0]
    c = np.asarray(chain)
    ok = ctx.motions_valid(c[:-1], c[1:])
    m = len(ok) if bool(ok.all()) else int(np.argmin(ok))
    cost = float(tree.cost[node])
    for i in range(m):
        cost += float(ctx.metric(c[i], c[i + 1]))
        node = tree.add(c[i + 1], node, cost)
    return node, c[m]


def _choose_parent_and_rewire(
    ctx: Context,
    tree: Tree,
    near: np.ndarray,
    i_near: int,
    d: FloatArray,
    x_new: FloatArray,
) -> tuple[int, float, np.ndarray]:
    """Steps 4-6 for a new configuration ``x_new``: ``(parent, cost, rewired)``, with
    ``parent = -1`` when the nearest node's motion to it is invalid.

    ``near`` ``(K,)`` indexes the near nodes (``i_near`` among them), ``d`` ``(n,)`` the
    distances of all nodes to ``x_new``. The result is that of checking every near
    node's motion (the parent: the valid one of least ``cost + d``, the first in
    ``near``'s order among equals; rewired: the valid others that get cheaper through
    ``x_new``), but only the motions that can change it are checked, in one batch
    (a validator call costs far more than a further motion in it; motions are
    symmetric, so one check serves choose-parent and rewire alike): the nearest's
    (it must be valid), those of the nodes no more expensive through ``x_new`` than
    the nearest (all the parent can be), and those of the nodes that would get
    cheaper through ``x_new`` at the least of those costs (all that can be rewired:
    the parent's cost is no less).
    """
    via = tree.cost[near] + d[near]
    at = int(np.flatnonzero(near == i_near)[0])
    first = via <= via[at]
    first[at] = True
    low = float(via[first].min())
    first |= low + d[near] < tree.cost[near] - 1e-12
    ok = np.zeros(near.size, dtype=bool)
    ok[first] = ctx.motions_valid(tree.pos[near[first]], x_new)
    if not ok[at]:
        return -1, 0.0, near[:0]
    cand = np.flatnonzero(ok)
    pick = int(cand[int(np.argmin(via[cand]))])
    best, best_cost = int(near[pick]), float(via[pick])
    gain = best_cost + d[near] < tree.cost[near] - 1e-12
    gain[pick] = False
    ask = gain & ~first
    if ask.any():  # pragma: no cover - the batch holds every node that can gain
        ok[ask] = ctx.motions_valid(tree.pos[near[ask]], x_new)
    return best, best_cost, near[gain & ok]


def tree_result(
    ctx: Context,
    name: str,
    seed: int | None,
    tree: Tree,
    leaf: int,
    status: Status,
    iterations: int,
    attempt_max: int,
) -> PlanResult:
    """Result of a single-tree run: the path to ``leaf`` or to the node nearest the goal."""
    if leaf >= 0:
        reason = f"reached the goal after {iterations} iterations"
    else:
        gaps = np.linalg.norm(tree.pos[: tree.n] - ctx.goal_x, axis=1)
        leaf = int(np.argmin(gaps))
        what = "time limit" if status is Status.TIMEOUT else f"attempt_max = {attempt_max}"
        reason = (
            f"{what} reached after {iterations} iterations; the closest node is "
            f"{gaps[leaf]:.3f} mm from the goal"
        )
    return finish(
        ctx,
        name,
        seed,
        status,
        reason,
        ctx.summary(tree.path_to(leaf)),
        total_nodes=tree.n,
        iterations=iterations,
        edges_mm=tree.edges(),
    )


def rrt_star(
    ctx: Context, rng: np.random.Generator, cfg: RRTStarConfig, name: str, seed: int | None
) -> PlanResult:
    """Baseline RRT*: uniform sampling with goal bias, straight-line steering (goal steps
    in orientation "plan": :meth:`Context.steer_to_goal`)."""
    return grow_rrt_star(
        ctx,
        name,
        seed,
        cfg,
        uniform_target(ctx, rng, cfg.goal_bias),
        lambda x_near, x_rand, is_goal, k: (
            ctx.steer_to_goal(x_near, cfg.step_mm)
            if is_goal and ctx.planned
            else steer(x_near, x_rand, cfg.step_mm)
        ),
    )
