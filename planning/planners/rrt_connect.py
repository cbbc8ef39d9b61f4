"""RRT-Connect (Kuffner & LaValle): two trees, from the start and from the goal.

Each iteration extends one tree one step of at most ``step_mm`` towards a uniform
sample, then *connects* the other tree greedily towards the new node (steps of
``step_mm`` along the straight line, all checked in one batch, the valid prefix
kept), and swaps the roles. The path joins the two trees where they meet.
All in configurations (:mod:`planning.planners.base`): 3-D or 6-D by orientation.
"""

from __future__ import annotations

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
from planning.planners.rrt_star import steer
from planning.units import FloatArray


@dataclass(frozen=True)
class RRTConnectConfig:
    """RRT-Connect settings.

    Attributes
    ----------
    step_mm : float in (0, 100]
    attempt_max : int in [1, 10^6]
    common : CommonConfig
    """

    step_mm: float = 2.0
    attempt_max: int = 5000
    common: CommonConfig = field(default_factory=CommonConfig)

    def __post_init__(self) -> None:
        bounded("step_mm", self.step_mm, 0.0, 100.0, low_open=True)
        bounded("attempt_max", self.attempt_max, 1, 1_000_000)


def _connect(ctx: Context, tree: Tree, target: FloatArray, step_mm: float) -> tuple[int, bool]:
    """Grow ``tree`` straight towards ``target``; ``(last node, reached)``."""
    i = tree.nearest(target)
    start = tree.pos[i]
    d = float(np.linalg.norm(target - start))
    if d < 1e-12:
        return i, True
    k = int(np.ceil(d / step_mm))
    frac = np.arange(1, k + 1) / k
    pts = start + frac[:, None] * (target - start)
    pts[-1] = target
    prev = np.concatenate([start[None], pts[:-1]])
    ok = ctx.motions_valid(prev, pts)
    m = int(np.argmin(ok)) if not ok.all() else k
    last = i
    for s in range(m):
        last = tree.add(pts[s], last, 0.0)
    return last, m == k


def rrt_connect(
    ctx: Context, rng: np.random.Generator, cfg: RRTConnectConfig, name: str, seed: int | None
) -> PlanResult:
    """RRT-Connect."""
    ta = Tree(ctx, ctx.start_x)
    tb = Tree(ctx, ctx.goal_x)
    a_is_start = True
    status = Status.APPROXIMATE
    joint: tuple[int, int] | None = None
    k = 0
    for k in range(1, cfg.attempt_max + 1):
        if (k & 15) == 0 and ctx.timed_out():
            status = Status.TIMEOUT
            break
        x_rand = ctx.sample_uniform(rng, 1)[0]
        i = ta.nearest(x_rand)
        x_new = steer(ta.pos[i], x_rand, cfg.step_mm)
        if ctx.motions_valid(ta.pos[i], x_new)[0]:
            new = ta.add(x_new, i, 0.0)
            last, reached = _connect(ctx, tb, x_new, cfg.step_mm)
            if reached:
                joint = (new, last) if a_is_start else (last, new)
                status = Status.EXACT
                break
        ta, tb = tb, ta
        a_is_start = not a_is_start
    t_start, t_goal = (ta, tb) if a_is_start else (tb, ta)
    total = t_start.n + t_goal.n
    edges = np.concatenate([t_start.edges(), t_goal.edges()])
    if joint is not None:
        head = t_start.path_to(joint[0])
        tail = t_goal.path_to(joint[1])[::-1]
        pts = np.concatenate([head, tail[1:]])  # the meeting node once
        reason = f"trees met after {k} iterations"
    else:
        gaps = np.linalg.norm(t_start.pos[: t_start.n] - ctx.goal_x, axis=1)
        leaf = int(np.argmin(gaps))
        pts = t_start.path_to(leaf)
        what = "time limit" if status is Status.TIMEOUT else f"attempt_max = {cfg.attempt_max}"
        reason = f"{what} reached; the start tree is {gaps[leaf]:.3f} mm from the goal"
    return finish(
        ctx,
        name,
        seed,
        status,
        reason,
        ctx.summary(pts),
        total_nodes=total,
        iterations=k,
        edges_mm=edges,
    )
