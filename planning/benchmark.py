"""Repeated planner runs and the paper's Tables 1 and 2 (plus success rate and time).

``run_benchmark`` runs each planner ``repetitions`` times with seeds
``seed0, seed0 + 1, ...`` (in worker processes when ``workers > 1``) and reduces
the runs to one :class:`BenchRow` per planner. Figures over successful runs:

* Table 1: ``mean_path_length_mm`` -- the planner's own (raw) path, translational mm;
  ``mean_postprocessed_length_mm`` beside it when post-processing ran;
* Table 2: ``mean_path_nodes`` (raw path, start and goal included), ``mean_total_nodes``
  and ``node_utilization_pct = 100 * mean_path_nodes / mean_total_nodes`` (the
  paper's figures are this ratio of means: 9.15 / 549.26 = 1.66 %);
* ``success_rate`` (EXACT runs / runs, 0-1) and ``median_time_s`` over all runs
  (wall time of one run, post-processing included; ``median_plan_time_s`` without).
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, fields

import numpy as np

from planning.planners.base import PlanResult, Status
from planning.planners.postprocess import PostprocessConfig
from planning.planners.registry import PLANNER_NAMES, PLANNERS, plan
from planning.scene import PlanningProblem


@dataclass(frozen=True)
class RunRecord:
    """The figures of one run."""

    planner: str
    seed: int
    status: str
    path_length_mm: float
    postprocessed_length_mm: float
    rotation_deg: float
    path_nodes: int
    total_nodes: int
    time_s: float
    plan_time_s: float
    states_checked: int
    motions_checked: int

    @classmethod
    def of(cls, r: PlanResult, seed: int) -> RunRecord:
        raw = r.raw.path_length_mm if r.raw is not None else float("nan")
        return cls(
            planner=r.planner,
            seed=seed,
            status=r.status.value,
            path_length_mm=raw,
            postprocessed_length_mm=r.path_length_mm if r.postprocessed else float("nan"),
            rotation_deg=r.rotation_deg,
            path_nodes=r.path_nodes,
            total_nodes=r.total_nodes,
            time_s=r.time_s,
            plan_time_s=r.plan_time_s,
            states_checked=r.states_checked,
            motions_checked=r.motions_checked,
        )


@dataclass(frozen=True)
class BenchRow:
    """One planner's line of the tables (see the module docstring)."""

    planner: str
    label: str
    kind: str
    runs: int
    success_rate: float
    mean_path_length_mm: float
    mean_postprocessed_length_mm: float
    median_postprocessed_length_mm: float
    max_postprocessed_length_mm: float
    mean_rotation_deg: float
    mean_path_nodes: float
    mean_total_nodes: float
    node_utilization_pct: float
    median_time_s: float
    median_plan_time_s: float
    mean_states_checked: float
    mean_motions_checked: float


@dataclass(frozen=True)
class BenchReport:
    """Rows, the individual runs, and the wall time of the whole benchmark."""

    rows: list[BenchRow]
    records: list[RunRecord]
    wall_time_s: float
    repetitions: int
    seed0: int


def _mean(x: Sequence[float]) -> float:
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def summarize(planner: str, label: str, kind: str, records: Sequence[RunRecord]) -> BenchRow:
    """Reduce the runs of one planner to its row."""
    ok = [r for r in records if r.status == Status.EXACT.value]
    post = np.array([r.postprocessed_length_mm for r in ok], dtype=float)
    post = post[np.isfinite(post)]
    nodes = _mean([r.path_nodes for r in ok])
    total = _mean([r.total_nodes for r in ok])
    return BenchRow(
        planner=planner,
        label=label,
        kind=kind,
        runs=len(records),
        success_rate=len(ok) / len(records) if records else 0.0,
        mean_path_length_mm=_mean([r.path_length_mm for r in ok]),
        mean_postprocessed_length_mm=float(post.mean()) if post.size else float("nan"),
        median_postprocessed_length_mm=float(np.median(post)) if post.size else float("nan"),
        max_postprocessed_length_mm=float(post.max()) if post.size else float("nan"),
        mean_rotation_deg=_mean([r.rotation_deg for r in ok]),
        mean_path_nodes=nodes,
        mean_total_nodes=total,
        node_utilization_pct=100.0 * nodes / total if total and np.isfinite(total) else 0.0,
        median_time_s=float(np.median([r.time_s for r in records])) if records else float("nan"),
        median_plan_time_s=(
            float(np.median([r.plan_time_s for r in records])) if records else float("nan")
        ),
        mean_states_checked=_mean([r.states_checked for r in records]),
        mean_motions_checked=_mean([r.motions_checked for r in records]),
    )


def _one(
    problem: PlanningProblem,
    planner: str,
    seed: int,
    postprocessing: PostprocessConfig | None,
    ompl_budget_s: float,
) -> RunRecord:
    if planner.startswith("ompl-"):
        from planning.ompl_peers import plan_ompl

        r = plan_ompl(problem, planner.removeprefix("ompl-"), seed, ompl_budget_s, postprocessing)
    else:
        r = plan(problem, planner, seed, postprocessing=postprocessing)
    return RunRecord.of(r, seed)


