"""The prescription CSV a clinician downloads (CLI --schedule-csv, REST format=csv) is the
strut-by-strut prescription: the same text as planning's FixatorSchedule.to_csv()."""

from __future__ import annotations

import csv
import io

from motion_paths import detour, paper_problem

from app.reports import schedule_csv_text
from app.services.motion import MotionOptions, motion_result_json, run_motion

PROBLEM = paper_problem()


def test_fixator_csv_from_json_is_the_prescription_with_strut_order() -> None:
    pts, rots = detour(PROBLEM, 9.5)
    opts = MotionOptions(schedule="fixator", compare_fits=False)
    result = run_motion(PROBLEM, pts, rots, opts)
    assert result.fixator is not None and result.fixator.passed
    data = motion_result_json(PROBLEM, result, opts)
    text = schedule_csv_text(data["schedule"])
    assert text == result.fixator.to_csv()
    rows = list(csv.DictReader(io.StringIO(text or "")))
    assert rows[0]["day"] == "0" and rows[0]["flag"].startswith("start")
    assert len(rows) == result.fixator.total_days * opts.adjustments_per_day + 1
    for row in rows[1:]:
        order = row["order"].split("-") if row["order"] else []
        assert sorted(order) == sorted(set(order)) and set(order) <= set("123456")
        assert row["order"] or "hold" in row["flag"]
        assert float(row["travel_mm"]) <= opts.rate_mm_per_day + 1e-9
