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

The path-quality suite (``run_suite``, ``hexaplan bench --suite DIR``) runs the same
benchmark on several :class:`Scenario` s, each carrying an optimum (or a certified
bracket ``[lower_mm, upper_mm]``) computed independently of the planners
(``benchmarks/suite/``), in the scenario's orientation mode, and reduces each
planner's runs to a :class:`SuiteRow`: mean and max of length / optimum (the lower
bound for a bracket), post-processed and raw, success rate, median wall time, and
the count of paths shorter than the lower bound (which must be 0).
"""

from __future__ import annotations

import csv
import inspect
import io
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from planning.planners.base import PathSummary, PlanResult, Status
from planning.planners.postprocess import PostprocessConfig
from planning.planners.registry import PLANNER_NAMES, PLANNERS, plan
from planning.scene import PlanningProblem
from planning.units import FloatArray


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
    metric_length_mm: float = float("nan")
    postprocessed_metric_length_mm: float = float("nan")

    @classmethod
    def of(cls, r: PlanResult, seed: int) -> RunRecord:
        """The figures of ``r``; ``*metric_length_mm``: the length in the planner's
        configuration metric (:func:`configuration_length_mm`), NaN without
        configurations."""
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
            metric_length_mm=configuration_length_mm(r.raw),
            postprocessed_metric_length_mm=(
                configuration_length_mm(r.path) if r.postprocessed else float("nan")
            ),
        )


def chart_length_mm(
    path: PathSummary | None, start_rotation: FloatArray, weight_mm_per_rad: float
) -> float:
    """Length of a pose path in the chart ``x = [p, r rotvec(R_start^T R)]`` (the OMPL
    peers' 6-D space, whose motions are straight lines in it), from its poses; NaN
    without a path. The same figure as :func:`configuration_length_mm` for a path of
    the hexaplan planners in orientation "plan" with ``r`` their weight."""
    if path is None or path.nodes < 1:
        return float("nan")
    from scipy.spatial.transform import Rotation

    rel = np.einsum("ji,njk->nik", np.asarray(start_rotation, float), path.rotations)
    v = Rotation.from_matrix(rel).as_rotvec()
    x = np.concatenate([path.positions_mm, weight_mm_per_rad * v], axis=1)
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum()) if len(x) > 1 else 0.0


def configuration_length_mm(path: PathSummary | None) -> float:
    """Length of a path in the planner's configuration metric: the sum of the
    Euclidean lengths of its edges in ``x`` (:mod:`planning.planners.base`), which is
    ``sqrt(|dp|^2 + r^2 |dv|^2)`` per edge in orientation "plan" (the cost the
    planners minimise there); NaN when the path has no configurations."""
    if path is None or path.configurations is None:
        return float("nan")
    x = np.asarray(path.configurations, dtype=float)
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum()) if len(x) > 1 else 0.0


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


def planner_accepts_orientation() -> bool:
    """Whether :func:`planning.planners.registry.plan` takes an ``orientation`` argument."""
    return "orientation" in inspect.signature(plan).parameters


@dataclass(frozen=True)
class _Mode:
    """How the runs of one benchmark plan: orientation mode and the 6-D chart weight."""

    orientation: str | None = None
    rotation_weight_mm_per_rad: float | None = None


def _one(
    problem: PlanningProblem,
    planner: str,
    seed: int,
    postprocessing: PostprocessConfig | None,
    ompl_budget_s: float,
    mode: _Mode,
) -> RunRecord:
    if planner.startswith("ompl-"):
        from planning.ompl_peers import plan_ompl

        r = plan_ompl(
            problem,
            planner.removeprefix("ompl-"),
            seed,
            ompl_budget_s,
            postprocessing,
            orientation=mode.orientation or "interpolate",
            rotation_weight_mm_per_rad=mode.rotation_weight_mm_per_rad,
        )
        if mode.orientation == "plan":
            from planning.ompl_peers import default_rotation_weight_mm_per_rad

            w = mode.rotation_weight_mm_per_rad or default_rotation_weight_mm_per_rad(problem)
            rec = RunRecord.of(r, seed)
            post = chart_length_mm(r.path, problem.start.rotation, w)
            return replace(
                rec,
                metric_length_mm=chart_length_mm(r.raw, problem.start.rotation, w),
                postprocessed_metric_length_mm=post if r.postprocessed else float("nan"),
            )
    elif mode.orientation is None:
        r = plan(problem, planner, seed, postprocessing=postprocessing)
    else:
        extra: dict[str, Any] = {"orientation": mode.orientation}
        r = plan(problem, planner, seed, postprocessing=postprocessing, **extra)
    return RunRecord.of(r, seed)


def _chunk(
    problem: PlanningProblem,
    tasks: list[tuple[str, int]],
    postprocessing: PostprocessConfig | None,
    ompl_budget_s: float,
    mode: _Mode | None = None,
) -> list[RunRecord]:
    m = mode or _Mode()
    return [_one(problem, p, s, postprocessing, ompl_budget_s, m) for p, s in tasks]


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
    orientation: str | None = None,
    rotation_weight_mm_per_rad: float | None = None,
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
    orientation : {"interpolate", "plan"}, optional
        Passed to every planner (``None``: the planners' default, not passed; the OMPL
        peers then interpolate). Needs :func:`planner_accepts_orientation` for the
        hexaplan planners.
    rotation_weight_mm_per_rad : float, optional
        The OMPL peers' 6-D chart weight in ``plan`` mode (see :mod:`planning.ompl_peers`).
    """
    if repetitions < 1:
        raise ValueError(f"repetitions must be >= 1, got {repetitions}")
    mode = _Mode(orientation, rotation_weight_mm_per_rad)
    names = list(planners) + [f"ompl-{p}" for p in ompl_peers]
    tasks = [(p, seed0 + k) for p in names for k in range(repetitions)]
    groups = [tasks[i : i + chunk] for i in range(0, len(tasks), chunk)]
    t0 = time.perf_counter()
    records: list[RunRecord] = []
    done = 0
    if workers <= 1:
        for g in groups:
            records.extend(_chunk(problem, g, postprocessing, ompl_budget_s, mode))
            done += len(g)
            if progress is not None:
                progress(done, len(tasks), g[-1][0])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {
                pool.submit(_chunk, problem, g, postprocessing, ompl_budget_s, mode): g
                for g in groups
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


# ---------------------------------------------------------------------- the suite

BELOW_TOLERANCE_MM = 1e-9
"""A path shorter than a scenario's lower bound by more than this is flagged."""


@dataclass(frozen=True)
class Scenario:
    """One case of the path-quality suite, with its independently computed optimum.

    Attributes
    ----------
    name : str
    problem : PlanningProblem
    lower_mm, upper_mm : float
        Certified bracket of the optimal translational path length (the paper's
        metric); no valid path is shorter than ``lower_mm``.
    exact : bool
        ``lower_mm`` is the optimum itself (an infimum: ``upper_mm - lower_mm`` is the
        width of the witness that proves it).
    orientation : {"interpolate", "plan"}
        Orientation mode the scenario is planned in.
    rotation_weight_mm_per_rad : float, optional
        The OMPL peers' 6-D chart weight in ``plan`` mode.
    metric : {"translational", "configuration"}
        The length the bracket bounds and the ratios use: the reference point's
        translational length (the paper's metric), or the configuration metric the
        planners minimise in orientation "plan" (:func:`configuration_length_mm`).
    """

    name: str
    problem: PlanningProblem
    lower_mm: float
    upper_mm: float
    exact: bool
    orientation: str = "interpolate"
    rotation_weight_mm_per_rad: float | None = None
    metric: str = "translational"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lower_mm) and 0.0 < self.lower_mm <= self.upper_mm):
            raise ValueError(
                f"scenario {self.name!r}: bracket [{self.lower_mm}, {self.upper_mm}] mm "
                "must be finite with 0 < lower <= upper"
            )
        if self.orientation not in ("interpolate", "plan"):
            raise ValueError(
                f"scenario {self.name!r}: orientation {self.orientation!r} must be "
                "'interpolate' or 'plan'"
            )
        if self.metric not in ("translational", "configuration"):
            raise ValueError(
                f"scenario {self.name!r}: metric {self.metric!r} must be "
                "'translational' or 'configuration'"
            )

    @property
    def reference(self) -> str:
        """What the ratios divide by: ``"optimum"`` or ``"lower bound"``."""
        return "optimum" if self.exact else "lower bound"


