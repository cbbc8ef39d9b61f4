"""The real viser client in headless chromium draws the robot (pixels, not a blank canvas).

Debian's chromium (``/usr/bin/chromium``) driven by Playwright from PyPI (never
``playwright install``); skipped only when chromium is missing (CI installs it).
A screenshot of the tab goes to ``tests/artifacts/scene.png``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "app" / "scene"))
from scene_support import make_plan, paper_case, wait_for

from app.scene.server import SceneServer
from app.scene.session import set_value
from app.scene.source import MemoryPlanSource, StoredPlan

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
]

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="no /usr/bin/chromium")


@pytest.fixture(scope="module")
def scene_browser() -> Iterator[tuple[Any, SceneServer]]:
    """A viser scene with the paper plan and a chromium tab showing it."""
    from playwright.sync_api import sync_playwright

    src = MemoryPlanSource()
    src.add(
        StoredPlan(
            "paperplan",
            "paper",
            paper_case(),
            make_plan(paper_case(), seed=0, schedule="robot", edges=True),
        )
    )
    server = SceneServer(src, port=0)
    pw = sync_playwright().start()
    browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    outside: list[str] = []
    page.on("request", lambda r: outside.append(r.url) if "127.0.0.1" not in r.url else None)
    try:
        page.goto(server.url)
        page.bring_to_front()
        wait_for(lambda: server.sessions, timeout_s=30.0)
        yield page, server
        assert outside == [], f"requests left 127.0.0.1: {outside[:5]}"
    finally:
        browser.close()
        pw.stop()
        server.stop()


def _bluish(img: np.ndarray) -> int:
    """Pixels of the rods' steel blue (70, 130, 180), whatever the shading."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return int(np.count_nonzero((b > r + 50) & (b > g + 20) & (b > 90)))


def test_the_client_draws_the_robot(scene_browser: tuple[Any, SceneServer]) -> None:
    page, server = scene_browser
    (session,) = server.sessions.values()
    client = session.target
    set_value(session.gui.time, 15.0)
    time.sleep(0.5)
    shown = np.asarray(client.get_render(height=400, width=640))
    assert shown.shape[:2] == (400, 640)
    assert len(np.unique(shown.reshape(-1, shown.shape[-1])[:, :3], axis=0)) > 50  # not blank
    assert _bluish(shown) > 500  # the rods are drawn
    set_value(session.gui.show["robot"], False)
    time.sleep(0.5)
    hidden = np.asarray(client.get_render(height=400, width=640))
    set_value(session.gui.show["robot"], True)
    assert _bluish(hidden) < _bluish(shown) / 10
    changed = np.any(np.abs(shown[..., :3].astype(int) - hidden[..., :3]) > 30, axis=-1)
    assert changed.mean() > 0.01  # the robot covers more than 1 % of the view
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "scene.png"))


def test_playback_moves_the_drawn_platform(scene_browser: tuple[Any, SceneServer]) -> None:
    page, server = scene_browser
    (session,) = server.sessions.values()
    client = session.target
    set_value(session.gui.time, 0.0)
    time.sleep(0.5)
    before = np.asarray(client.get_render(height=300, width=480))[..., :3].astype(int)
    session.play("trajectory")
    wait_for(lambda: session.gui.time.value > 20.0, timeout_s=20.0)
    session.pause()
    time.sleep(0.5)
    after = np.asarray(client.get_render(height=300, width=480))[..., :3].astype(int)
    assert np.any(np.abs(before - after) > 30, axis=-1).mean() > 0.001
    page.screenshot(path=str(ARTIFACTS / "scene_played.png"))
