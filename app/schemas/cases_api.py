"""Case resource bodies: ``CasePublic`` (one version of a case) and ``CaseList``."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class CasePublic(BaseModel):
    """A case at one version; ``case`` is the case schema (``app.schemas.case.CaseSpec``)."""

    id: str
    version: int = Field(ge=1, description="editing (PUT) creates a new version")
    url: str
    created_at: str
    case: dict[str, Any] = Field(description="the case, as validated (CaseSpec)")
    warnings: list[str] = Field(
        default_factory=list,
        description="accepted but worth a look, e.g. a mesh whose centroid lies over 100 mm "
        "from its declared position",
    )


class CaseList(BaseModel):
    count: int = Field(ge=0, description="live cases in all")
    items: list[CasePublic]
