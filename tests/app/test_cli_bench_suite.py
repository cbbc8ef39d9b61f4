"""``hexaplan bench --suite DIR`` end to end, and its refusals."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

from app.cli import main

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


def test_bench_suite_json_and_csv(tmp_path, capsys):
    d = tmp_path / "suite"
    d.mkdir()
    for name in ("offset_sphere", "narrow_gap"):
        shutil.copy(SUITE / f"{name}.json", d)
    out = tmp_path / "out.json"
    code = main(
        [
            "bench",
            "--suite",
            str(d),
            "--repetitions",
            "2",
            "--planners",
            "improved-rrt-star",
            "--no-ompl",
            "--workers",
            "1",
            "--quiet",
            "--json",
            str(out),
        ]
    )
    text = capsys.readouterr().out
    assert code == 0
    assert "offset_sphere: optimum 40.63248 mm" in text and "narrow_gap: optimum" in text
    assert "paths below a lower bound: 0" in text
    data = json.loads(out.read_text())
    assert [s["name"] for s in data["scenarios"]] == ["narrow_gap", "offset_sphere"]
    assert {r["scenario"] for r in data["rows"]} == {"narrow_gap", "offset_sphere"}
    assert len(data["runs"]) == 4 and not any(r["below_lower_bound"] for r in data["runs"])
    for row in data["rows"]:
        assert row["success_rate"] == 1.0 and row["mean_ratio"] >= 1.0
    rows = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert len(rows) == 2 and "max_ratio" in rows[0]


def test_bench_needs_exactly_one_of_case_or_suite(tmp_path, capsys, paper_case_path):
    assert main(["bench"]) == 2
    assert main(["bench", str(paper_case_path), "--suite", str(SUITE)]) == 2
    assert "either CASE.json or --suite" in capsys.readouterr().err
    assert main(["bench", "--suite", str(tmp_path)]) == 2
    assert "no *.json scenario files" in capsys.readouterr().err
    (tmp_path / "x.json").write_text('{"case": {}}')
    assert main(["bench", "--suite", str(tmp_path)]) == 2
    assert "x.json" in capsys.readouterr().err
