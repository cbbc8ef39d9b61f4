"""Command-line flags derived from a pydantic options model (one declaration, two edges).

Each field of the model becomes one flag: ``v_max_mm_s`` -> ``--v-max-mm-s``,
help from the field's description with its bounds and default, ``Literal``
and ``Enum`` fields as choices, booleans as switches (``store_true`` when the default is
false, ``--x/--no-x`` when it is true), ``X | None`` as an optional value.
argparse only turns text into numbers; the values then go through the
model's own validation (:func:`model_from_args`), exactly as a REST body does,
so bounds, strictness and cross-field rules are checked once, in one place,
and a rejection names the flag, the value and the limit.

Only the standard library is imported at module level; the model is passed in.
"""

from __future__ import annotations

import argparse
import enum
import math
import types
import typing
from typing import Any, Literal

DEST_PREFIX = "model__"
MAX_NUMBER_CHARS = 64


def flag_name(field: str) -> str:
    """``v_max_mm_s`` -> ``--v-max-mm-s``."""
    return "--" + field.replace("_", "-")


def _unwrap_optional(annotation: Any) -> tuple[Any, bool]:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        optional = len(args) < len(typing.get_args(annotation))
        if len(args) == 1:
            inner = args[0]
            if typing.get_origin(inner) is typing.Annotated:  # e.g. StrictBool | None
                inner = typing.get_args(inner)[0]
            return inner, optional
        return annotation, optional
    return annotation, False


def _bounds(metadata: list[Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for m in metadata:
        for key in ("gt", "ge", "lt", "le"):
            v = getattr(m, key, None)
            if v is not None:
                out[key] = v
    return out


def _num_text(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _bounds_text(b: dict[str, Any]) -> str:
    lo = (
        f"({_num_text(b['gt'])}"
        if "gt" in b
        else (f"[{_num_text(b['ge'])}" if "ge" in b else "(-inf")
    )
    hi = (
        f"{_num_text(b['lt'])})"
        if "lt" in b
        else (f"{_num_text(b['le'])}]" if "le" in b else "inf)")
    )
    return f"in {lo}, {hi}"


def _number(kind: type, label: str) -> Any:
    def parse(text: str) -> Any:
        if len(text) > MAX_NUMBER_CHARS:
            raise argparse.ArgumentTypeError(
                f"a {len(text)}-character number is longer than the limit of {MAX_NUMBER_CHARS}"
            )
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {label}") from None

    return parse


def _enum_member(kind: type[enum.Enum]) -> Any:
    def parse(text: str) -> enum.Enum:
        for member in kind:
            if str(member.value) == text:
                return member
        raise argparse.ArgumentTypeError(
            f"invalid choice: {text!r} (choose from {', '.join(str(m.value) for m in kind)})"
        )

    return parse


def add_model_arguments(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup, model: type[Any]
) -> list[str]:
    """Add one flag per field of the pydantic ``model``; return the flags added."""
    flags = []
    for name, info in model.model_fields.items():
        flag = flag_name(name)
        flags.append(flag)
        annotation, optional = _unwrap_optional(info.annotation)
        default = info.default
        desc = (info.description or name).replace("%", "%%")
        kw: dict[str, Any] = {"dest": DEST_PREFIX + name, "default": argparse.SUPPRESS}
        if annotation is bool:
            if default is True or (optional and default is None):
                kw["action"] = argparse.BooleanOptionalAction
                kw["help"] = f"{desc} (default {'on' if default else 'unset'})"
            else:
                kw["action"] = "store_true"
                kw["help"] = desc
            parser.add_argument(flag, **kw)
            continue
        if typing.get_origin(annotation) is Literal:
            values = typing.get_args(annotation)
            kw["choices"] = values
            kw["type"] = type(values[0])
            kw["metavar"] = "{" + ",".join(str(v) for v in values) + "}"
        elif isinstance(annotation, type) and issubclass(annotation, enum.Enum):
            members = list(annotation)
            kw["type"] = _enum_member(annotation)
            kw["choices"] = members
            kw["metavar"] = "{" + ",".join(str(m.value) for m in members) + "}"
            if isinstance(default, enum.Enum):
                default = default.value
        elif annotation in (int, float):
            kw["type"] = _number(annotation, "an integer" if annotation is int else "a number")
            kw["metavar"] = "N" if annotation is int else "X"
            b = _bounds(info.metadata)
            if b:
                desc = f"{desc}; {_bounds_text(b)}"
        else:  # pragma: no cover - a field type this derivation does not know yet
            raise TypeError(f"cannot derive a flag for {model.__name__}.{name}: {annotation!r}")
        if default is None:
            kw["help"] = f"{desc} (optional)" if optional else desc
        else:
            kw["help"] = f"{desc} (default {_num_text(default)})"
        parser.add_argument(flag, **kw)
    return flags


def given_fields(args: argparse.Namespace) -> dict[str, Any]:
    """The model fields set on the command line (unset ones take the model's defaults)."""
    return {
        k.removeprefix(DEST_PREFIX): v for k, v in vars(args).items() if k.startswith(DEST_PREFIX)
    }


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if v is None or isinstance(v, bool | int | float | str):
        return v
    return str(v)


def model_problems(err: Any) -> list[dict[str, Any]]:
    """A pydantic ``ValidationError`` on flags as problems (``field`` is the flag)."""
    out = []
    for e in err.errors(include_url=False):
        ctx = e.get("ctx") or {}
        limit = next((ctx[k] for k in ("gt", "ge", "lt", "le", "expected") if k in ctx), None)
        loc = e.get("loc") or ()
        field = flag_name(str(loc[0])) if loc else "options"
        out.append(
            {
                "field": field,
                "message": str(e["msg"]).removeprefix("Value error, "),
                "value": _json_value(e.get("input")) if loc else None,
                "limit": _json_value(limit),
            }
        )
    return out


def model_from_args(model: type[Any], args: argparse.Namespace) -> tuple[Any, list[dict[str, Any]]]:
    """``(instance, [])`` or ``(None, problems)``: the flags validated by the model itself."""
    from pydantic import ValidationError

    try:
        return model.model_validate(given_fields(args)), []
    except ValidationError as err:
        return None, model_problems(err)
