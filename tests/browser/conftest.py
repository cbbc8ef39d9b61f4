"""Browser tests: one live ``hexaplan serve`` (temporary SQLite file, free ports) and one
headless Debian chromium (Playwright from PyPI; never ``playwright install``).

Every page a test opens is watched: every request must go to 127.0.0.1, the console must
carry no error and the page must raise nothing. The only console errors let through are
Chromium's "Failed to load resource: ... status of N" lines for statuses the test declares
it provokes (``watch.expect_status(422)``), and only when such a response was seen.

Chromium runs once per test module (Playwright's sync API allows one instance at a time and
other modules here start their own). Screenshots go to ``tests/artifacts/`` (gitignored);
with ``HEXAPLAN_UPDATE_SCREENSHOTS=1`` the documentation's ``docs/screenshots/`` too.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from page_support import CHROMIUM, CHROMIUM_ARGS, Server, Watch, free_port, save_shot


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """``hexaplan serve`` on free ports and a temporary database, one job worker."""
    folder = tmp_path_factory.mktemp("browser-server")
    port, viser_port = free_port(), free_port()
    env = dict(os.environ)
    for key in ("HEXAPLAN_DATABASE_URL", "HEXAPLAN_API_TOKENS"):  # embedded, open, loopback
        env.pop(key, None)
    env["HEXAPLAN_JOB_WORKERS"] = "1"
    log = (folder / "server.log").open("wb")
    cmd = [sys.executable, "-m", "app.cli", "serve", "--port", str(port)]
    cmd += ["--viser-port", str(viser_port), "--db", str(folder / "page.db")]
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=log, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{url}/health", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                log.flush()
                raise RuntimeError(f"server did not start: {(folder / 'server.log').read_text()}")
            time.sleep(0.1)
        openapi = httpx.get(f"{url}/openapi.json", timeout=10).json()
        yield Server(url=url, openapi=openapi)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        log.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Chromium for one test module: Playwright's sync API allows one running instance per
    thread, so it is stopped before another module (e.g. the scene's render test, which
    starts its own) begins."""
    if not os.path.exists(CHROMIUM):
        pytest.fail(
            f"chromium not found at {CHROMIUM} (install Debian's chromium, as .ci/run does, "
            "or set HEXAPLAN_CHROMIUM)"
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def open_page(browser: Any, server: Server, request: pytest.FixtureRequest) -> Iterator[Any]:
    """``open_page(width=1280, height=800, scale=1)`` -> (page, watch), on the served page,
    ready (robot defaults and the API description loaded). Checked at teardown."""
    contexts: list[Any] = []
    watches: list[Watch] = []

    def opener(width: int = 1280, height: int = 800, scale: float = 1) -> tuple[Any, Watch]:
        context = browser.new_context(
            viewport={"width": width, "height": height},
            device_scale_factor=scale,
            accept_downloads=True,
        )
        contexts.append(context)
        page = context.new_page()
        watch = Watch()
        watches.append(watch)
        page.on("request", lambda r: watch.requests.append(r.url))
        page.on("response", lambda r: watch.statuses.append((r.status, r.url)))
        page.on(
            "console",
            lambda m: watch.console_errors.append(m.text) if m.type == "error" else None,
        )
        page.on("pageerror", lambda e: watch.page_errors.append(str(e)))
        page.goto(f"{server.url}/")
        page.wait_for_selector("body[data-ready=true]", timeout=20_000)
        return page, watch

    yield opener
    for k, context in enumerate(contexts):
        for page in context.pages:
            # a page that fails still gets its problems reported below
            with contextlib.suppress(Exception):
                shot = page.screenshot(full_page=True)
                save_shot(shot, f"{request.node.name}-{k}.png", doc=False)
        context.close()
    problems = [p for w in watches for p in w.problems()]
    assert not problems, "\n".join(problems)
