"""The one validation of untrusted input: limits, the case loader under fuzzing, and the
reachability verdict agreeing with the planner's own state validator."""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.cli import main
from app.schemas.case import (
    CONDITION_NUMBER_SINGULAR,
    CaseValidationError,
    load_case_bytes,
    validate_case,
)
from app.schemas.limits import (
    MAX_DEPTH,
    UntrustedInputError,
    load_json_bytes,
    load_json_text,
    read_bounded,
)
from app.services.cases import scene_from_case
from planning.validity import StateValidator

ROOT = Path(__file__).resolve().parents[2]
PAPER = json.loads((ROOT / "examples" / "paper_case.json").read_text())


# ------------------------------------------------------------------ limits
def test_depth_limit_is_exact() -> None:
    ok = "[" * MAX_DEPTH + "]" * MAX_DEPTH
    assert load_json_text(ok) is not None
    with pytest.raises(UntrustedInputError) as info:
        load_json_text("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1))
    assert info.value.limit == MAX_DEPTH and info.value.value == MAX_DEPTH + 1


def test_brackets_inside_strings_do_not_count_as_depth() -> None:
    text = json.dumps({"name": "[" * 1000 + '\\"{' * 100})
    assert load_json_text(text)["name"].startswith("[[[")


def test_number_length_limit() -> None:
    assert load_json_text("1" * 64) == int("1" * 64)
    with pytest.raises(UntrustedInputError, match="65 characters"):
        load_json_text("1" * 65)
    with pytest.raises(UntrustedInputError, match="longer than the limit"):
        load_json_text("[0." + "5" * 100 + "]")


def test_duplicate_keys_refused() -> None:
    with pytest.raises(UntrustedInputError, match="duplicate key 'a'"):
        load_json_text('{"a": 1, "a": 2}')


def test_bom_is_accepted_and_latin1_is_not() -> None:
    assert load_json_bytes(b"\xef\xbb\xbf[1]") == [1]
    with pytest.raises(UntrustedInputError, match="offset 2"):
        load_json_bytes(b'["\xe9"]')


def test_bytes_limit_on_bytes_and_files(tmp_path: Path) -> None:
    with pytest.raises(UntrustedInputError, match="over the limit of 10 bytes"):
        load_json_bytes(b"[" + b" " * 20 + b"]", max_bytes=10)
    f = tmp_path / "a.json"
    f.write_bytes(b"[1, 2]")
    assert read_bounded(f, max_bytes=6) == b"[1, 2]"
    with pytest.raises(UntrustedInputError, match="7 bytes"):
        f.write_bytes(b"[1, 23]")
        read_bounded(f, max_bytes=6)
    with pytest.raises(FileNotFoundError):
        read_bounded(tmp_path / "missing.json")


def test_load_case_bytes_is_the_file_loader(paper_case_path: Path) -> None:
    raw = paper_case_path.read_bytes()
    assert load_case_bytes(raw) == validate_case(json.loads(raw))
    with pytest.raises(CaseValidationError) as info:
        load_case_bytes(b'{"a": NaN}')
    assert info.value.problems[0].field == "case"


# ------------------------------------------------------------------ fuzz
json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=12),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=12,
)


