"""Bone and fragment solids: cylinders by default, a trimesh when the case carries a mesh."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import trimesh
import viser
from scene_support import ROOT, HeadlessClient, wait_for

from app.scene.server import SceneServer
from app.scene.session import set_value
from app.scene.source import MemoryPlanSource, StoredPlan


def _docking() -> tuple[dict[str, Any], dict[str, Any]]:
    """The shortening docking case and a stored straight plan (no trajectory)."""
    case = json.loads((ROOT / "examples" / "docking_shortening.json").read_text())
    plan = {
        "planner": "improved-rrt-star",
        "status": "exact",
        "verdict": "not_certified",
        "path_length_mm": 15.42,
        "waypoints": {
            "position_mm": [case["start"]["position_mm"], case["goal"]["position_mm"]],
            "euler_deg": [case["start"]["euler_deg"], case["goal"]["euler_deg"]],
        },
    }
    return case, plan


def _session(mesh_loader: Any = None) -> tuple[SceneServer, HeadlessClient, Any]:
    case, plan = _docking()
    src = MemoryPlanSource()
    src.add(StoredPlan("dock", "shortening", case, plan))
    server = SceneServer(src, port=0, mesh_loader=mesh_loader)
    client = HeadlessClient(server.port)
    wait_for(lambda: server.sessions)
    (session,) = server.sessions.values()
    return server, client, session


def test_bone_and_fragment_cylinders_with_their_shells() -> None:
    server, client, s = _session()
    try:
        bone, fragment = s.views["bone"], s.views["fragment"]
        assert isinstance(bone.body, viser.CylinderHandle)
        np.testing.assert_allclose(bone.body.position, [0.0, 0.0, 0.65])  # z 600..700 mm
        assert abs(bone.body.radius - 0.011) < 1e-12 and abs(bone.body.height - 0.1) < 1e-12
        assert bone.shell is not None and abs(bone.shell.radius - 0.0115) < 1e-12
        assert fragment.shell is None  # the fragment has no margin in this case
        # the fragment rides on the platform: its frame is the platform pose
        for x in (0.0, s.content.motion.end / 2, s.content.motion.end):
            set_value(s.gui.time, x)
            np.testing.assert_allclose(fragment.frame.position, s.hexapod.platform.position)
            np.testing.assert_allclose(fragment.frame.wxyz, s.hexapod.platform.wxyz)
        np.testing.assert_allclose(np.asarray(fragment.frame.position) * 1e3, [0, 0, 600])
        assert "untimed" in s.gui.summary.content
        set_value(s.gui.show["bone"], False)
        assert bone.frame.visible is False
        set_value(s.gui.show["shells"], False)
        set_value(s.gui.show["bone"], True)
        assert bone.shell.visible is False
    finally:
        client.close()
        server.stop()


def test_an_uploaded_mesh_replaces_the_cylinder() -> None:
    box = trimesh.creation.box(extents=(20.0, 20.0, 60.0))
    box.apply_translation((0.0, 0.0, -30.0))
    seen: list[dict[str, Any]] = []

    def loader(part: dict[str, Any]) -> trimesh.Trimesh | None:
        seen.append(part)
        return box if "length_mm" in part else None  # the fragment only

    server, client, s = _session(loader)
    try:
        body = s.views["fragment"].body
        assert isinstance(body, viser.MeshHandle)
        np.testing.assert_allclose(np.asarray(body.vertices), box.vertices * 1e-3, atol=1e-7)
        assert isinstance(s.views["bone"].body, viser.CylinderHandle)
        assert len(seen) == 2
    finally:
        client.close()
        server.stop()
