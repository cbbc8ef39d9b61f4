"""LazyPRM (Bohlin & Kavraki): a roadmap whose vertices and edges are checked only
when they lie on a candidate shortest path.

Loop: find the shortest start-goal path in the roadmap (Dijkstra over edges not yet
known to be invalid); check its unchecked vertices, remove the invalid ones; then its
unchecked edges, remove the invalid ones; when everything on it is valid, that is
the path. When start and goal are disconnected, ``batch_size`` more (unchecked)
samples are added and joined to their ``neighbours`` nearest vertices.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planning.planners.base import CommonConfig, Context, PlanResult, Status, bounded, finish
from planning.planners.prm import Roadmap


@dataclass(frozen=True)
class LazyPRMConfig:
    """LazyPRM settings (as :class:`~planning.planners.prm.PRMConfig`)."""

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


def lazy_prm(
    ctx: Context, rng: np.random.Generator, cfg: LazyPRMConfig, name: str, seed: int | None
) -> PlanResult:
    """LazyPRM: lazy validation along candidate shortest paths."""
    rm = Roadmap(ctx)
    vstate = np.array([1, 1], dtype=int)  # 1 valid (start, goal checked), 0 unknown, -1 invalid
    estate = np.zeros(0, dtype=int)  # 1 valid, 0 unknown, -1 invalid
    new = np.array([0, 1])
    drawn = 0
    status = Status.APPROXIMATE
    path: list[int] | None = None
    iterations = 0
    while True:
        iterations += 1
        if new.size:
            a, b, w = rm.candidate_edges(new, cfg.neighbours, cfg.connection_radius_mm)
            rm.add_edges(a, b, w)
            estate = np.concatenate([estate, np.zeros(a.size, dtype=int)])
            new = np.zeros(0, dtype=int)
        alive = (estate >= 0) & (vstate[rm.ei] >= 0) & (vstate[rm.ej] >= 0)
        cand = rm.shortest_path(alive)
        if cand is None:
            if rm.n >= cfg.max_nodes:
                break
            if ctx.timed_out():
                status = Status.TIMEOUT
                break
            samples = ctx.sample_uniform(rng, min(cfg.batch_size, cfg.max_nodes - rm.n))
            drawn += samples.shape[0]
            new = rm.add_vertices(samples)
            vstate = np.concatenate([vstate, np.zeros(new.size, dtype=int)])
            continue
        verts = np.asarray(cand, dtype=int)
        unknown_v = verts[vstate[verts] == 0]
        if unknown_v.size:
            ok = ctx.states_valid(rm.pos[unknown_v])
            vstate[unknown_v] = np.where(ok, 1, -1)
            if not ok.all():
                continue
        # edges of the path, located in the edge list
        a = np.minimum(verts[:-1], verts[1:])
        b = np.maximum(verts[:-1], verts[1:])
        key = rm.ei * (rm.n + 1) + rm.ej
        want = a * (rm.n + 1) + b
        order = np.argsort(key)
        pos = np.searchsorted(key[order], want)
        eidx = order[pos]
        unknown_e = eidx[estate[eidx] == 0]
        if unknown_e.size:
            ok = ctx.motions_valid(rm.pos[rm.ei[unknown_e]], rm.pos[rm.ej[unknown_e]])
            estate[unknown_e] = np.where(ok, 1, -1)
            if not ok.all():
                continue
        path = cand
        status = Status.EXACT
        break
    alive = (estate >= 0) & (vstate[rm.ei] >= 0) & (vstate[rm.ej] >= 0)
    if path is None:
        what = "time limit" if status is Status.TIMEOUT else f"max_nodes = {cfg.max_nodes}"
        reason = f"{what} reached with {rm.n} vertices; no valid start-goal path"
        pts = ctx.start_x[None]
    else:
        reason = f"valid shortest roadmap path after {iterations} lazy rounds"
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
        edges_mm=rm.edges_mm(alive),
    )
