"""Helpers shared by CLI subcommands: loading a case and reporting bad input."""

from __future__ import annotations

import json
import sys

from app.schemas.case import CaseSpec, CaseValidationError, load_case

EXIT_INVALID = 2


def print_problems(err: CaseValidationError, as_json: bool) -> None:
    """Every problem on stderr (field: message); with ``as_json`` also a JSON object on stdout."""
    if as_json:
        problems = [p.model_dump() for p in err.problems]
        print(json.dumps({"error": "invalid case", "problems": problems}))
    for p in err.problems:
        print(f"error: {p.field}: {p.message}", file=sys.stderr)


def load_case_or_report(path: str, as_json: bool, reachability: bool = True) -> CaseSpec | None:
    """The validated case, or ``None`` after printing why it was rejected."""
    try:
        return load_case(path, reachability)
    except FileNotFoundError:
        print(f"error: case file {path} not found", file=sys.stderr)
    except CaseValidationError as err:
        print_problems(err, as_json)
    return None
