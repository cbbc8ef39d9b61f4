"""Animation updates reaching a real browser tab per second: prints figures, asserts nothing.

    python benchmarks/bench_scene.py [--seconds 5] [--tabs 1] [--screenshot PNG]

Plans the paper case (seed 0, certified robot trajectory, with the planner's
tree), serves it with the app's :class:`app.scene.server.SceneServer` on a free
port, opens it in headless Debian chromium (Playwright, ``/usr/bin/chromium``)
and plays the trajectory. Counted at the browser: websocket frames received
per second (``page.on("websocket")`` -> ``framereceived``) while playing, and
idle before; on the server: frames rendered (one ``atomic()`` update of the
platform, six rods, colours, readout) per second, and the intervals between
received frames. Target (issue 9): >= 25 updates/s at the client.

With ``--tabs N`` N tabs play at once (each its own session). ``--screenshot``
saves the first tab, mid-motion with the rod labels and the tree shown.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "app" / "scene"))
sys.path.insert(0, str(ROOT / "tests" / "browser"))

from page_support import CHROMIUM  # noqa: E402
from page_support import CHROMIUM_ARGS as ARGS  # noqa: E402
from scene_support import make_plan, paper_case, wait_for  # noqa: E402

from app.scene.server import PLAYBACK_HZ, SceneServer  # noqa: E402
from app.scene.session import set_value  # noqa: E402
from app.scene.source import MemoryPlanSource, StoredPlan  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="measuring window while playing")
    ap.add_argument("--tabs", type=int, default=1, help="browser tabs playing at once")
    ap.add_argument("--speed", type=float, default=5.0, help="playback speed (x real time)")
    ap.add_argument("--screenshot", default=None, help="save a PNG of the first tab")
    args = ap.parse_args()

    from playwright.sync_api import sync_playwright

    t0 = time.perf_counter()
    plan = make_plan(paper_case(), seed=0, schedule="robot", edges=True)
    print(
        f"paper case planned in {time.perf_counter() - t0:.1f} s: "
        f"{plan['verdict']}, trajectory {plan['trajectory']['duration_s']:.1f} s"
    )
    src = MemoryPlanSource()
    src.add(StoredPlan("paperplan", "paper", paper_case(), plan))
    server = SceneServer(src, port=0)
    frames: list[list[float]] = [[] for _ in range(args.tabs)]
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            pages = []
            for i in range(args.tabs):
                page = browser.new_page(viewport={"width": 1280, "height": 800})

                def on_ws(ws: Any, i: int = i) -> None:
                    ws.on("framereceived", lambda _: frames[i].append(time.perf_counter()))

                page.on("websocket", on_ws)
                page.goto(server.url)
                pages.append(page)
            wait_for(lambda: len(server.sessions) == args.tabs, timeout_s=60.0)
            sessions = list(server.sessions.values())
            pages[0].bring_to_front()
            pages[0].wait_for_timeout(2000)  # initial scene sent, client settled

            idle_from = time.perf_counter()
            n_idle = [len(f) for f in frames]
            pages[0].wait_for_timeout(1000)
            idle = [
                (len(f) - n) / (time.perf_counter() - idle_from)
                for f, n in zip(frames, n_idle, strict=True)
            ]

            rendered0 = [s.frames_rendered for s in sessions]
            n0 = [len(f) for f in frames]
            for s in sessions:
                set_value(s.gui.speed, args.speed)
                set_value(s.gui.time, 0.0)
                s.play("trajectory")
            start = time.perf_counter()
            pages[0].wait_for_timeout(args.seconds * 1000)  # events are delivered during waits
            elapsed = time.perf_counter() - start
            for s in sessions:
                s.pause()
            print(
                f"playback thread at {PLAYBACK_HZ:g} Hz, speed {args.speed:g}x, "
                f"{args.tabs} tab(s), window {elapsed:.2f} s"
            )
            for i, s in enumerate(sessions):
                got = [t for t in frames[i][n0[i] :] if t <= start + elapsed]
                rate = len(got) / elapsed
                dt = np.diff(got) * 1e3 if len(got) > 2 else np.array([np.nan])
                print(
                    f"tab {i + 1}: {rate:.1f} websocket frames/s received while playing "
                    f"(idle {idle[i]:.1f}/s); server rendered "
                    f"{(s.frames_rendered - rendered0[i]) / elapsed:.1f} frames/s; "
                    f"interval median {np.median(dt):.1f} ms, p95 {np.percentile(dt, 95):.1f} ms, "
                    f"max {np.max(dt):.1f} ms; t reached {s.gui.time.value:.1f} s"
                )
            if args.screenshot:
                s = sessions[0]
                set_value(s.gui.show["labels"], True)
                set_value(s.gui.show["tree"], True)
                set_value(s.gui.time, 12.0)
                with contextlib.suppress(Exception):  # headless chromium's "software WebGL"
                    notice = pages[0].get_by_text("Software WebGL rendering detected")
                    notice.locator("xpath=../..").locator("button").first.click(timeout=2000)
                pages[0].wait_for_timeout(1500)
                Path(args.screenshot).parent.mkdir(parents=True, exist_ok=True)
                pages[0].screenshot(path=args.screenshot)
                s.look("Fragment")
                pages[0].wait_for_timeout(1500)
                zoomed = Path(args.screenshot).with_name(
                    Path(args.screenshot).stem + "_workspace.png"
                )
                pages[0].screenshot(path=str(zoomed))
                print(f"screenshots: {args.screenshot}, {zoomed}")
            browser.close()
    finally:
        server.stop()


if __name__ == "__main__":
    main()