@dataclass(frozen=True)
class SuiteRow:
    """One planner on one scenario: lengths as ratios to the scenario's reference.

    Ratios are over successful (EXACT) runs; ``*_ratio`` is the post-processed path
    (the planner's raw path when post-processing is off), ``*_raw_ratio`` the raw
    path. ``below_lower`` counts runs whose raw or post-processed path is shorter
    than the lower bound: a contradiction (a bug in the planner or the bound) that
    must never happen.
    """

    scenario: str
    planner: str
    label: str
    kind: str
    reference: str
    reference_mm: float
    upper_mm: float
    runs: int
    success_rate: float
    mean_ratio: float
    max_ratio: float
    mean_raw_ratio: float
    max_raw_ratio: float
    median_time_s: float
    below_lower: int
    note: str = ""
    metric: str = "translational"


@dataclass(frozen=True)
class SuiteReport:
    """Rows of every scenario, the runs (per scenario), skipped planners, wall time."""

    rows: list[SuiteRow]
    records: dict[str, list[RunRecord]]
    skipped: list[str]
    repetitions: int
    seed0: int
    wall_time_s: float


def _lengths(r: RunRecord, metric: str = "translational") -> tuple[float, float]:
    """``(raw, post-processed)`` length of a run in ``metric`` (see :class:`Scenario`)."""
    if metric == "configuration":
        return r.metric_length_mm, r.postprocessed_metric_length_mm
    return r.path_length_mm, r.postprocessed_length_mm


