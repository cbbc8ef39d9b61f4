"""`planning` is pure numerics: it imports no web, database or 3D code."""

from __future__ import annotations

import ast
from pathlib import Path

FORBIDDEN = {
    "fastapi",
    "pydantic",
    "pydantic_settings",
    "sqlalchemy",
    "viser",
    "starlette",
    "uvicorn",
    "httpx",
    "app",
}
ROOT = Path(__file__).resolve().parents[1]


def test_planning_imports_no_web_db_or_viewer() -> None:
    offenders = []
    for path in sorted((ROOT / "planning").rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                if name.split(".")[0] in FORBIDDEN:
                    offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert offenders == []


def test_only_app_scene_imports_viser() -> None:
    offenders = []
    for path in sorted((ROOT / "app").rglob("*.py")):
        if "scene" in path.relative_to(ROOT / "app").parts:
            continue
        if "import viser" in path.read_text() or "from viser" in path.read_text():
            offenders.append(str(path.relative_to(ROOT)))
    assert offenders == []
