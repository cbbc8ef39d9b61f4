"""The page with the parts built beside it: the viser 3D view (``GET /api/v1/scene``) and
STL fragments (``POST /api/v1/meshes``). Each test skips only while the server's OpenAPI
document does not list its endpoint (the scene and mesh branches are merged separately)."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from page_support import ROOT, Server, save_shot, type_case

PLAN_TIMEOUT_MS = 180_000


def need(server: Server, path: str) -> None:
    if not server.offers(path):
        pytest.skip(f"this server has no {path} yet (its branch is merged separately)")


def test_3d_view_draws_the_scene(open_page: Any, server: Server) -> None:
    need(server, "/api/v1/scene")
    page, _watch = open_page()
    page.click("#load-paper")
    page.select_option("#opt-schedule", "robot")
    page.click("#plan-button")
    page.wait_for_selector("#verdict.ok", timeout=PLAN_TIMEOUT_MS)
    with server.api() as api:
        scene = api.get("/scene").json()
    frame = page.locator("#scene-frame")
    frame.wait_for()
    assert frame.get_attribute("src") == scene["url"]
    page.bring_to_front()  # a background tab renders faded
    page.frame_locator("#scene-frame").locator("canvas").first.wait_for(timeout=30_000)
    page.wait_for_timeout(3000)  # the client connects and the scene arrives (about 1.5 s)
    png = frame.screenshot()
    save_shot(png, "page-3d.png")
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).reshape(-1, 3)
    colours, counts = np.unique(pixels, axis=0, return_counts=True)
    # not a blank canvas: many colours, and much of the view differs from the background
    assert len(colours) > 200, len(colours)
    assert 1.0 - counts.max() / len(pixels) > 0.05


def test_stl_fragment_uploads_and_plans(open_page: Any, server: Server, tmp_path: Path) -> None:
    need(server, "/api/v1/meshes")
    import trimesh

    scenario = json.loads((ROOT / "benchmarks" / "suite" / "solid_fragment.json").read_text())
    case: dict[str, Any] = scenario["case"]
    frag = case["fragment"]
    # the fragment cylinder as a mesh in the platform frame: from the reference point along -z
    mesh = trimesh.creation.cylinder(radius=frag["radius_mm"], height=frag["length_mm"])
    mesh.apply_translation([0.0, 0.0, -frag["length_mm"] / 2.0])
    stl = tmp_path / "fragment.stl"
    mesh.export(stl)

    page, _watch = open_page()
    type_case(page, case)
    page.set_input_files("#mesh-file-fragment", str(stl))
    page.click("text=Upload fragment mesh")
    info = page.locator('[data-mesh-target="fragment"] .mesh-info')
    info.filter(has_text="triangles").wait_for()
    assert f"{len(mesh.faces)} triangles" in info.inner_text()
    assert "watertight" in info.inner_text() and "NOT watertight" not in info.inner_text()
    mesh_id = page.locator('[data-field="fragment.mesh_id"]').input_value()
    assert mesh_id

    page.select_option("#opt-schedule", "robot")
    page.click("#plan-button")
    page.wait_for_selector("#verdict.ok, #verdict.bad", timeout=PLAN_TIMEOUT_MS)
    result = page.locator("#result")
    with server.api() as api:
        stored = api.get(f"/cases/{result.get_attribute('data-case-id')}").json()["case"]
        plan = api.get(f"/plans/{result.get_attribute('data-plan-id')}").json()
    assert stored["fragment"]["mesh_id"] == mesh_id
    assert plan["status"] == "exact", plan.get("reason")
    assert plan["verdict"] == "certified", plan.get("verdict_reason")
    assert page.inner_text("#verdict").startswith("CERTIFIED")
    save_shot(page.locator("#fs-fragment").screenshot(), "page-stl.png")
