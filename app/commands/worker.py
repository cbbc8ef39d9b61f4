"""``hexaplan worker [--concurrency 1] [--once]``: run plan jobs from the PostgreSQL queue.

Needs ``HEXAPLAN_DATABASE_URL=postgresql://...``; any number of workers on any
number of machines share the queue (procrastinate); each job runs exactly once.
"""

from __future__ import annotations

import argparse
import asyncio
import sys

EXIT_INVALID = 2


def run(args: argparse.Namespace) -> int:
    from app.config import Settings

    settings = Settings()  # type: ignore[call-arg]
    if not settings.uses_queue:
        print(
            "error: HEXAPLAN_DATABASE_URL must be a postgresql:// URL for `hexaplan worker` "
            "(the embedded SQLite server runs its jobs itself)",
            file=sys.stderr,
        )
        return EXIT_INVALID
    from app.db import make_engine, run_migrations
    from app.jobs import QUEUE_NAME, apply_queue_schema, fail_stalled, procrastinate_app

    engine = make_engine(settings.url)
    run_migrations(engine)
    papp = procrastinate_app(settings.url, settings.plan_time_budget_s)
    apply_queue_schema(engine, papp)
    engine.dispose()

    async def recover() -> None:
        async with papp.open_async():
            await fail_stalled(papp, settings.url, settings.stalled_after_s)

    asyncio.run(recover())
    with papp.open():
        papp.run_worker(
            queues=[QUEUE_NAME],
            concurrency=args.concurrency,
            wait=not args.once,
            install_signal_handlers=True,
        )
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("worker", help="run jobs from the PostgreSQL queue (procrastinate)")
    p.add_argument("--concurrency", type=int, choices=range(1, 17), default=1, metavar="N")
    p.add_argument("--once", action="store_true", help="stop when the queue is empty")
    p.set_defaults(func=run)
