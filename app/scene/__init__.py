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
    from app.scene.session import MeshLoader


def start_scene_server(
    sessions: sessionmaker[Session], host: str, port: int, mesh_loader: MeshLoader | None = None
) -> SceneServer:
    """The app's 3D scene on its database (imports viser only when called).

    ``mesh_loader``: a case part's JSON (``fragment`` / ``bone_cylinder``, e.g. with its
    ``mesh_id``) -> its ``trimesh.Trimesh`` in mm in the part's frame, or ``None`` for the
    cylinder.
    """
    from app.scene.server import SceneServer
    from app.scene.source import DatabasePlanSource

    return SceneServer(DatabasePlanSource(sessions), host=host, port=port, mesh_loader=mesh_loader)
