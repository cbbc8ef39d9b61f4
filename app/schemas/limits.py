"""Loading untrusted JSON with limits: the one guard of every edge (CLI files, REST bodies).

Before any schema sees a document it must pass, in this order:

1. **bytes** -- at most :data:`MAX_DOCUMENT_BYTES` (:func:`read_bounded` never
   reads more than one byte past the limit, so ``/dev/zero``, a pipe or a huge
   file costs nothing; a directory is refused by name);
2. **text** -- strict UTF-8 (Latin-1 bytes are refused with the offset of the
   first bad byte);
3. **depth** -- at most :data:`MAX_DEPTH` nested arrays/objects, checked by a
   scan *before* parsing, so 100k-deep nesting never reaches the recursive
   parser;
4. **numbers** -- at most :data:`MAX_NUMBER_CHARS` characters per number
   literal (a 5000-digit integer is refused before ``int()`` sees it);
   ``NaN``, ``Infinity`` and ``-Infinity`` are not JSON and are refused;
5. **objects** -- duplicate keys are refused (no silent last-wins).

Every refusal is an :class:`UntrustedInputError` with ``field``, ``message``,
``value`` and ``limit``, which the CLI prints (exit 2) and the REST layer
returns as 422. Typical use::

    from app.schemas.limits import UntrustedInputError, load_json_bytes, read_bounded

    data = load_json_bytes(read_bounded(path))      # CLI
    data = load_json_bytes(await request.body())    # REST

Strict *types* (``true`` is not 1 mm, ``"7.5"`` is not a number) are the
schemas' job: their pydantic models use ``strict=True``.

This module imports only the standard library (it is on the CLI's start-up path).
"""

from __future__ import annotations

import itertools
import json
import os
import re
import stat
from pathlib import Path
from typing import Any

MAX_DOCUMENT_BYTES = 1_000_000
"""Largest accepted JSON document (a case with 200 obstacles is about 40 kB)."""
MAX_DEPTH = 32
"""Deepest accepted nesting of arrays and objects (a case needs 4)."""
MAX_NUMBER_CHARS = 64
"""Longest accepted number literal, in characters (a double needs at most 24)."""

_STRING = re.compile(r'"(?:[^"\\]++|\\.)*+"', re.DOTALL)
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")
_DEPTH_STEP = str.maketrans({"[": "1", "{": "1", "]": "0", "}": "0"})


class UntrustedInputError(ValueError):
    """An untrusted document broke a limit; says which field, what value, which limit."""

    def __init__(self, field: str, message: str, value: Any = None, limit: Any = None) -> None:
        self.field = field
        self.message = message
        self.value = value
        self.limit = limit
        super().__init__(f"{field}: {message}")

    def as_dict(self) -> dict[str, Any]:
        return {
            "field": self.field,
            "message": self.message,
            "value": self.value,
            "limit": self.limit,
        }


