"""Pydantic schemas: the JSON shapes at the system's edges (CLI files, REST)."""

from app.schemas.case import CaseSpec, CaseValidationError, FieldProblem, load_case, validate_case

__all__ = ["CaseSpec", "CaseValidationError", "FieldProblem", "load_case", "validate_case"]
