"""The FastAPI application: :func:`create_app` builds everything from one ``Settings``.

On start: migrations, then recovery (jobs a dead server left ``running`` are
marked ``failed`` and retryable; ``queued`` ones are handed to the pool again),
then the dispatcher (local process pool, or procrastinate on PostgreSQL). On
stop: the pool is shut down and its running jobs are marked failed the same way.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app import errors
from app import repositories as repo
from app.config import Settings
from app.db import make_engine, run_migrations, session_factory
from app.jobs import Dispatcher, LocalPool, QueueDispatcher, apply_queue_schema, software_version
from app.routes import api_router, followups, pages
from app.routes import health as health_routes
from app.schemas.case import CaseSpec
from app.schemas.kinematics_api import ForwardRequest, InverseRequest
from app.schemas.options import PlanOptions
from app.schemas.plans_api import BenchmarkRequest
from planning.mesh import MAX_MESH_BYTES

log = logging.getLogger("hexaplan.api")

DESCRIPTION = """Preoperative path planning for hexapod (6-UPU) orthopedic robots and fixators.

Units: mm, degrees, seconds. Euler angles intrinsic Z-Y-X. A plan is a job: POST returns
202 and its URL; GET it until `job.state` is `done` (the keys of `hexaplan plan --json` then
appear at the top level) or `failed` (retry with POST .../retry). Authentication: a bearer
token when the server has tokens configured.
"""


class BodyLimit:
    """Refuse request bodies over ``max_bytes`` with 413 (declared or streamed)."""

    def __init__(self, app: ASGIApp, max_bytes: int, larger: dict[str, int] | None = None) -> None:
        self.app, self.max_bytes = app, max_bytes
        self.larger = larger or {}  # path -> its own limit (mesh uploads)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.larger.get(scope.get("path", ""), self.max_bytes)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > limit):
            await self._refuse(send, limit)
            return
        seen = 0
        started = False

        async def limited() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise _TooLarge
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited, tracking_send)
        except _TooLarge:
            if not started:
                await self._refuse(send, limit)

    async def _refuse(self, send: Send, limit: int) -> None:
        body = b'{"error": "request body too large: limit %d bytes", "problems": []}' % limit
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


class _TooLarge(Exception):
    pass


def _recover(app: FastAPI, settings: Settings) -> list[str]:
    """Jobs a dead server left behind: ``running`` -> failed (retryable); queued ones re-run."""
    with app.state.sessions.begin() as s:
        failed = repo.fail_interrupted(s, states=("running",))
        queued = repo.queued_ids(s)
    if failed:
        log.warning("%d job(s) interrupted by a stop were marked failed: %s", len(failed), failed)
    return queued


def create_app(settings: Settings, dispatcher: Dispatcher | None = None) -> FastAPI:
    """The API for ``settings``; ``dispatcher`` overrides where jobs run (tests)."""
    engine = make_engine(settings.url)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        run_migrations(engine)
        d = dispatcher
        pool: LocalPool | None = None
        queue: QueueDispatcher | None = None
        if d is None and settings.uses_queue:
            queue = QueueDispatcher(settings.url, settings.plan_time_budget_s)
            apply_queue_schema(engine, queue.papp)
            await queue.open()
            d = queue
        elif d is None:
            pool = LocalPool(settings.url, settings.job_workers, settings.plan_time_budget_s)
            d = pool
        app.state.dispatcher = d
        if not settings.uses_queue:  # one embedded server owns every job
            for job_id in _recover(app, settings):
                await d.submit(job_id)
        app.state.scene = None
        if settings.viser_enabled:  # the 3D scene (viser is imported only here)
            from app.scene import start_scene_server
            from app.services.meshes import scene_mesh_loader

            app.state.scene = start_scene_server(
                app.state.sessions,
                settings.viser_host,
                settings.viser_port,
                mesh_loader=scene_mesh_loader(app.state.sessions),
            )
        log.info("hexaplan API ready (database: %s)", engine.dialect.name)
        try:
            yield
        finally:
            if app.state.scene is not None:
                app.state.scene.stop()
                app.state.scene = None
            if pool is not None:
                pool.close()
                _recover(app, settings)
            if queue is not None:
                await queue.aclose()
            if dispatcher is not None:
                dispatcher.close()
            engine.dispose()

    app = FastAPI(
        title="hexaplan",
        version=software_version(),
        description=DESCRIPTION,
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.engine = engine
    app.state.sessions = session_factory(engine)
    errors.install(app)
    app.include_router(api_router())
    followups.include(app)  # residual correction: /api/v1/plans/{id}/follow-ups
    # unversioned aliases for probes (Docker HEALTHCHECK, load balancers)
    app.add_api_route("/health", health_routes.health, include_in_schema=False)
    app.add_api_route("/ready", health_routes.ready, include_in_schema=False)
    pages.install(app, settings)  # the clinician page at / (static/)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "POST", "PUT", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    # a mesh upload may be MAX_MESH_BYTES plus the multipart envelope
    uploads = {"/api/v1/meshes": max(settings.max_body_bytes, MAX_MESH_BYTES + 65536)}
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes, larger=uploads)

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            from fastapi.openapi.utils import get_openapi

            schema = get_openapi(
                title=app.title,
                version=app.version,
                description=app.description,
                routes=app.routes,
            )
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            # strictly parsed bodies, and those whose integer bounds FastAPI's OpenAPI model
            # turns into floats (seed <= 2**63 - 1 printed as 9.223372036854776e18, which
            # reads as 2**63: a value the schema allowed was refused)
            for model in (CaseSpec, InverseRequest, ForwardRequest, PlanOptions, BenchmarkRequest):
                body = model.model_json_schema(ref_template="#/components/schemas/{model}")
                components.update(body.pop("$defs", {}))
                components[model.__name__] = body
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app