def read_bounded(
    path: str | Path, max_bytes: int = MAX_DOCUMENT_BYTES, field: str = "case"
) -> bytes:
    """The bytes of a regular file, refusing anything larger than ``max_bytes``.

    Pipes and devices (``/dev/stdin``, ``<(...)``) are read too, but never
    more than ``max_bytes + 1`` bytes of them.

    Raises
    ------
    FileNotFoundError
        The path does not exist.
    UntrustedInputError
        A directory, unreadable, or too large.
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise
    except OSError as err:
        raise UntrustedInputError(
            field, f"cannot read {p}: {err.strerror or err}", value=str(p)
        ) from None
    if stat.S_ISDIR(st.st_mode):
        raise UntrustedInputError(field, f"{p} is a directory, not a JSON file", value=str(p))
    if stat.S_ISREG(st.st_mode) and st.st_size > max_bytes:
        raise UntrustedInputError(
            field,
            f"{p} is {st.st_size} bytes, over the limit of {max_bytes} bytes",
            value=st.st_size,
            limit=max_bytes,
        )
    try:
        fd = os.open(p, os.O_RDONLY)
    except OSError as err:
        raise UntrustedInputError(
            field, f"cannot read {p}: {err.strerror or err}", value=str(p)
        ) from None
    try:
        chunks: list[bytes] = []
        total = 0
        while total <= max_bytes:
            chunk = os.read(fd, min(1 << 16, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as err:
        raise UntrustedInputError(
            field, f"cannot read {p}: {err.strerror or err}", value=str(p)
        ) from None
    finally:
        os.close(fd)
    if total > max_bytes:  # a device, a pipe, or a file that grew while we read it
        raise UntrustedInputError(
            field,
            f"{p} gave more than the limit of {max_bytes} bytes (stopped reading there)",
            value=total,
            limit=max_bytes,
        )
    return b"".join(chunks)


def check_depth(text: str, max_depth: int = MAX_DEPTH, field: str = "case") -> None:
    """Refuse JSON text nested deeper than ``max_depth`` (scanned, not parsed)."""
    brackets = _NOT_BRACKET.sub("", _STRING.sub('""', text))
    if len(brackets) <= max_depth:
        return
    depth = 0
    for step in itertools.accumulate(
        1 if c == "1" else -1 for c in brackets.translate(_DEPTH_STEP)
    ):
        if step > max_depth:
            depth = step
            break
    if depth:
        raise UntrustedInputError(
            field,
            f"nested deeper than {max_depth} arrays/objects",
            value=depth,
            limit=max_depth,
        )


def _number_hook(kind: type, max_chars: int, field: str) -> Any:
    def parse(s: str) -> Any:
        if len(s) > max_chars:
            raise UntrustedInputError(
                field,
                f"a number literal of {len(s)} characters ({s[:12]}...) is longer than the "
                f"limit of {max_chars}",
                value=len(s),
                limit=max_chars,
            )
        return kind(s)

    return parse


def _constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON (numbers must be finite)")


def _no_duplicates(field: str) -> Any:
    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in pairs:
            if k in out:
                raise UntrustedInputError(field, f"duplicate key {k!r} in an object", value=k)
            out[k] = v
        return out

    return hook


def load_json_text(
    text: str,
    *,
    max_depth: int = MAX_DEPTH,
    max_number_chars: int = MAX_NUMBER_CHARS,
    field: str = "case",
) -> Any:
    """Parse strict JSON text under the depth, number and duplicate-key limits."""
    check_depth(text, max_depth, field)
    try:
        return json.loads(
            text,
            parse_int=_number_hook(int, max_number_chars, field),
            parse_float=_number_hook(float, max_number_chars, field),
            parse_constant=_constant,
            object_pairs_hook=_no_duplicates(field),
        )
    except json.JSONDecodeError as err:
        raise UntrustedInputError(
            field, f"not valid JSON: {err.msg} at line {err.lineno} column {err.colno}"
        ) from None
    except RecursionError:  # belt and braces: check_depth already bounds it
        raise UntrustedInputError(field, "nested too deeply", limit=max_depth) from None
    except UntrustedInputError:
        raise
    except ValueError as err:  # NaN/Infinity, int() digit limit
        raise UntrustedInputError(field, f"not valid JSON: {err}") from None


def load_json_bytes(
    raw: bytes,
    *,
    max_bytes: int = MAX_DOCUMENT_BYTES,
    max_depth: int = MAX_DEPTH,
    max_number_chars: int = MAX_NUMBER_CHARS,
    field: str = "case",
) -> Any:
    """Size-check, UTF-8-decode and parse an untrusted JSON document (see module docstring)."""
    if len(raw) > max_bytes:
        raise UntrustedInputError(
            field,
            f"the document is {len(raw)} bytes, over the limit of {max_bytes} bytes",
            value=len(raw),
            limit=max_bytes,
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise UntrustedInputError(
            field,
            f"not UTF-8 text: byte 0x{raw[err.start]:02x} at offset {err.start} "
            "(save the file as UTF-8)",
            value=err.start,
        ) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    return load_json_text(text, max_depth=max_depth, max_number_chars=max_number_chars, field=field)
