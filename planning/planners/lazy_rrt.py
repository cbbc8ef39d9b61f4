"""LazyRRT (as OMPL's): an RRT grown without any validity checks; when it reaches the
goal, the path is checked from the root, and the subtree below the first invalid
node or motion is removed; growth then goes on.

Targets are the goal with probability ``goal_bias``, else uniform samples; steps
are at most ``step_mm``; the goal counts as reached within ``u`` (goal tolerance),
and the final motion to the goal is checked like every other edge. All in
configurations (:mod:`planning.planners.base`): 3-D or 6-D by orientation.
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
    extract_path,
    finish,
    tree_edges,
)
from planning.planners.rrt_star import steer
from planning.units import FloatArray


@dataclass(frozen=True)
class LazyRRTConfig:
    """LazyRRT settings.

    Attributes
    ----------
    step_mm : float in (0, 100]
    goal_bias : float in [0, 1)
    attempt_max : int in [1, 10^6]
    goal_tolerance_mm : float or None
        ``None``: the scene's.
    common : CommonConfig
    """

    step_mm: float = 2.0
    goal_bias: float = 0.05
    attempt_max: int = 5000
    goal_tolerance_mm: float | None = None
    common: CommonConfig = field(default_factory=CommonConfig)

    def __post_init__(self) -> None:
        bounded("step_mm", self.step_mm, 0.0, 100.0, low_open=True)
        bounded("goal_bias", self.goal_bias, 0.0, 0.999)
        bounded("attempt_max", self.attempt_max, 1, 1_000_000)
        if self.goal_tolerance_mm is not None:
            bounded("goal_tolerance_mm", self.goal_tolerance_mm, 0.0, 50.0, low_open=True)


class _LazyTree(Tree):
    """A tree with removable subtrees and a per-node "edge checked" flag."""

    def __init__(self, ctx: Context, root: FloatArray) -> None:
        self.alive = np.ones(1024, dtype=bool)
        self.checked = np.zeros(1024, dtype=bool)
        super().__init__(ctx, root)
        self.checked[0] = True

    def add(self, x: FloatArray, parent: int, cost: float) -> int:
        i = super().add(x, parent, cost)
        if i >= self.alive.shape[0]:
            self.alive = np.concatenate([self.alive, np.ones(self.alive.shape[0], bool)])
            self.checked = np.concatenate([self.checked, np.zeros(self.checked.shape[0], bool)])
        self.alive[i] = True
        self.checked[i] = False
        return i

    def distances(self, x: FloatArray) -> FloatArray:
        d = super().distances(x)
        return np.asarray(np.where(self.alive[: self.n], d, np.inf), dtype=float)

    def remove_subtree(self, i: int) -> None:
        parent = int(self.parent[i])
        if parent >= 0 and i in self.children[parent]:
            self.children[parent].remove(i)
        stack = [i]
        while stack:
            j = stack.pop()
            self.alive[j] = False
            stack.extend(self.children[j])
            self.children[j] = []


def lazy_rrt(
    ctx: Context, rng: np.random.Generator, cfg: LazyRRTConfig, name: str, seed: int | None
) -> PlanResult:
    """LazyRRT."""
    tree = _LazyTree(ctx, ctx.start_x)
    goal = ctx.goal_x
    u = ctx.goal_tolerance_mm(cfg.goal_tolerance_mm)
    status = Status.APPROXIMATE
    leaf = -1
    k = 0
    for k in range(1, cfg.attempt_max + 1):
        if (k & 15) == 0 and ctx.timed_out():
            status = Status.TIMEOUT
            break
        to_goal = rng.random() < cfg.goal_bias
        x_rand = goal if to_goal else ctx.sample_uniform(rng, 1)[0]
        i = tree.nearest(x_rand)
        if to_goal and ctx.planned:  # 6-DOF goal step: rotation first
            x_new = ctx.steer_to_goal(tree.pos[i], cfg.step_mm)
        else:
            x_new = steer(tree.pos[i], x_rand, cfg.step_mm)
        if float(np.sum((x_new - tree.pos[i]) ** 2)) < 1e-18:
            continue
        new = tree.add(x_new, i, 0.0)
        gap = float(np.linalg.norm(x_new - goal))
        if gap >= u:
            continue
        end = new if gap == 0.0 else tree.add(goal, new, 0.0)
        chain = np.asarray(extract_path(tree.parent, end), dtype=int)
        todo = chain[1:][~tree.checked[chain[1:]]]
        par = tree.parent[todo]
        ok = ctx.motions_valid(tree.pos[par], tree.pos[todo])
        tree.checked[todo[ok]] = True
        if ok.all():
            leaf = end
            status = Status.EXACT
            break
        # remove below the first invalid motion along the chain
        tree.remove_subtree(int(todo[int(np.argmin(ok))]))
    alive = np.flatnonzero(tree.alive[: tree.n])
    if leaf >= 0:
        pts = tree.path_to(leaf)
        reason = f"reached the goal after {k} iterations; the path was checked lazily"
    else:
        # closest node reachable through checked motions only
        ok_nodes = [j for j in alive if _checked_chain(tree, int(j))]
        gaps = np.linalg.norm(tree.pos[ok_nodes] - goal, axis=1)
        best = int(ok_nodes[int(np.argmin(gaps))])
        pts = tree.path_to(best)
        what = "time limit" if status is Status.TIMEOUT else f"attempt_max = {cfg.attempt_max}"
        reason = f"{what} reached; the closest checked node is {float(np.min(gaps)):.3f} mm away"
    parent = np.where(tree.alive[: tree.n], tree.parent[: tree.n], -1)
    return finish(
        ctx,
        name,
        seed,
        status,
        reason,
        ctx.summary(pts),
        total_nodes=tree.n,
        iterations=k,
        edges_mm=tree_edges(tree.pos, parent, tree.n),
    )


def _checked_chain(tree: _LazyTree, j: int) -> bool:
    while j > 0:
        if not tree.checked[j]:
            return False
        j = int(tree.parent[j])
    return True
