"""The clinician page is served by the API: ``/``, ``/static/...``, the example case;
``HEXAPLAN_STATIC_DIR`` moves it; without the folder the API still works."""

from __future__ import annotations

import json
import re
from pathlib import Path

from api_support import ROOT, make_client

from app.config import Settings
from app.routes.pages import DEFAULT_STATIC_DIR, static_dir


def test_page_and_its_files_are_served_locally(tmp_path: Path) -> None:
    client, _ = make_client(tmp_path)
    with client:
        page = client.get("/")
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        csp = page.headers["content-security-policy"]
        assert "script-src 'self'" in csp and "default-src 'self'" in csp
        # every script, style and icon the page names is one of ours, and is served
        refs = re.findall(r'(?:src|href)="([^"#]+)"', page.text)
        assert refs and all(r.startswith("/static/") for r in refs), refs
        for ref in refs:
            assert client.get(ref).status_code == 200, ref
        # the modules import only each other (no CDN)
        for js in (DEFAULT_STATIC_DIR / "js").glob("*.js"):
            for target in re.findall(r'from\s+"([^"]+)"', js.read_text()):
                assert target.startswith("./"), (js.name, target)
                assert client.get(f"/static/js/{target[2:]}").status_code == 200
        example = client.get("/static/examples/paper_case.json")
        assert example.json() == json.loads((ROOT / "examples" / "paper_case.json").read_text())
        assert client.get("/static/nope.js").status_code == 404
        assert "/" not in client.get("/openapi.json").json()["paths"]


def test_static_dir_setting_moves_the_page(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    folder = tmp_path / "page"
    folder.mkdir()
    (folder / "index.html").write_text("<!doctype html><title>other page</title>")
    monkeypatch.setenv("HEXAPLAN_STATIC_DIR", str(folder))
    assert static_dir(Settings()) == folder
    client, _ = make_client(tmp_path)
    with client:
        assert "other page" in client.get("/").text
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.setenv("HEXAPLAN_STATIC_DIR", str(empty))
    client, _ = make_client(tmp_path)
    with client:  # no page to serve: / is a plain 404, the API answers as ever
        assert client.get("/").status_code == 404
        assert client.get("/api/v1/health").status_code == 200


def test_dockerfile_ships_the_page() -> None:
    text = (ROOT / "Dockerfile").read_text()
    assert "COPY --chown=hexaplan:hexaplan static ./static" in text
    assert "HEXAPLAN_STATIC_DIR=/app/static" in text  # the installed app finds it there
