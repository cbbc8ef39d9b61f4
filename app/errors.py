"""Domain errors -> HTTP, in one place. Untrusted input is a 4xx, never a 500."""

from __future__ import annotations

import json
import logging
import math
from typing import Any

import numpy as np
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.schemas.case import CaseValidationError, FieldProblem
from planning.errors import InvalidInputError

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
        ctx = e.get("ctx") or {}
        if e.get("type") == "json_invalid" and loc and isinstance(loc[0], int):
            # FastAPI's unparsable body: its location is ("body", character offset)
            problem = FieldProblem(
                field="body",
                message=f"invalid JSON at character {loc[0]}: {ctx.get('error', 'decode error')}",
            )
            out.append(problem)
            continue
        field = ""
        for part in loc:
            field += f"[{part}]" if isinstance(part, int) else (f".{part}" if field else str(part))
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


def _allowed_methods(request: Request) -> set[str]:
    """The methods the OpenAPI document lists for the request's path."""
    import re

    path = request.url.path
    for template, ops in request.app.openapi().get("paths", {}).items():
        pattern = "^" + re.sub(r"\\{[^/]+\\}", "[^/]+", re.escape(template)) + "$"
        if re.match(pattern, path):
            return {m.upper() for m in ops}
    return set()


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
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        headers = dict(getattr(exc, "headers", None) or {})
        if exc.status_code == 405:  # every method the path answers, not just one route's
            allowed = _allowed_methods(request)
            if allowed:
                headers["Allow"] = ", ".join(sorted(allowed))
        if exc.status_code == 400:  # an unparsable body is invalid input like any other
            problem = FieldProblem(field="body", message=str(exc.detail))
            return JSONResponse(_body("invalid request", [problem]), 422)
        return JSONResponse(_body(str(exc.detail), []), exc.status_code, headers=headers)

    @app.exception_handler(InvalidInputError)
    async def _core_input(_request: Request, exc: InvalidInputError) -> JSONResponse:
        # input the schema let through but the core refuses (e.g. a hinge limit that
        # underflows to 0 rad): still the caller's input, so 422, never a 500
        problem = FieldProblem(field="body", message=str(exc))
        return JSONResponse(_body("invalid input", [problem]), 422)

    async def _numeric(request: Request, exc: Exception) -> JSONResponse:
        # numerics on request input that break down (e.g. a 5e-324 mm platform radius makes
        # the Jacobian's SVD diverge): the input is degenerate, a 422 that says so
        log.warning("degenerate input on %s: %s", request.url.path, type(exc).__name__)
        problem = FieldProblem(
            field="body", message=f"degenerate geometry, the kinematics cannot be computed: {exc}"
        )
        return JSONResponse(_body("invalid input", [problem]), 422)

    app.add_exception_handler(np.linalg.LinAlgError, _numeric)
    app.add_exception_handler(ArithmeticError, _numeric)

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:  # pragma: no cover
        log.exception("internal error on %s %s", request.method, request.url.path)
        return JSONResponse(_body("internal error", []), 500)
