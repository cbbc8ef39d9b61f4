"""PRM (Kavraki et al.): a roadmap of valid samples joined by valid motions, then the
shortest roadmap path (Dijkstra).

Growth is in batches of ``batch_size`` uniform samples; each new vertex (start and
goal first) is joined to its ``neighbours`` nearest vertices within
``connection_radius_mm`` (pose metric) when the motion is valid. Growth stops as
soon as the start and the goal are in one connected component, as OMPL's PRM does
with a path-length objective and no cost threshold; the path is then the shortest
one in the roadmap. ``max_nodes`` vertices without a connection: APPROXIMATE.

Vertices are configurations (:mod:`planning.planners.base`). In orientation "plan"
the connection radius is ``Context.ball_radius(n, connection_radius_mm)`` (the
PRM* radius in ``d = 6`` dimensions, capped); in "interpolate" the constant.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from planning.planners.base import (
    CommonConfig,
    Context,
    PlanResult,
    Status,
    bounded,
    extract_path,
    finish,
)
from planning.units import FloatArray


@dataclass(frozen=True)
class PRMConfig:
    """PRM settings.

    Attributes
    ----------
    batch_size : int in [1, 10^4]
        Samples drawn per growth round.
    neighbours : int in [1, 100]
        Nearest vertices each new vertex tries to join.
    connection_radius_mm : float in (0, 500]
        Longest roadmap edge (pose metric).
    max_nodes : int in [2, 10^5]
    common : CommonConfig
    """

    batch_size: int = 50
    neighbours: int = 10
    connection_radius_mm: float = 25.0
    max_nodes: int = 5000
    common: CommonConfig = field(default_factory=CommonConfig)

    def __post_init__(self) -> None:
        bounded("batch_size", self.batch_size, 1, 10_000)
        bounded("neighbours", self.neighbours, 1, 100)
        bounded("connection_radius_mm", self.connection_radius_mm, 0.0, 500.0, low_open=True)
        bounded("max_nodes", self.max_nodes, 2, 100_000)


class Roadmap:
    """Vertices (configurations ``(n, dim)``) and weighted undirected edges, grown in
    batches."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.pos = np.stack([ctx.start_x, ctx.goal_x])
        self.ei = np.zeros(0, dtype=int)
        self.ej = np.zeros(0, dtype=int)
        self.w = np.zeros(0)

    @property
    def n(self) -> int:
        return int(self.pos.shape[0])

    def add_vertices(self, p: FloatArray) -> np.ndarray:
        first = self.n
        self.pos = np.concatenate([self.pos, p])
        return np.arange(first, self.n)

    def candidate_edges(
        self, new: np.ndarray, k: int, radius_mm: float
    ) -> tuple[np.ndarray, np.ndarray, FloatArray]:
        """Up to ``k`` nearest neighbours of each new vertex within the radius (deduplicated)."""
        d = self.ctx.metric(self.pos[new][:, None, :], self.pos[None])
        radius_mm = self.ctx.ball_radius(self.n, radius_mm)
        d[np.arange(new.size), new] = np.inf
        kk = min(k, self.n - 1)
        if kk <= 0:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
        nb = np.argpartition(d, kk - 1, axis=1)[:, :kk]
        dist = np.take_along_axis(d, nb, axis=1)
        rows = np.repeat(new, kk)
        cols = nb.reshape(-1)
        dist = dist.reshape(-1)
        keep = dist <= radius_mm
        a = np.minimum(rows[keep], cols[keep])
        b = np.maximum(rows[keep], cols[keep])
        dist = dist[keep]
        if a.size == 0:
            return a, b, dist
        key = a * (self.n + 1) + b
        existing = self.ei * (self.n + 1) + self.ej
        _, first = np.unique(key, return_index=True)
        fresh = first[~np.isin(key[first], existing)]
        return a[fresh], b[fresh], dist[fresh]

    def add_edges(self, a: np.ndarray, b: np.ndarray, w: FloatArray) -> None:
        self.ei = np.concatenate([self.ei, a])
        self.ej = np.concatenate([self.ej, b])
        self.w = np.concatenate([self.w, w])

    def shortest_path(self, alive_edges: np.ndarray | None = None) -> list[int] | None:
        """Vertex indices of the shortest start-goal path, or ``None`` if disconnected."""
        sel = slice(None) if alive_edges is None else alive_edges
        ei, ej, w = self.ei[sel], self.ej[sel], self.w[sel]
        if ei.size == 0:
            return None
        g = coo_matrix((np.maximum(w, 1e-12), (ei, ej)), shape=(self.n, self.n)).tocsr()
        dist, pred = dijkstra(g, directed=False, indices=0, return_predecessors=True)
        if not np.isfinite(dist[1]):
            return None
        return extract_path(np.where(pred < 0, -1, pred), 1)

    def edges_mm(self, alive_edges: np.ndarray | None = None) -> FloatArray:
        sel = slice(None) if alive_edges is None else alive_edges
        p = self.pos[:, :3]
        return np.stack([p[self.ei[sel]], p[self.ej[sel]]], axis=1).reshape(-1, 2, 3)


def prm(
    ctx: Context, rng: np.random.Generator, cfg: PRMConfig, name: str, seed: int | None
) -> PlanResult:
    """PRM: grow until start and goal connect, then the shortest roadmap path."""
    rm = Roadmap(ctx)
    new = np.array([0, 1])
    drawn = 0
    status = Status.APPROXIMATE
    path: list[int] | None = None
    while True:
        a, b, w = rm.candidate_edges(new, cfg.neighbours, cfg.connection_radius_mm)
        if a.size:
            ok = ctx.motions_valid(rm.pos[a], rm.pos[b])
            rm.add_edges(a[ok], b[ok], w[ok])
        path = rm.shortest_path()
        if path is not None:
            status = Status.EXACT
            break
        if rm.n >= cfg.max_nodes:
            break
        if ctx.timed_out():
            status = Status.TIMEOUT
            break
        samples = ctx.sample_uniform(rng, cfg.batch_size)
        drawn += cfg.batch_size
        samples = samples[ctx.states_valid(samples)][: cfg.max_nodes - rm.n]
        new = rm.add_vertices(samples)
    if path is None:
        reason = (
            "time limit" if status is Status.TIMEOUT else f"max_nodes = {cfg.max_nodes}"
        ) + f" reached with {rm.n} vertices; start and goal are not connected"
        pts = ctx.start_x[None]
    else:
        reason = f"start and goal connected with {rm.n} vertices"
        pts = rm.pos[path]
    return finish(
        ctx,
        name,
        seed,
        status,
        reason,
        ctx.summary(pts),
        total_nodes=rm.n,
        iterations=drawn,
        edges_mm=rm.edges_mm(),
    )
