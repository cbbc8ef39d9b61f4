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
from page_support import ARTIFACTS, CHROMIUM_ARGS
from page_support import CHROMIUM as CHROMIUM_PATH
from scene_support import make_plan, paper_case, wait_for

from app.scene.server import SceneServer
from app.scene.session import set_value
from app.scene.source import MemoryPlanSource, StoredPlan

CHROMIUM = Path(CHROMIUM_PATH)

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


def _render_until(client: Any, ok: Any, timeout_s: float = 30.0) -> np.ndarray:
    """Renders of the tab's canvas until ``ok(image)`` (the client draws asynchronously)."""
    deadline = time.monotonic() + timeout_s
    while True:
        img = np.asarray(client.get_render(height=240, width=360))[..., :3].astype(int)
        if ok(img) or time.monotonic() > deadline:
            return img
        time.sleep(0.2)


def test_the_client_draws_the_robot(scene_browser: tuple[Any, SceneServer]) -> None:
    page, server = scene_browser
    (session,) = server.sessions.values()
    client = session.target
    set_value(session.gui.time, 15.0)
    shown = _render_until(client, lambda im: _bluish(im) > 200)
    assert shown.shape[:2] == (240, 360)
    assert len(np.unique(shown.reshape(-1, 3), axis=0)) > 50  # not a blank canvas
    assert _bluish(shown) > 200  # the rods are drawn in their colour
    set_value(session.gui.show["robot"], False)
    hidden = _render_until(client, lambda im: _bluish(im) < _bluish(shown) / 10)
    set_value(session.gui.show["robot"], True)
    assert _bluish(hidden) < _bluish(shown) / 10
    changed = np.any(np.abs(shown - hidden) > 30, axis=-1)
    assert changed.mean() > 0.01  # the robot covers more than 1 % of the view
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "scene.png"))


def test_playback_moves_the_drawn_platform(scene_browser: tuple[Any, SceneServer]) -> None:
    page, server = scene_browser
    (session,) = server.sessions.values()
    client = session.target
    set_value(session.gui.time, 0.0)
    before = _render_until(client, lambda im: _bluish(im) > 200)
    set_value(session.gui.speed, 50.0)
    session.play("trajectory")
    wait_for(lambda: session.gui.time.value > 20.0, timeout_s=20.0)
    session.pause()
    set_value(session.gui.speed, 5.0)

    def moved(im: np.ndarray) -> bool:
        return bool(np.any(np.abs(before - im) > 30, axis=-1).mean() > 0.001)

    after = _render_until(client, moved)
    assert moved(after)
    page.screenshot(path=str(ARTIFACTS / "scene_played.png"))