def _post_or_raw(r: RunRecord, metric: str = "translational") -> float:
    raw, post = _lengths(r, metric)
    return post if np.isfinite(post) else raw


def below_lower_bound(scenario: Scenario, record: RunRecord) -> bool:
    """Whether a successful run's raw or post-processed path undercuts the lower bound
    (in the scenario's metric)."""
    if record.status != Status.EXACT.value:
        return False
    lengths = list(_lengths(record, scenario.metric))
    return any(np.isfinite(x) and x < scenario.lower_mm - BELOW_TOLERANCE_MM for x in lengths)


def suite_row(scenario: Scenario, row: BenchRow, records: Sequence[RunRecord]) -> SuiteRow:
    """The suite figures of one planner's runs on ``scenario``."""
    ok = [r for r in records if r.status == Status.EXACT.value]
    ref = scenario.lower_mm
    post = np.array([_post_or_raw(r, scenario.metric) for r in ok], dtype=float) / ref
    raw = np.array([_lengths(r, scenario.metric)[0] for r in ok], dtype=float) / ref
    nan = float("nan")
    return SuiteRow(
        scenario=scenario.name,
        planner=row.planner,
        label=row.label,
        kind=row.kind,
        reference=scenario.reference,
        reference_mm=ref,
        upper_mm=scenario.upper_mm,
        runs=row.runs,
        success_rate=row.success_rate,
        mean_ratio=float(post.mean()) if post.size else nan,
        max_ratio=float(post.max()) if post.size else nan,
        mean_raw_ratio=float(raw.mean()) if raw.size else nan,
        max_raw_ratio=float(raw.max()) if raw.size else nan,
        median_time_s=row.median_time_s,
        below_lower=sum(below_lower_bound(scenario, r) for r in records),
        metric=scenario.metric,
    )


def run_suite(
    scenarios: Sequence[Scenario],
    planners: Sequence[str] = PLANNER_NAMES,
    repetitions: int = 100,
    seed0: int = 0,
    postprocessing: PostprocessConfig | None = None,
    workers: int = 1,
    progress: Callable[[str, int, int, str], None] | None = None,
    ompl_peers: Sequence[str] = (),
    ompl_budget_s: float = 0.1,
    chunk: int = 10,
) -> SuiteReport:
    """Run :func:`run_benchmark` on every scenario, in its orientation mode.

    The hexaplan planners get ``orientation=scenario.orientation`` when
    :func:`planner_accepts_orientation`; otherwise a ``plan`` scenario skips them
    (noted in ``skipped``) and an ``interpolate`` one runs them in their default (the
    paper's interpolated orientation). The OMPL peers always run in the scenario's
    mode. ``progress(scenario, done, total, planner)``.
    """
    accepts = planner_accepts_orientation()
    t0 = time.perf_counter()
    rows: list[SuiteRow] = []
    records: dict[str, list[RunRecord]] = {}
    skipped: list[str] = []
    for sc in scenarios:
        mine = list(planners)
        orientation: str | None = sc.orientation if accepts else None
        if sc.orientation == "plan" and not accepts and mine:
            skipped.append(
                f"{sc.name}: hexaplan planners skipped (plan() takes no orientation "
                "argument yet; orientation='plan' needed)"
            )
            mine = []
        if sc.orientation == "plan" and ompl_peers:
            orientation = "plan"
        if not mine and not ompl_peers:
            records[sc.name] = []
            continue

        def report_progress(done: int, total: int, name: str, sc: Scenario = sc) -> None:
            if progress is not None:
                progress(sc.name, done, total, name)

        rep = run_benchmark(
            sc.problem,
            mine,
            repetitions=repetitions,
            seed0=seed0,
            postprocessing=postprocessing,
            workers=workers,
            progress=report_progress,
            ompl_peers=ompl_peers,
            ompl_budget_s=ompl_budget_s,
            chunk=chunk,
            orientation=orientation,
            rotation_weight_mm_per_rad=sc.rotation_weight_mm_per_rad,
        )
        records[sc.name] = rep.records
        for row in rep.rows:
            rows.append(suite_row(sc, row, [r for r in rep.records if r.planner == row.planner]))
    return SuiteReport(rows, records, skipped, repetitions, seed0, time.perf_counter() - t0)


