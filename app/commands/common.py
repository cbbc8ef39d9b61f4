"""Helpers shared by CLI subcommands: the parser, strict JSON, loading a case, reporting problems.

Every invalid input ends the same way: exit code 2, one ``error: FIELD: why
(value V, limit L)`` line per problem on stderr and, for commands that print
JSON (``--json``), ``{"error": ..., "problems": [...]}`` on stdout. Only the
standard library is imported at module level (``hexaplan --help`` stays fast).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    from app.schemas.case import CaseSpec, CaseValidationError

EXIT_OK = 0
EXIT_NOT_FOUND = 1
EXIT_INVALID = 2

_json_errors = False


def set_json_errors(on: bool) -> None:
    """Argument errors also go to stdout as JSON (set by the CLI for ``--json`` commands)."""
    global _json_errors
    _json_errors = on


_ARG_PATTERNS = (
    re.compile(r"^value (?P<value>\S+) is outside the limits (?P<limit>.+)$"),
    re.compile(r"^invalid choice: '(?P<value>.*)' \(choose from (?P<limit>.*)\)$"),
    re.compile(r"^'(?P<value>.*)' is not (?:an integer|a number)$"),
)


def _value_and_limit(message: str) -> tuple[str | None, str | None]:
    """The offending value and the limit out of an argparse message, where it says them."""
    for pattern in _ARG_PATTERNS:
        m = pattern.match(message)
        if m:
            return m.group("value"), m.groupdict().get("limit")
    return None, None


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's error contract: exit 2, the flag named, JSON with ``--json``."""

    def error(self, message: str) -> NoReturn:
        field = "arguments"
        if message.startswith("argument "):
            head, _, rest = message.partition(": ")
            field = head.removeprefix("argument ").split("/")[0]
            message = rest or message
        self.print_usage(sys.stderr)
        value, limit = _value_and_limit(message)
        problem = {"field": field, "message": message, "value": value, "limit": limit}
        report_problems([problem], _json_errors, "invalid arguments", prog=self.prog)
        raise SystemExit(EXIT_INVALID)


def number_in(kind: type, lo: float, hi: float, lo_open: bool = False) -> Any:
    """An argparse ``type`` that parses ``kind`` and refuses values outside the bounds."""
    name = "an integer" if kind is int else "a number"
    bracket = "(" if lo_open else "["

    def parse(text: str) -> Any:
        if len(text) > 64:
            raise argparse.ArgumentTypeError(f"a {len(text)}-character number is too long")
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {name}") from None
        inside = (value > lo if lo_open else value >= lo) and value <= hi
        if not (inside and math.isfinite(value)):
            raise argparse.ArgumentTypeError(
                f"value {value} is outside the limits {bracket}{lo:g}, {hi:g}]"
            )
        return value

    return parse


def json_safe(x: Any) -> Any:
    """Plain JSON data: non-finite floats -> ``None``, numpy scalars/arrays -> Python."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if x is None or isinstance(x, bool | int | str):
        return x
    if hasattr(x, "tolist"):  # numpy arrays and scalars
        return json_safe(x.tolist())
    return str(x)


def dumps(data: Any, indent: int | None = 2) -> str:
    """Strict JSON (no bare NaN/Infinity, ever): non-finite numbers become ``null``."""
    return json.dumps(json_safe(data), indent=indent, allow_nan=False)


def _with_value_and_limit(p: Mapping[str, Any]) -> str:
    msg = str(p.get("message", ""))
    extra = []
    value, limit = p.get("value"), p.get("limit")
    if value is not None and str(value) not in msg:
        extra.append(f"value {value!r}" if isinstance(value, str) else f"value {value}")
    if limit is not None and str(limit) not in msg:
        extra.append(f"limit {limit}")
    return msg + (f" ({', '.join(extra)})" if extra else "")


def report_problems(
    problems: Sequence[Mapping[str, Any]],
    as_json: bool,
    error: str = "invalid input",
    prog: str = "hexaplan",
) -> int:
    """Print every problem (stderr; and stdout JSON with ``as_json``); return exit code 2."""
    if as_json:
        print(dumps({"error": error, "problems": [dict(p) for p in problems]}))
    for p in problems:
        print(f"{prog}: error: {p['field']}: {_with_value_and_limit(p)}", file=sys.stderr)
    return EXIT_INVALID


def print_problems(err: CaseValidationError, as_json: bool) -> None:
    """Every problem of a rejected case on stderr; with ``as_json`` also JSON on stdout."""
    report_problems([p.model_dump() for p in err.problems], as_json, "invalid case")


def load_case_or_report(path: str, as_json: bool, reachability: bool = True) -> CaseSpec | None:
    """The validated case, or ``None`` after printing why it was rejected.

    The file is read with the limits of :mod:`app.schemas.limits` (bytes, UTF-8,
    depth, number length) and validated by :func:`app.schemas.case.validate_case`
    -- the same validation ``POST /cases`` runs.
    """
    from app.schemas.case import CaseValidationError, load_case

    try:
        case = load_case(path, reachability)
    except FileNotFoundError:
        report_problems(
            [{"field": "case", "message": f"case file {path} not found", "value": path}],
            as_json,
            "invalid case",
        )
        return None
    except CaseValidationError as err:
        print_problems(err, as_json)
        return None
    from app.schemas.case import mesh_warnings

    for warning in mesh_warnings(case):  # a misplaced mesh is flagged, not refused
        print(f"hexaplan: warning: {warning}", file=sys.stderr)
    return case
