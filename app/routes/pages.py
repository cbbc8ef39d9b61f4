"""The clinician page: ``/`` (static/index.html), ``/static/...`` and the example case.

The page is plain HTML, CSS and JavaScript modules served from this server only (no
CDN, no fonts from elsewhere); it talks to ``/api/v1`` like any other client. Its
folder is ``static/`` beside the ``app`` package, or ``HEXAPLAN_STATIC_DIR``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from app.config import Settings
from app.schemas.api_common import paper_case

DEFAULT_STATIC_DIR = Path(__file__).resolve().parents[2] / "static"  # beside the app package

# the page's own content only: no script, style, font or connection but this server's;
# frames: the 3D viewer at the address the API names (its own port, possibly its own host)
CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "font-src 'self'; connect-src 'self'; frame-src 'self' http: https:; "
    "object-src 'none'; base-uri 'self'; form-action 'self'"
)


def static_dir(settings: Settings) -> Path:
    """The folder the page is served from (``settings.static_dir`` overrides the default)."""
    return settings.static_dir if settings.static_dir is not None else DEFAULT_STATIC_DIR


def install(app: FastAPI, settings: Settings) -> None:
    """Serve the page at ``/`` and its files at ``/static`` (skipped when the folder is missing,
    e.g. a wheel installed without it: the API works without the page)."""
    folder = static_dir(settings)
    index = folder / "index.html"
    if not index.is_file():
        return

    async def page() -> FileResponse:
        return FileResponse(
            index,
            media_type="text/html",
            headers={"Content-Security-Policy": CSP, "Cache-Control": "no-cache"},
        )

    async def example_case() -> JSONResponse:
        body: dict[str, Any] = paper_case()
        return JSONResponse(body)

    app.add_api_route("/", page, methods=["GET"], include_in_schema=False)
    app.add_api_route(
        "/static/examples/paper_case.json", example_case, methods=["GET"], include_in_schema=False
    )
    app.mount("/static", StaticFiles(directory=folder), name="static")
