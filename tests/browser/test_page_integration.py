"""The page with the parts built beside it: the viser 3D view (``GET /api/v1/scene``) and
STL fragments (``POST /api/v1/meshes``). Each test skips only while the server's OpenAPI
document does not list its endpoint (the scene and mesh branches are merged separately)."""

from __future__ import annotations

import io
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from page_support import ROOT, Server, save_shot, type_case

PLAN_TIMEOUT_MS = 180_000


def need(server: Server, path: str) -> None:
    if not server.offers(path):
        pytest.skip(f"this server has no {path} yet (its branch is merged separately)")


def drawn_pixels(png: bytes) -> np.ndarray:
    """Mask of coloured (saturated) pixels in the scene's drawing area, (H, W) bool.

    The area leaves out viser's GUI panel (right), the WebGL notice (top left) and the
    axes gizmo (bottom left); the grey grid and the white background are not saturated,
    the robot's rods and rings are.
    """
    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    h, w, _ = rgb.shape
    area = rgb[170 : h - 80, 0 : max(w - 380, w // 2)]
    saturation = area.max(axis=2) - area.min(axis=2)
    mask: np.ndarray = saturation > 60
    return mask


def test_3d_view_draws_and_plays_the_robot(open_page: Any, server: Server) -> None:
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
    frame.scroll_into_view_if_needed()
    viewer = page.frame_locator("#scene-frame")
    viewer.locator("canvas").first.wait_for(timeout=30_000)
    # the scene arrives after the client connects (seconds on a loaded machine)
    deadline = time.monotonic() + 40
    while True:
        png = frame.screenshot()
        drawn = drawn_pixels(png)
        if drawn.sum() > 800 or time.monotonic() > deadline:
            break
        page.wait_for_timeout(500)
    save_shot(png, "page-3d.png")
    assert drawn.sum() > 800, f"only {drawn.sum()} coloured pixels: the robot is not drawn"
    # play: the robot moves (the drawing changes) while the animation runs
    viewer.get_by_role("button", name="Play").first.click()
    page.wait_for_timeout(1500)
    before = drawn_pixels(frame.screenshot())
    page.wait_for_timeout(1500)
    after = drawn_pixels(frame.screenshot())
    assert (before != after).sum() > 50, "the drawing did not change while playing"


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
    page.wait_for_selector(
        "#verdict.ok, #verdict.bad, #error-summary:not([hidden])", timeout=PLAN_TIMEOUT_MS
    )
    assert page.locator("#error-summary").is_hidden(), page.inner_text("#error-summary")
    result = page.locator("#result")
    with server.api() as api:
        stored = api.get(f"/cases/{result.get_attribute('data-case-id')}").json()["case"]
        plan = api.get(f"/plans/{result.get_attribute('data-plan-id')}").json()
    assert stored["fragment"]["mesh_id"] == mesh_id
    assert plan["status"] == "exact", plan.get("reason")
    assert plan["verdict"] == "certified", plan.get("verdict_reason")
    assert page.inner_text("#verdict").startswith("CERTIFIED")
    save_shot(page.locator("#fs-fragment").screenshot(), "page-stl.png")
