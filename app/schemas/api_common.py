"""Shapes shared by every API resource: errors, job state, pages."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from app.schemas.case import FieldProblem

_EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_case.json"


def paper_case() -> dict[str, Any]:
    """The seed paper's case, the example of every case body in the OpenAPI document."""
    try:
        data: dict[str, Any] = json.loads(_EXAMPLE.read_text(encoding="utf-8"))
        return data
    except OSError:  # installed without the examples folder
        return {
            "name": "paper",
            "start": {"position_mm": [10.0, 10.0, 560.0], "euler_deg": [12.0, 15.0, 10.0]},
            "goal": {"position_mm": [0.0, 0.0, 600.0], "euler_deg": [0.0, 0.0, 0.0]},
            "obstacles": [{"center_mm": [5.0, 5.0, 580.0], "radius_mm": 7.5}],
            "workspace": {"low_mm": [-35.0, -35.0, 540.0], "high_mm": [45.0, 45.0, 620.0]},
        }


class Problem(BaseModel):
    """Why a request was refused (422 bodies list one or more ``problems``)."""

    error: str = Field(description="what was refused, in one line")
    problems: list[FieldProblem] = Field(
        default_factory=list, description="each problem names the field, the value and the limit"
    )


class JobState(BaseModel):
    """Where a job is: ``queued`` -> ``running`` -> ``done`` | ``failed`` (failed is retryable)."""

    model_config = ConfigDict(extra="forbid")

    state: Literal["queued", "running", "done", "failed"]
    progress: float = Field(ge=0.0, le=1.0)
    error: str | None = Field(description="why the job failed (null unless failed)")
    attempts: int = Field(ge=0, description="times the job was started")
    worker: str | None = Field(description="host:pid of the process that last ran it")
    created_at: str
    started_at: str | None
    finished_at: str | None


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """``responses=`` entries for the error statuses a route can answer."""
    text = {
        400: "malformed request",
        401: "missing or wrong bearer token",
        404: "no such resource",
        409: "the resource is not in a state that allows this",
        413: "request body too large",
        422: "invalid input: every problem names the field, the value and the limit",
        503: "job queue full (see Retry-After) or database unavailable",
    }
    return {c: {"model": Problem, "description": text[c]} for c in codes}


def json_body(model: str, example: Any) -> dict[str, Any]:
    """``openapi_extra`` for a route that parses its JSON body itself (strictly)."""
    return {
        "requestBody": {
            "required": True,
            "content": {
                "application/json": {
                    "schema": {"$ref": f"#/components/schemas/{model}"},
                    "example": example,
                }
            },
        }
    }