def _chunk(
    problem: PlanningProblem,
    tasks: list[tuple[str, int]],
    postprocessing: PostprocessConfig | None,
    ompl_budget_s: float,
) -> list[RunRecord]:
    return [_one(problem, p, s, postprocessing, ompl_budget_s) for p, s in tasks]


Progress = Callable[[int, int, str], None]
"""``progress(done, total, planner)`` after each finished chunk of runs."""


def run_benchmark(
    problem: PlanningProblem,
    planners: Sequence[str] = PLANNER_NAMES,
    repetitions: int = 100,
    seed0: int = 0,
    postprocessing: PostprocessConfig | None = None,
    workers: int = 1,
    progress: Progress | None = None,
    ompl_peers: Sequence[str] = (),
    ompl_budget_s: float = 0.1,
    chunk: int = 10,
) -> BenchReport:
    """Run every planner ``repetitions`` times and build the table rows.

    Parameters
    ----------
    planners : names from :data:`~planning.planners.registry.PLANNER_NAMES`
    ompl_peers : names from :data:`~planning.ompl_peers.OMPL_PLANNERS` (needs ``ompl``)
    ompl_budget_s : float
        Wall-time budget of each OMPL peer run.
    workers : int
        Worker processes (1: in this process).
    """
    if repetitions < 1:
        raise ValueError(f"repetitions must be >= 1, got {repetitions}")
    names = list(planners) + [f"ompl-{p}" for p in ompl_peers]
    tasks = [(p, seed0 + k) for p in names for k in range(repetitions)]
    groups = [tasks[i : i + chunk] for i in range(0, len(tasks), chunk)]
    t0 = time.perf_counter()
    records: list[RunRecord] = []
    done = 0
    if workers <= 1:
        for g in groups:
            records.extend(_chunk(problem, g, postprocessing, ompl_budget_s))
            done += len(g)
            if progress is not None:
                progress(done, len(tasks), g[-1][0])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {
                pool.submit(_chunk, problem, g, postprocessing, ompl_budget_s): g for g in groups
            }
            for fut in as_completed(futures):
                records.extend(fut.result())
                done += len(futures[fut])
                if progress is not None:
                    progress(done, len(tasks), futures[fut][-1][0])
    wall = time.perf_counter() - t0
    rows = []
    for name in names:
        mine = sorted((r for r in records if r.planner == name), key=lambda r: r.seed)
        if name in PLANNERS:
            label, kind = PLANNERS[name].label, "hexaplan"
        else:
            label, kind = f"OMPL {name.removeprefix('ompl-')}", "ompl"
        rows.append(summarize(name, label, kind, mine))
    records.sort(key=lambda r: (names.index(r.planner), r.seed))
    return BenchReport(rows, records, wall, repetitions, seed0)


ROW_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(BenchRow))


def rows_csv(rows: Sequence[BenchRow]) -> str:
    """The rows as CSV text (header :data:`ROW_FIELDS`)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(ROW_FIELDS), lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow(asdict(row))
    return buf.getvalue()


def format_tables(report: BenchReport) -> str:
    """Tables 1 and 2 of the paper, plus success rate and median times, as text."""
    rows = report.rows
    lines = [
        f"Table 1. Path length ({report.repetitions} runs per planner, seeds "
        f"{report.seed0}..{report.seed0 + report.repetitions - 1}; means over successful runs)",
        f"{'planner':<26}{'mean raw mm':>12}{'mean post mm':>14}{'max post mm':>13}"
        f"{'rotation deg':>14}{'success':>9}{'median s':>10}{'plan s':>9}",
    ]
    for r in rows:
        lines.append(
            f"{r.label:<26}{r.mean_path_length_mm:>12.4f}{r.mean_postprocessed_length_mm:>14.4f}"
            f"{r.max_postprocessed_length_mm:>13.4f}{r.mean_rotation_deg:>14.3f}"
            f"{100 * r.success_rate:>8.0f}%{r.median_time_s:>10.4f}{r.median_plan_time_s:>9.4f}"
        )
    lines += [
        "",
        "Table 2. Path nodes (raw path, start and goal included)",
        f"{'planner':<26}{'path nodes':>12}{'total nodes':>13}{'utilization':>13}"
        f"{'states':>10}{'motions':>10}",
    ]
    for r in rows:
        lines.append(
            f"{r.label:<26}{r.mean_path_nodes:>12.2f}{r.mean_total_nodes:>13.2f}"
            f"{r.node_utilization_pct:>12.2f}%{r.mean_states_checked:>10.0f}"
            f"{r.mean_motions_checked:>10.0f}"
        )
    lines += ["", f"wall time {report.wall_time_s:.1f} s"]
    return "\n".join(lines)
