"""``contact_optimisation`` (CLI ``--[no-]contact-optimisation``, REST body field) reaches the
post-processing: on sixdof_dock the default leans the fragment (shorter in the configuration
metric, more rotation), ``false`` keeps the local polish's path near the start-goal turn."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.schemas.case import validate_case
from app.schemas.options import PlanOptions
from app.services.cases import problem_from_case
from app.services.planning import plan_with_options
from planning.pipeline import PipelineSettings

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


@pytest.fixture(scope="module")
def dock():
    data = json.loads((SUITE / "sixdof_dock.json").read_text(encoding="utf-8"))
    return problem_from_case(validate_case(data["case"], reachability=False))


def test_contact_optimisation_option_reaches_the_post_processing(dock):
    assert PlanOptions().contact_optimisation is True
    assert PipelineSettings().contact is True
    on = plan_with_options(dock, PlanOptions(orientation="plan")).data
    off = plan_with_options(dock, PlanOptions(orientation="plan", contact_optimisation=False)).data
    assert on["status"] == off["status"] == "exact"
    # the optimised path: shorter translation, more rotation (the lean towards the bone)
    assert on["path_length_mm"] < off["path_length_mm"] - 2.0
    assert on["rotation_deg"] > off["rotation_deg"] + 15.0
    assert off["rotation_deg"] < 25.0  # near the 23.3 deg start-goal turn
    assert on["raw"]["path_length_mm"] == off["raw"]["path_length_mm"]  # same planner run


def test_contact_optimisation_is_a_strict_bool_of_the_options():
    with pytest.raises(ValueError):
        PlanOptions.model_validate({"contact_optimisation": "no"})
    assert (
        PlanOptions.model_validate({"contact_optimisation": False}).postprocessing().contact
        is False
    )
