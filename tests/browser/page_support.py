"""Helpers of the browser tests: the live server's handle, what a page did, screenshots,
the paper case, field paths."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "tests" / "artifacts"
DOC_SHOTS = ROOT / "docs" / "screenshots"
CHROMIUM = os.environ.get("HEXAPLAN_CHROMIUM", "/usr/bin/chromium")

# headless flags verified on this kind of machine (shared/notes/viser.md); no network but ours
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
LOCAL_HOSTS = {"127.0.0.1"}
FAILED_LOAD = re.compile(r"Failed to load resource: the server responded with a status of (\d+)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass
class Server:
    url: str
    openapi: dict[str, Any]

    def api(self) -> httpx.Client:
        return httpx.Client(base_url=f"{self.url}/api/v1", timeout=30)

    def offers(self, path: str) -> bool:
        """The server's own OpenAPI document lists ``path`` (e.g. ``/api/v1/scene``)."""
        return path in self.openapi.get("paths", {})


@dataclass
class Watch:
    """What a page did: requests, responses with their statuses, console and page errors."""

    requests: list[str] = field(default_factory=list)
    statuses: list[tuple[int, str]] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)
    expected: set[int] = field(default_factory=set)

    def expect_status(self, *codes: int) -> None:
        """The test provokes these statuses; Chromium logs each as a console error."""
        self.expected.update(codes)

    def problems(self) -> list[str]:
        out = []
        for url in self.requests:
            parts = urlsplit(url)
            if parts.scheme in ("data", "blob"):
                continue
            if parts.hostname not in LOCAL_HOSTS:
                out.append(f"request left 127.0.0.1: {url}")
        seen = {code for code, _ in self.statuses}
        for text in self.console_errors:
            m = FAILED_LOAD.match(text)
            if m and int(m.group(1)) in self.expected and int(m.group(1)) in seen:
                continue
            out.append(f"console error: {text}")
        out += [f"page error: {e}" for e in self.page_errors]
        return out


def save_shot(png: bytes, name: str, doc: bool = True) -> Path:
    """Write a screenshot to tests/artifacts (and, for a ``doc`` shot, to docs/screenshots
    when HEXAPLAN_UPDATE_SCREENSHOTS=1)."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / name
    path.write_bytes(png)
    if doc and os.environ.get("HEXAPLAN_UPDATE_SCREENSHOTS") == "1":
        DOC_SHOTS.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, DOC_SHOTS / name)
    return path


def paper_case() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((ROOT / "examples" / "paper_case.json").read_text())
    return data


def flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """``{"start": {"position_mm": [1, 2, 3]}}`` -> ``{"start.position_mm[0]": 1, ...}``."""
    out: dict[str, Any] = {}
    if isinstance(value, dict):
        for k, v in value.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out.update(flatten(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = value
    return out


def type_case(page: Any, case: dict[str, Any]) -> None:
    """Type every value of ``case`` into its form field, as a clinician would: obstacle rows
    added with their button, the bone and fragment switched on with their checkboxes."""
    for _ in case.get("obstacles", []):
        page.click("#add-obstacle")
    page.locator("#bone-on").set_checked(bool(case.get("bone_cylinder")))
    page.locator("#fragment-on").set_checked(bool(case.get("fragment")))
    for name, value in flatten(case).items():
        if name == "euler_convention" or value is None:  # ZYX is stated, not entered
            continue
        box = page.locator(f'[data-field="{name}"]')
        if name.startswith(("start.", "goal.")):  # key by key, as typed
            box.fill("")
            box.press_sequentially(str(value))
        else:
            box.fill(str(value))


def clinical_case() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((ROOT / "examples" / "clinical_case.json").read_text())
    return data


def type_clinical(page: Any, case: dict[str, Any]) -> None:
    """Type a case with a ``clinical`` entry through the form's clinical mode: name,
    side and reference, each labelled value as magnitude and label, the frame, obstacles."""
    page.check("#mode-clinical")
    page.fill('[data-field="name"]', case["name"])
    entry = case["clinical"]
    page.select_option('[data-field="clinical.side"]', entry["side"])
    page.select_option('[data-field="clinical.reference"]', entry.get("reference", "proximal"))
    for block in ("deformity", "mounting"):
        for key, value in entry.get(block, {}).items():
            path = f"clinical.{block}.{key}"
            if isinstance(value, dict):
                unit = "deg" if "deg" in value else "mm"
                page.fill(f'[data-field="{path}.{unit}"]', str(value[unit]))
                page.select_option(f'[data-field="{path}.label"]', value["label"])
            elif key.endswith(("_mm", "_deg")) and key != "rotary_offset_deg":
                if value:
                    raise ValueError(f"{path}: give signed values with their label here")
            else:
                page.fill(f'[data-field="{path}"]', str(value))
    for name, value in flatten(entry["frame"], "clinical.frame").items():
        page.fill(f'[data-field="{name}"]', str(value))
    for _ in case.get("obstacles", []):
        page.click("#add-obstacle")
    for name, value in flatten(case.get("obstacles", []), "obstacles").items():
        page.fill(f'[data-field="{name}"]', str(value))
