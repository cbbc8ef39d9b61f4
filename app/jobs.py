"""Job execution: one :func:`run_plan` for the local process pool and the PostgreSQL queue.

A job carries its id only; everything else (case version, options, seed) is in
its database row. :func:`run_plan` claims the row (``queued -> running``, guarded,
so a job runs at most once), computes, and stores the result in the same
transaction that marks it done. ``should_stop()`` and ``progress(fraction)`` are
the plug-in points the pipeline takes (passed on when it accepts them).

Dispatchers:

- :class:`LocalPool` (embedded default, SQLite): a ``ProcessPoolExecutor``; the
  planning never runs on the event loop.
- :class:`QueueDispatcher` (PostgreSQL): procrastinate defers ``hexaplan.run_job``;
  ``hexaplan worker`` processes (any number, any machine) run it.
"""

from __future__ import annotations

import functools
import inspect
import logging
import multiprocessing
import os
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from sqlalchemy import Engine, select
from sqlalchemy.orm import Session, sessionmaker

from app import repositories as repo
from app.db import make_engine, session_factory
from app.models import Job

log = logging.getLogger("hexaplan.jobs")

ShouldStop = Callable[[], bool]
Progress = Callable[[float], None]
QUEUE_NAME = "hexaplan"
TASK_NAME = "hexaplan.run_job"


@functools.cache
def software_version() -> str:
    try:
        return metadata.version("hexaplan")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


class JobTimeout(Exception):
    """The job ran past the planning time budget."""


# --- the computation -----------------------------------------------------------------------


def _with_hooks(fn: Callable[..., Any], should_stop: ShouldStop, progress: Progress) -> Any:
    """``fn`` with ``should_stop=`` / ``progress=`` bound when it accepts them."""
    params = inspect.signature(fn).parameters
    kwargs: dict[str, Any] = {}
    if "should_stop" in params:
        kwargs["should_stop"] = should_stop
    if "progress" in params:
        kwargs["progress"] = progress
    return lambda *a: fn(*a, **kwargs)


def _case(case_data: dict[str, Any], meshes: MeshBlobs | None) -> Any:
    """A stored case validated, its meshes (bytes from the database) loaded."""
    from app.schemas.case import validate_case
    from app.services.meshes import blobs_source

    source = None if meshes is None else blobs_source(meshes)
    return validate_case(case_data, reachability=False, meshes=source)


def _problem(case_data: dict[str, Any], meshes: MeshBlobs | None) -> Any:
    """The planning problem of a stored case, its meshes loaded."""
    from app.services.cases import problem_from_case

    return problem_from_case(_case(case_data, meshes))


MeshBlobs = dict[str, tuple[bytes, str, str]]
"""``{mesh_id: (bytes, format, name)}`` of the meshes a case refers to."""


def compute_plan(
    case_data: dict[str, Any],
    options: dict[str, Any],
    should_stop: ShouldStop,
    progress: Progress,
    meshes: MeshBlobs | None = None,
) -> tuple[dict[str, Any], bool]:
    """The plan JSON (keys of ``hexaplan plan --json``) and whether it is usable."""
    from app.schemas.options import PlanOptions
    from app.services.cases import problem_from_case
    from app.services.planning import plan_with_options

    case = _case(case_data, meshes)
    run = _with_hooks(plan_with_options, should_stop, progress)
    outcome = run(problem_from_case(case), PlanOptions.model_validate(options), case)
    return outcome.data, bool(outcome.ok)


MOTION_KEYS = ("smoothed", "trajectory", "certificate", "schedule", "clearance_buffer_mm")


