"""Pydantic schemas: the JSON shapes at the system's edges (CLI files, REST).

The re-exports load lazily, so importing a light module such as
``app.schemas.limits`` or ``app.schemas.options`` does not pull in the
kinematics core that ``app.schemas.case`` needs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.schemas.case import (
        CaseSpec,
        CaseValidationError,
        FieldProblem,
        load_case,
        validate_case,
    )

__all__ = ["CaseSpec", "CaseValidationError", "FieldProblem", "load_case", "validate_case"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from app.schemas import case

        return getattr(case, name)
    raise AttributeError(f"module 'app.schemas' has no attribute {name!r}")
