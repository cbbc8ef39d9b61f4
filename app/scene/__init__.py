"""The viser 3D scene: the only package that imports viser.

- :mod:`app.scene.content`: a stored case + plan JSON as arrays (no viser).
- :mod:`app.scene.adapters`: mm -> viewer metres, rotation -> viser ``wxyz``.
- :mod:`app.scene.views`: view classes owning their scene nodes (robot, solids, spheres, lines).
- :mod:`app.scene.session`: one browser tab's GUI, views and playback.
- :mod:`app.scene.source`: where finished plans are read (the database).
- :mod:`app.scene.server`: the viser server, a session per tab, the playback thread.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sqlalchemy.orm import Session, sessionmaker

    from app.scene.server import SceneServer


def start_scene_server(sessions: sessionmaker[Session], host: str, port: int) -> SceneServer:
    """The app's 3D scene on its database (imports viser only when called)."""
    from app.scene.server import SceneServer
    from app.scene.source import DatabasePlanSource

    return SceneServer(DatabasePlanSource(sessions), host=host, port=port)
