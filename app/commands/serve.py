"""``hexaplan serve [--host 127.0.0.1] [--port 8000] [--viser-port 8080] [--db PATH]``.

Starts the REST API (uvicorn) on the embedded SQLite file (or
``HEXAPLAN_DATABASE_URL``). Refuses a non-loopback host without a token
(``HEXAPLAN_API_TOKENS``). SIGINT / SIGTERM stop it cleanly: running jobs are
marked failed (retryable), nothing is left half written.
"""

from __future__ import annotations

import argparse
import sys

EXIT_INVALID = 2


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from app.config import Settings

    overrides: dict[str, object] = {"host": args.host, "port": args.port}
    if args.viser_port is not None:
        overrides["viser_port"] = args.viser_port
    if args.db is not None:
        overrides["sqlite_path"] = args.db
    try:
        settings = Settings(**overrides)  # type: ignore[arg-type]
    except ValidationError as err:
        for e in err.errors(include_url=False):
            where = ".".join(str(p) for p in e["loc"]) or "settings"
            print(f"error: {where}: {str(e['msg']).removeprefix('Value error, ')}", file=sys.stderr)
        return EXIT_INVALID

    import uvicorn

    from app.main import create_app

    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        log_level="info",
        timeout_graceful_shutdown=10,
    )
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("serve", help="run the REST API (embedded SQLite by default)")
    p.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="API port (default 8000)")
    p.add_argument(
        "--viser-port",
        type=int,
        default=None,
        help="3D scene (viser) port (default 8080; 0 = a free port; HEXAPLAN_VISER_ENABLED=false "
        "turns the scene off)",
    )
    p.add_argument("--db", default=None, help="SQLite file (default hexaplan.db)")
    p.set_defaults(func=run)
