"""The viser server of the app: one :class:`SceneSession` per browser tab, one playback thread.

:class:`SceneServer` is started in the FastAPI lifespan (``HEXAPLAN_VISER_ENABLED``,
``HEXAPLAN_VISER_HOST``, ``HEXAPLAN_VISER_PORT``; port 0 = a free port, a busy
port = viser takes the next one, so the real port is always read back) and
stopped on shutdown. viser serves its client bundle itself, fully offline.

Playback runs on one daemon thread that calls every playing session's
:meth:`SceneSession.tick` at :data:`PLAYBACK_HZ`: a throttled loop reaches the
client at about that rate (an unthrottled one delivers fewer frames). Every
:data:`FOLLOW_EVERY_S` the same thread looks up the newest finished plan (one
query) and tabs with *Follow new plans* on switch to it when it is new.
"""

from __future__ import annotations

import contextlib
import io
import logging
import threading
import time

import viser

from app.scene.session import ROBOT_CAMERA_M, MeshLoader, SceneSession
from app.scene.source import PlanSource

log = logging.getLogger("hexaplan.scene")

PLAYBACK_HZ = 30.0
FOLLOW_EVERY_S = 2.0
"""How often the newest finished plan is looked up for the tabs that follow new plans."""


class SceneServer:
    """A viser server showing stored plans, a session per connected client."""

    def __init__(
        self,
        source: PlanSource,
        host: str = "127.0.0.1",
        port: int = 8080,
        mesh_loader: MeshLoader | None = None,
    ) -> None:
        self.source = source
        self.host = host
        self.mesh_loader = mesh_loader
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner
            self.server = viser.ViserServer(host=host, port=port, label="hexaplan", verbose=False)
        self.server.scene.set_up_direction("+z")
        # no shadow maps: a software-rendered (headless) client draws several times faster
        self.server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        cam = self.server.initial_camera
        cam.position, cam.look_at = ROBOT_CAMERA_M
        self.sessions: dict[int, SceneSession] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._thread = threading.Thread(target=self._playback, name="hexaplan-scene", daemon=True)
        self._thread.start()
        log.info("3D scene at %s", self.url)

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def _connect(self, client: viser.ClientHandle) -> None:
        try:
            session = SceneSession(client, self.source, self.mesh_loader)
        except Exception:  # a broken session must not take the server down
            log.exception("scene session for client %s failed", client.client_id)
            return
        with self._lock:
            self.sessions[client.client_id] = session

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.playing = None

    def session(self, client_id: int) -> SceneSession | None:
        with self._lock:
            return self.sessions.get(client_id)

    def _follow(self) -> None:
        """Tell every session the newest finished plan (they switch if they follow)."""
        with self._lock:
            sessions = list(self.sessions.values())
        if not sessions:
            return
        try:
            newest = self.source.newest_plan()
        except Exception:  # the database may be gone while stopping
            log.exception("scene: could not read the newest plan")
            return
        for s in sessions:
            try:
                s.follow(newest.id if newest is not None else None)
            except Exception:
                log.exception("scene: a tab could not follow the newest plan")

    def _playback(self) -> None:
        period = 1.0 / PLAYBACK_HZ
        last = time.monotonic()
        next_tick = last + period
        next_follow = last + FOLLOW_EVERY_S
        while not self._stop.is_set():
            if time.monotonic() >= next_follow:
                next_follow = time.monotonic() + FOLLOW_EVERY_S
                self._follow()
            self._stop.wait(max(0.0, next_tick - time.monotonic()))
            now = time.monotonic()
            dt, last = now - last, now
            next_tick = max(next_tick + period, now + 0.2 * period)
            with self._lock:
                playing = [s for s in self.sessions.values() if s.playing is not None]
            for s in playing:
                try:
                    s.tick(dt)
                except Exception:
                    log.exception("scene playback failed; stopped for that tab")
                    s.playing = None

    def stop(self) -> None:
        """Stop the playback thread and the viser server."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