def compute_smoothing(
    case_data: dict[str, Any],
    parent: dict[str, Any],
    options: dict[str, Any],
    meshes: MeshBlobs | None = None,
) -> tuple[dict[str, Any], bool]:
    """Re-smooth and re-time a finished plan's waypoints (no re-planning)."""
    from app.schemas.options import PlanOptions
    from app.services.cases import problem_from_case
    from app.services.motion import motion_json, motion_ok
    from app.services.planning import failed_motion_json
    from planning.pipeline import Verdict
    from planning.pose import matrix_from_euler_deg

    case = _case(case_data, meshes)
    problem = problem_from_case(case)
    motion = PlanOptions.model_validate({**options, "smooth": True}).motion_options()
    assert motion is not None
    data = {k: v for k, v in parent.items() if k not in MOTION_KEYS}
    wp = parent["waypoints"]
    if parent["status"] != "exact" or len(wp["position_mm"]) < 2:
        m = failed_motion_json(f"the plan has no exact path to smooth ({parent['status']})")
    else:
        rotations = matrix_from_euler_deg(np.asarray(wp["euler_deg"], float))
        m = motion_json(problem, np.asarray(wp["position_mm"], float), rotations, motion)
    data.update(m)
    data["clearance_buffer_mm"] = motion.buffer_mm
    from app.services.clinical import clinical_blocks

    data.update(clinical_blocks(case, data))  # the track follows the new motion
    # the verdict is this motion's own (the parent's said "certified" for a re-smoothing
    # that failed, and the page showed it); the parent's attempts planned the waypoints
    ok = motion_ok(m)
    failed = list(dict.fromkeys(m["certificate"].get("failed") or []))
    sched = m.get("schedule")
    if sched is not None and not sched.get("usable") and "schedule" not in failed:
        failed.append("schedule")
    data["verdict"] = (Verdict.CERTIFIED if ok else Verdict.NOT_CERTIFIED).value
    data["verdict_reason"] = (
        f"certified (re-smoothed the waypoints of plan seed {parent.get('seed')})"
        if ok
        else "motion refused: " + ", ".join(failed)
    )
    data["attempts"] = []
    return data, ok


def compute_benchmark(
    case_data: dict[str, Any],
    options: dict[str, Any],
    progress: Progress,
    meshes: MeshBlobs | None = None,
) -> tuple[dict[str, Any], bool]:
    from dataclasses import asdict

    from planning.benchmark import rows_csv, run_benchmark
    from planning.planners import PostprocessConfig

    problem = _problem(case_data, meshes)
    report = run_benchmark(
        problem,
        options["planners"],
        repetitions=options["repetitions"],
        seed0=options["seed0"],
        postprocessing=PostprocessConfig(enabled=not options["raw"]),
        workers=1,
        progress=lambda done, total, _p: progress(done / total),
    )
    out = {
        "repetitions": report.repetitions,
        "seed0": report.seed0,
        "wall_time_s": round(report.wall_time_s, 3),
        "postprocessed": not options["raw"],
        "rows": [finite_json(asdict(r)) for r in report.rows],
        "runs": [finite_json(asdict(r)) for r in report.records],
        "csv": rows_csv(report.rows),
    }
    return out, True


def finite_json(x: Any) -> Any:
    """``x`` with every non-finite float replaced by ``None`` (strict JSON)."""
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: finite_json(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite_json(v) for v in x]
    return x


# --- one job, start to end ------------------------------------------------------------------


def run_plan(
    plan_id: str,
    should_stop: ShouldStop,
    progress: Progress,
    *,
    sessions: sessionmaker[Session],
    time_budget_s: float | None = None,
    past_deadline: ShouldStop | None = None,
) -> str:
    """Claim, run and store one job (plan, smoothing or benchmark); its final state.

    ``past_deadline()`` says the time budget is spent: a pipeline that then stopped
    itself (verdict ``stopped``) fails the job, retryable, as the budget's alarm does;
    stopped otherwise (an abort), the job is done and its answer says it stopped.

    Returns ``"skipped"`` when the job was not ``queued`` (done elsewhere, or gone):
    that is what makes a job run exactly once among several workers.
    """
    with sessions.begin() as s:
        if not repo.claim_job(s, job_id=plan_id):
            return "skipped"
        job = repo.get_job(s, job_id=plan_id, kinds=("plan", "smoothing", "benchmark"))
        assert job is not None
        version = repo.get_version_by_pk(s, version_id=job.case_version_id)
        assert version is not None
        kind, options, case_data = job.kind, dict(job.options), dict(version.data)
        from app.services.meshes import load_blobs

        meshes = load_blobs(s, case_data)
        parent = None
        if job.parent_id is not None:
            p = repo.get_job(s, job_id=job.parent_id, kinds=("plan", "smoothing"))
            parent = None if p is None else p.result
    log.info("job %s (%s) started", plan_id, kind)
    try:
        with time_limit(time_budget_s):
            if kind == "plan":
                result, ok = compute_plan(case_data, options, should_stop, progress, meshes)
            elif kind == "smoothing":
                if parent is None:
                    raise RuntimeError("the plan this smoothing derives from has no result")
                result, ok = compute_smoothing(case_data, parent, options, meshes)
            else:
                result, ok = compute_benchmark(case_data, options, progress, meshes)
            if result.get("verdict") == "stopped" and past_deadline is not None and past_deadline():
                # the pipeline stopped itself at the deadline (a motion was being made):
                # the job fails and can be retried, as when the alarm ends it (it was
                # stored "done" with verdict "stopped", and a retry was refused)
                budget = "" if time_budget_s is None else f" of {time_budget_s:g} s"
                raise JobTimeout(
                    f"the job exceeded the planning time budget{budget}: "
                    f"{result.get('verdict_reason')}"
                )
    except JobTimeout as err:
        with sessions.begin() as s:
            repo.fail_job(s, job_id=plan_id, error=str(err))
        log.warning("job %s failed: %s", plan_id, err)
        return "failed"
    except Exception as err:
        with sessions.begin() as s:
            repo.fail_job(s, job_id=plan_id, error=f"internal error: {type(err).__name__}: {err}")
        log.exception("job %s failed", plan_id)
        return "failed"
    with sessions.begin() as s:
        repo.finish_job(
            s, job_id=plan_id, result=result, certificate=result.get("certificate"), ok=ok
        )
    log.info("job %s done (ok=%s)", plan_id, ok)
    return "done"