SUITE_ROW_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(SuiteRow))


def suite_rows_csv(rows: Sequence[SuiteRow]) -> str:
    """The suite rows as CSV text (header :data:`SUITE_ROW_FIELDS`)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(SUITE_ROW_FIELDS), lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow(asdict(row))
    return buf.getvalue()


TARGET_PLANNER = "improved-rrt-star"
TARGET_MEAN_RATIO = 1.005
TARGET_MAX_RATIO = 1.02
TARGET_PEER = "ompl-InformedRRTstar"


def target_lines(report: SuiteReport) -> list[str]:
    """Issue 7's targets for improved RRT* per scenario: mean <= 1.005, max <= 1.02 x the
    optimum, 100 % success, median time <= OMPL InformedRRT*'s in the same run."""
    out = []
    for name in report.records:
        rows = {r.planner: r for r in report.rows if r.scenario == name}
        me = rows.get(TARGET_PLANNER)
        if me is None:
            out.append(f"{name:<18} improved RRT* not run")
            continue
        peer = rows.get(TARGET_PEER)
        checks = [
            ("mean", me.mean_ratio <= TARGET_MEAN_RATIO, f"{me.mean_ratio:.4f}"),
            ("max", me.max_ratio <= TARGET_MAX_RATIO, f"{me.max_ratio:.4f}"),
            ("success", me.success_rate == 1.0, f"{100 * me.success_rate:.0f}%"),
        ]
        if peer is not None:
            checks.append(
                (
                    "time",
                    me.median_time_s <= peer.median_time_s,
                    f"{me.median_time_s:.3f}s vs {peer.median_time_s:.3f}s",
                )
            )
        text = "  ".join(f"{k} {v} {'ok' if good else 'MISS'}" for k, good, v in checks)
        vs = "" if me.reference == "optimum" else " (vs lower bound)"
        out.append(f"{name:<18} {text}{vs}")
    return out


def format_suite(report: SuiteReport) -> str:
    """Per scenario and planner: success, mean/max length ratios, median time, flags."""
    lines = [
        f"Path quality suite ({report.repetitions} runs per planner, seeds "
        f"{report.seed0}..{report.seed0 + report.repetitions - 1}); ratio = translational "
        "length (configuration length where a scenario says so) / optimum (or / lower bound "
        "of a bracket), over successful runs",
    ]
    head = (
        f"{'planner':<24}{'success':>8}{'mean':>9}{'max':>9}{'mean raw':>10}{'max raw':>9}"
        f"{'median s':>10}  flag"
    )
    for name in report.records:
        rows = [r for r in report.rows if r.scenario == name]
        if not rows:
            continue
        r0 = rows[0]
        if r0.reference == "optimum":
            ref = f"optimum {r0.reference_mm:.5f} mm"
        else:
            ref = f"bracket [{r0.reference_mm:.4f}, {r0.upper_mm:.4f}] mm"
        if r0.metric == "configuration":
            ref += " (configuration metric sqrt(|dp|^2 + r^2 |dv|^2))"
        lines += ["", f"{name}: {ref}", head]
        for r in rows:
            flag = f"BELOW LOWER BOUND x{r.below_lower}" if r.below_lower else ""
            lines.append(
                f"{r.label:<24}{100 * r.success_rate:>7.0f}%{r.mean_ratio:>9.4f}"
                f"{r.max_ratio:>9.4f}{r.mean_raw_ratio:>10.4f}{r.max_raw_ratio:>9.4f}"
                f"{r.median_time_s:>10.4f}  {flag}"
            )
    lines += ["", "Targets (issue 7, improved RRT* post-processed):", *target_lines(report)]
    if report.skipped:
        lines += ["", *(f"note: {s}" for s in report.skipped)]
    below = sum(r.below_lower for r in report.rows)
    lines += [
        "",
        f"paths below a lower bound: {below}" + ("  <-- MUST NEVER HAPPEN" if below else ""),
        f"wall time {report.wall_time_s:.1f} s",
    ]
    return "\n".join(lines)