def _leaf_paths(x: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(x, dict):
        return [prefix] + [p for k, v in x.items() for p in _leaf_paths(v, (*prefix, k))]
    if isinstance(x, list):
        return [prefix] + [p for i, v in enumerate(x) for p in _leaf_paths(v, (*prefix, i))]
    return [prefix]


PATHS = [p for p in _leaf_paths(PAPER) if p]


def _replaced(path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    case = json.loads(json.dumps(PAPER))
    node = case
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return case


def _run_cli_on(raw: bytes) -> tuple[int, str, str]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "case.json"
        path.write_bytes(raw)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["kinematics", str(path), "--json"])
    return code, out.getvalue(), err.getvalue()


def _check_cli_contract(raw: bytes) -> int:
    code, out, err = _run_cli_on(raw)
    assert code in (0, 1, 2)
    assert "Traceback" not in err and "internal error" not in err, err

    def no_constants(name: str) -> Any:
        raise AssertionError(f"bare {name} in the output")

    data = json.loads(out, parse_constant=no_constants)  # strict JSON on stdout, always
    if code == 2:
        assert data["problems"] and err.count("error:") >= len(data["problems"])
    return code


@settings(max_examples=150)
@given(st.sampled_from(PATHS), json_values)
def test_fuzz_case_fields(path: tuple[Any, ...], value: Any) -> None:
    _check_cli_contract(json.dumps(_replaced(path, value)).encode())


@settings(max_examples=100)
@given(json_values)
def test_fuzz_whole_documents(value: Any) -> None:
    assert _check_cli_contract(json.dumps(value).encode()) == 2


@settings(max_examples=100)
@given(st.binary(max_size=300) | st.text(max_size=200).map(lambda s: s.encode("utf-8")))
def test_fuzz_bytes(raw: bytes) -> None:
    _check_cli_contract(raw)


@settings(max_examples=100)
@given(st.binary(min_size=1, max_size=8), st.integers(0, 600))
def test_fuzz_corrupted_paper_case(junk: bytes, at: int) -> None:
    raw = json.dumps(PAPER).encode()
    _check_cli_contract(raw[:at] + junk + raw[at + len(junk) :])


# ------------------------------------------------------ same verdict as the planner
BONE_AND_FRAGMENT = {
    **PAPER,
    "bone_cylinder": {
        "center_xy_mm": [0.0, 0.0],
        "radius_mm": 11.0,
        "z_min_mm": 420.0,
        "z_max_mm": 540.0,
        "safety_distance_mm": 0.5,
    },
    "fragment": {"radius_mm": 11.0, "length_mm": 60.0},
    "obstacles": [
        {"center_mm": [25.0, 25.0, 585.0], "radius_mm": 6.0},
        {"center_mm": [30.0, -20.0, 600.0], "radius_mm": 12.0, "safety_margin_mm": 1.0},
    ],
}


@settings(max_examples=60)
@given(
    st.tuples(*(st.floats(lo, hi) for lo, hi in ((-40, 50), (-40, 50), (500, 625)))),
    st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(-40, 40)),
)
def test_reachability_is_the_planners_state_validity(
    position_mm: tuple[float, float, float], euler_deg: tuple[float, float, float]
) -> None:
    case = json.loads(json.dumps(BONE_AND_FRAGMENT))
    case["start"] = {"position_mm": list(position_mm), "euler_deg": list(euler_deg)}
    spec = validate_case(case, reachability=False)
    validator = StateValidator(scene_from_case(spec))
    pose = spec.start.to_pose()
    planner_ok = validator.is_valid(pose)
    try:
        validate_case(case)
        accepted = True
    except CaseValidationError as err:
        accepted = False
        assert all(p.field.startswith("start") for p in err.problems)
    assert accepted == planner_ok  # the condition number is far below the bound here
    if not planner_ok:
        assert validator.reasons(pose)


def test_singularity_bound_equals_the_largest_certifiable_limit() -> None:
    from app.schemas.options import PlanOptions

    le = next(
        m.le for m in PlanOptions.model_fields["condition_number_max"].metadata if hasattr(m, "le")
    )
    assert le == CONDITION_NUMBER_SINGULAR


def test_problem_values_are_json_numbers_or_strings() -> None:
    case = json.loads(json.dumps(PAPER))
    case["start"]["position_mm"] = [0.0, 0.0, 600.0]
    case["goal"]["position_mm"] = [5.0, 5.0, 581.0]
    with pytest.raises(CaseValidationError) as info:
        validate_case(case)
    for p in info.value.problems:
        json.dumps(p.model_dump(), allow_nan=False)
        assert p.value is None or np.isfinite(p.value) or isinstance(p.value, str)