class _Throttled:
    """``progress(fraction)`` writing to the job row: in [0, 1], non-decreasing, throttled.

    A value is written when it is new (above the last one written) and either
    ``every_s`` seconds have passed or it moved by at least ``step``: a throttle
    by time alone drops a stage report that follows another within ``every_s``,
    leaving the job at the earlier figure for the whole next stage. 1.0 is left
    to :func:`repositories.finish_job` (written with the result, never before).
    """

    def __init__(
        self,
        sessions: sessionmaker[Session],
        job_id: str,
        every_s: float = 0.5,
        step: float = 0.02,
    ):
        self.sessions, self.job_id, self.every_s, self.step = sessions, job_id, every_s, step
        self.last_t, self.written = -float("inf"), 0.0

    def __call__(self, fraction: float) -> None:
        f = float(fraction)
        if not np.isfinite(f):
            return
        f = min(max(f, 0.0), 0.99)  # done (1.0) only with the stored result
        if f <= self.written:
            return
        t = time.monotonic()
        if t - self.last_t < self.every_s and f - self.written < self.step:
            return
        self.last_t, self.written = t, f
        with self.sessions.begin() as s:
            repo.set_progress(s, job_id=self.job_id, progress=f)


_ENGINES: dict[str, Engine] = {}


def _sessions_for(url: str) -> sessionmaker[Session]:
    if url not in _ENGINES:
        _ENGINES[url] = make_engine(url)
    return session_factory(_ENGINES[url])


def execute(
    database_url: str,
    job_id: str,
    time_budget_s: float,
    should_abort: ShouldStop | None = None,
) -> str:
    """Entry point in a worker process (pool or procrastinate): run one job within its budget."""
    sessions = _sessions_for(database_url)
    deadline = time.monotonic() + time_budget_s

    def should_stop() -> bool:
        return time.monotonic() > deadline or (should_abort is not None and should_abort())

    return run_plan(
        job_id,
        should_stop,
        _Throttled(sessions, job_id),
        sessions=sessions,
        time_budget_s=time_budget_s,
        past_deadline=lambda: time.monotonic() > deadline,
    )


@contextmanager
def time_limit(budget_s: float | None) -> Iterator[None]:
    """Raise :class:`JobTimeout` in the block after ``budget_s`` (main thread only).

    Elsewhere (procrastinate runs sync tasks in threads) the budget is enforced
    through ``should_stop`` once the pipeline takes it.
    """
    if budget_s is None or threading.current_thread() is not threading.main_thread():
        yield
        return

    def _alarm(_signum: int, _frame: Any) -> None:
        raise JobTimeout(f"the job exceeded the planning time budget of {budget_s:g} s")

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, budget_s)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


# --- dispatchers -----------------------------------------------------------------------------


class Dispatcher(Protocol):
    """Where the API hands a job id for execution."""

    async def submit(self, job_id: str) -> None: ...

    def close(self) -> None: ...


def _pool_initializer() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server handles Ctrl-C, not the workers
    os.nice(10)  # planning yields the CPU to the API process: /health stays fast under load
    try:  # Linux: a worker dies with its parent instead of planning on as an orphan
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


