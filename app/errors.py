"""Domain errors -> HTTP, in one place. Untrusted input is a 4xx, never a 500."""

from __future__ import annotations

import json
import logging
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.schemas.case import CaseValidationError, FieldProblem

log = logging.getLogger("hexaplan.api")


class ApiError(Exception):
    """An error answer: status, one-line error, optional problems and headers."""

    def __init__(
        self,
        status: int,
        error: str,
        problems: list[FieldProblem] | None = None,
        headers: dict[str, str] | None = None,
    ):
        super().__init__(error)
        self.status, self.error = status, error
        self.problems = problems or []
        self.headers = headers


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return str(value)[:200]
    return None if len(text) > 200 else value


def problems_from_errors(errors: Any, strip: tuple[str, ...] = ("body",)) -> list[FieldProblem]:
    out = []
    for e in errors:
        loc = [p for p in e.get("loc", ()) if p not in strip] or ["body"]
        field = ""
        for part in loc:
            field += f"[{part}]" if isinstance(part, int) else (f".{part}" if field else str(part))
        ctx = e.get("ctx") or {}
        limit = next(
            (
                ctx[k]
                for k in ("gt", "ge", "lt", "le", "min_length", "max_length", "expected")
                if k in ctx
            ),
            None,
        )
        out.append(
            FieldProblem(
                field=field,
                message=str(e.get("msg", "invalid")).removeprefix("Value error, "),
                value=_jsonable(e.get("input")),
                limit=_jsonable(limit),
            )
        )
    return out


def _body(error: str, problems: list[FieldProblem]) -> dict[str, Any]:
    return {"error": error, "problems": [p.model_dump(mode="json") for p in problems]}


def install(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def _api_error(_request: Request, exc: ApiError) -> JSONResponse:
        return JSONResponse(_body(exc.error, exc.problems), exc.status, headers=exc.headers)

    @app.exception_handler(CaseValidationError)
    async def _case_error(_request: Request, exc: CaseValidationError) -> JSONResponse:
        return JSONResponse(_body("invalid case", exc.problems), 422)

    @app.exception_handler(RequestValidationError)
    async def _validation(_request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse(_body("invalid request", problems_from_errors(exc.errors())), 422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return JSONResponse(
            _body(str(exc.detail), []), exc.status_code, headers=getattr(exc, "headers", None)
        )

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:  # pragma: no cover
        log.exception("internal error on %s %s", request.method, request.url.path)
        return JSONResponse(_body("internal error", []), 500)
