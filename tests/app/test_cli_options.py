"""``hexaplan plan``'s flags are derived from PlanOptions: one declaration, the CLI and REST
validate identically."""

from __future__ import annotations

import argparse
import enum
import typing
from typing import Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt

from app.cli import build_parser
from app.commands.options_cli import add_model_arguments, flag_name, model_from_args
from app.commands.plan import MODEL_FLAGS_TITLE
from app.schemas import options as options_module
from app.schemas.options import PlannerName, PlanOptions
from planning import certify, schedule, trajectory
from planning.planners.registry import PLANNER_NAMES

NON_MODEL_FLAGS = {"-h", "--help", "--json", "--schedule-csv", "--force"}


def _plan_parser() -> argparse.ArgumentParser:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["plan"]


def test_every_field_has_a_flag_and_every_flag_a_field() -> None:
    plan = _plan_parser()
    group = next(g for g in plan._action_groups if g.title == MODEL_FLAGS_TITLE)
    model_flags = {s for a in group._group_actions for s in a.option_strings}
    # a boolean that defaults to true, or an optional one (unset: auto), is a
    # BooleanOptionalAction: --x and --no-x
    negated = {
        "--no-" + flag_name(name)[2:]
        for name, field in PlanOptions.model_fields.items()
        if field.default is True or (field.default is None and "bool" in str(field.annotation))
    }
    assert "--no-contact-optimisation" in negated
    assert model_flags == {flag_name(f) for f in PlanOptions.model_fields} | negated
    all_flags = {s for a in plan._actions for s in a.option_strings}
    assert all_flags - model_flags == NON_MODEL_FLAGS


def test_planner_names_equal_the_registry() -> None:
    assert typing.get_args(PlannerName) == PLANNER_NAMES


def test_hard_coded_defaults_equal_the_core_constants() -> None:
    pairs = {
        "DEFAULT_V_MAX_MM_S": trajectory.DEFAULT_V_MAX_MM_S,
        "DEFAULT_A_MAX_MM_S2": trajectory.DEFAULT_A_MAX_MM_S2,
        "DEFAULT_SAMPLE_RATE_HZ": schedule.DEFAULT_SAMPLE_RATE_HZ,
        "DEFAULT_RATE_MM_PER_DAY": schedule.DEFAULT_RATE_MM_PER_DAY,
        "DEFAULT_ADJUSTMENTS_PER_DAY": schedule.DEFAULT_ADJUSTMENTS_PER_DAY,
        "DEFAULT_GRADUATION_MM": schedule.DEFAULT_GRADUATION_MM,
        "DEFAULT_FK_TOLERANCE_MM": certify.DEFAULT_FK_TOLERANCE_MM,
        "DEFAULT_FK_TOLERANCE_DEG": certify.DEFAULT_FK_TOLERANCE_DEG,
        "DEFAULT_CONDITION_NUMBER_MAX": certify.DEFAULT_CONDITION_NUMBER_MAX,
        "DEFAULT_FIT": trajectory.FitKind.PIECEWISE.value,
    }
    for name, core in pairs.items():
        assert getattr(options_module, name) == core, name


def _parse(argv: list[str]) -> PlanOptions | list[dict[str, object]]:
    args = _plan_parser().parse_args(["case.json", *argv])
    model, problems = model_from_args(PlanOptions, args)
    return model if model is not None else problems


def test_flags_give_the_model_a_rest_body_gives() -> None:
    argv = ["--planner", "prm", "--seed", "7", "--schedule", "fixator", "--v-max-mm-s", "3.5"]
    argv += ["--adjustments-per-day", "2", "--raw", "--clearance-buffer-mm", "0.25"]
    body = {
        "planner": "prm",
        "seed": 7,
        "schedule": "fixator",
        "v_max_mm_s": 3.5,
        "adjustments_per_day": 2,
        "raw": True,
        "clearance_buffer_mm": 0.25,
    }
    assert _parse(argv) == PlanOptions.model_validate(body)
    assert _parse([]) == PlanOptions()


@pytest.mark.parametrize(
    ("argv", "field", "limit"),
    [
        (["--seed", "-1"], "--seed", 0),
        (["--adjustments-per-day", "5"], "--adjustments-per-day", 4),
        (["--graduation-mm", "-0.1"], "--graduation-mm", 0.0),
        (["--condition-number-max", "0.5"], "--condition-number-max", 1.0),
        (["--clearance-buffer-mm", "11"], "--clearance-buffer-mm", 10.0),
        (["--sample-rate-hz", "0"], "--sample-rate-hz", 0.0),
    ],
)
def test_bounds_come_from_the_model(argv: list[str], field: str, limit: float) -> None:
    problems = _parse(argv)
    assert isinstance(problems, list) and len(problems) == 1
    assert problems[0]["field"] == field and problems[0]["limit"] == limit


class Colour(enum.Enum):
    RED = "red"
    BLUE = "blue"


class Toy(BaseModel):
    """A model with every kind of field the derivation must handle."""

    model_config = ConfigDict(extra="forbid", strict=True)

    on: StrictBool = Field(True, description="a switch that defaults to on")
    off: StrictBool = Field(False, description="a switch that defaults to off")
    mode: Literal["a", "b"] = Field("a", description="a choice")
    level: Literal[1, 2, 3] | None = Field(None, description="an optional integer choice")
    count: typing.Annotated[StrictInt, Field(ge=1, le=5)] = Field(2, description="bounded int")
    gain: float | None = Field(None, gt=0.0, allow_inf_nan=False, description="optional > 0")
    colour: Colour = Field(Colour.RED, description="an enum")


def _toy(argv: list[str]) -> tuple[Toy | None, list[dict[str, object]]]:
    parser = argparse.ArgumentParser()
    flags = add_model_arguments(parser, Toy)
    assert flags == ["--on", "--off", "--mode", "--level", "--count", "--gain", "--colour"]
    return model_from_args(Toy, parser.parse_args(argv))


def test_generic_derivation() -> None:
    assert _toy([]) == (Toy(), [])
    model, _ = _toy(["--no-on", "--off", "--mode", "b", "--level", "3", "--count", "5"])
    assert model == Toy(on=False, off=True, mode="b", level=3, count=5)
    model, _ = _toy(["--gain", "0.5"])
    assert model is not None and model.gain == 0.5
    model, problems = _toy(["--count", "6"])
    assert model is None and problems[0]["field"] == "--count" and problems[0]["limit"] == 5
    model, problems = _toy(["--gain", "inf"])
    assert model is None and problems[0]["field"] == "--gain" and problems[0]["value"] == "inf"
    model, _ = _toy(["--colour", "blue"])
    assert model is not None and model.colour is Colour.BLUE
    for bad in (["--level", "4"], ["--colour", "green"]):
        with pytest.raises(SystemExit):
            _toy(bad)


def test_the_contact_optimisation_flag_is_three_valued() -> None:
    # unset: auto (None, the REST body's omitted or null); --x: true; --no-x: false
    unset, on, off = (
        _parse(argv) for argv in ([], ["--contact-optimisation"], ["--no-contact-optimisation"])
    )
    assert isinstance(unset, PlanOptions) and unset.contact_optimisation is None
    assert isinstance(on, PlanOptions) and on.contact_optimisation is True
    assert isinstance(off, PlanOptions) and off.contact_optimisation is False
    assert PlanOptions.model_validate({"contact_optimisation": None}) == unset