class LocalPool:
    """Embedded default: jobs in a local process pool (planning never on the event loop)."""

    def __init__(self, database_url: str, workers: int, time_budget_s: float) -> None:
        self.database_url, self.time_budget_s, self.workers = database_url, time_budget_s, workers
        self.pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("forkserver"),
            initializer=_pool_initializer,
        )

    async def submit(self, job_id: str) -> None:
        self.submit_sync(job_id)

    def submit_sync(self, job_id: str) -> None:
        try:
            fut = self.pool.submit(execute, self.database_url, job_id, self.time_budget_s)
        except BrokenProcessPool:  # a worker was killed (e.g. out of memory): start afresh
            log.warning("the job pool was broken by a dead worker; starting a new pool")
            self.pool = self._new_pool()
            fut = self.pool.submit(execute, self.database_url, job_id, self.time_budget_s)
        fut.add_done_callback(lambda f: self._done(job_id, f))

    def _done(self, job_id: str, fut: Future[str]) -> None:
        if fut.cancelled():
            return
        err = fut.exception()
        if err is not None:  # the worker process died (killed, out of memory...)
            log.error("job %s: worker process failed: %s", job_id, type(err).__name__)
            sessions = _sessions_for(self.database_url)
            with sessions.begin() as s:
                repo.fail_job(
                    s, job_id=job_id, error=f"the worker process died ({type(err).__name__})"
                )

    def close(self) -> None:
        """Stop now: drop queued work, end running workers (their jobs fail, retryable)."""
        processes = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)


def libpq_dsn(url: str) -> str:
    """A SQLAlchemy PostgreSQL URL as a libpq connection string."""
    from sqlalchemy.engine import make_url

    u = make_url(url).set(drivername="postgresql")
    return u.render_as_string(hide_password=False)


def procrastinate_app(database_url: str, time_budget_s: float) -> Any:
    """The procrastinate app with the one task, ``hexaplan.run_job(job_id)``."""
    import procrastinate

    papp = procrastinate.App(
        connector=procrastinate.PsycopgConnector(conninfo=libpq_dsn(database_url))
    )

    @papp.task(name=TASK_NAME, queue=QUEUE_NAME, pass_context=True)
    def run_job(context: Any, job_id: str) -> str:
        return execute(database_url, job_id, time_budget_s, should_abort=context.should_abort)

    return papp


def apply_queue_schema(engine: Engine, papp: Any) -> None:
    """Create procrastinate's tables once (guarded by an advisory lock against races)."""
    from sqlalchemy import text

    with engine.begin() as conn:
        conn.execute(text("SELECT pg_advisory_xact_lock(72616)"))
        exists = conn.execute(text("SELECT to_regclass('procrastinate_jobs')")).scalar()
        if exists is None:
            sql = papp.schema_manager.get_schema()
            conn.connection.driver_connection.execute(sql)  # type: ignore[union-attr]


async def fail_stalled(papp: Any, database_url: str, heartbeat_s: float = 60.0) -> list[str]:
    """Jobs whose worker stopped sending heartbeats (it died): failed, retryable; their ids.

    Run by ``hexaplan worker`` on start (inside ``papp.open_async()``).
    """
    from procrastinate.jobs import Status

    sessions = _sessions_for(database_url)
    failed = []
    for pjob in await papp.job_manager.get_stalled_jobs(
        queue=QUEUE_NAME, seconds_since_heartbeat=heartbeat_s
    ):
        await papp.job_manager.finish_job_by_id_async(
            pjob.id, status=Status.FAILED, delete_job=False
        )
        job_id = str(pjob.task_kwargs.get("job_id"))
        with sessions.begin() as s:
            for j in s.scalars(
                select(Job).where(Job.id == job_id, Job.state.in_(("queued", "running")))
            ):
                j.error = repo.INTERRUPTED.format(state=j.state, kind="plan", id=j.id)
                j.state = "failed"
        failed.append(job_id)
    if failed:
        log.warning("%d stalled job(s) marked failed: %s", len(failed), failed)
    return failed


class QueueDispatcher:
    """PostgreSQL: jobs deferred to procrastinate, run by ``hexaplan worker`` processes."""

    def __init__(self, database_url: str, time_budget_s: float) -> None:
        self.papp = procrastinate_app(database_url, time_budget_s)
        self._opened = False

    async def open(self) -> None:
        await self.papp.open_async()
        self._opened = True

    async def submit(self, job_id: str) -> None:
        from procrastinate.exceptions import AlreadyEnqueued

        task = self.papp.tasks[TASK_NAME]
        try:
            await task.configure(queueing_lock=job_id).defer_async(job_id=job_id)
        except AlreadyEnqueued:  # a double submit: the job is in the queue once already
            log.info("job %s is already enqueued", job_id)

    async def aclose(self) -> None:
        if self._opened:
            await self.papp.close_async()
            self._opened = False

    def close(self) -> None:
        pass


def schedule_csv(plan: dict[str, Any]) -> str | None:
    """The usable schedule of a plan as CSV text (the CLI's ``--schedule-csv`` format)."""
    from app.services.motion import write_schedule_csv

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "schedule.csv"
        if not write_schedule_csv(plan, str(path)):
            return None
        return path.read_text(encoding="utf-8")
