"""``hexaplan bench --suite DIR`` end to end, and its refusals."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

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
    assert "best known" not in text  # neither file has a best_known_mm
    data = json.loads(out.read_text())
    assert [s["name"] for s in data["scenarios"]] == ["narrow_gap", "offset_sphere"]
    assert data["best_known_rows"] == [] and not any(r["below_best_known"] for r in data["runs"])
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


def _with_best_known(src: Path, dst: Path, factor: float) -> float:
    data = json.loads(src.read_text(encoding="utf-8"))
    suite = data["suite"]
    best = factor * suite["lower_mm"]
    suite["best_known_mm"] = best
    suite["upper_mm"] = max(suite["upper_mm"], best)
    dst.write_text(json.dumps(data), encoding="utf-8")
    return best


def test_bench_suite_ratios_against_a_best_known_length(tmp_path, capsys):
    """A scenario with ``best_known_mm`` gets its ratios beside the lower bound's; a path
    below the best known is flagged apart (not an error), one below the lower bound too."""
    d = tmp_path / "suite"
    d.mkdir()
    # far above every path: every run is below it (the best known is "not optimal")
    high = _with_best_known(SUITE / "offset_sphere.json", d / "offset_sphere.json", 1.05)
    # at the optimum itself: no valid path is below it
    _with_best_known(SUITE / "narrow_gap.json", d / "narrow_gap.json", 1.0)
    out = tmp_path / "out.json"
    args = ["bench", "--suite", str(d), "--repetitions", "2", "--planners", "improved-rrt-star"]
    code = main([*args, "--no-ompl", "--workers", "1", "--quiet", "--json", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "Against the best known path" in text
    # beside the lower bound's rows, before the targets
    assert text.index("offset_sphere: optimum") < text.index("Against the best known")
    assert text.index("Against the best known") < text.index("Targets (issue 7")
    assert f"offset_sphere: best known {high:.5f} mm" in text
    assert "below best known x2 (it is not optimal)" in text
    assert "paths below a best known length: 2" in text
    assert "paths below a lower bound: 0" in text
    data = json.loads(out.read_text())
    best = {s["name"]: s["best_known_mm"] for s in data["scenarios"]}
    assert best["offset_sphere"] == pytest.approx(high)
    rows = {r["scenario"]: r for r in data["best_known_rows"]}
    lower = {r["scenario"]: r for r in data["rows"]}
    # the same lengths, divided by the best known instead of the lower bound
    for name, r in rows.items():
        scale = lower[name]["reference_mm"] / r["best_known_mm"]
        assert r["mean_ratio"] == pytest.approx(lower[name]["mean_ratio"] * scale)
        assert r["max_raw_ratio"] == pytest.approx(lower[name]["max_raw_ratio"] * scale)
    assert rows["offset_sphere"]["below_best_known"] == 2 and rows["offset_sphere"]["max_ratio"] < 1
    assert rows["narrow_gap"]["below_best_known"] == 0 and rows["narrow_gap"]["mean_ratio"] >= 1
    runs = data["runs"]
    assert all(r["below_best_known"] for r in runs if r["scenario"] == "offset_sphere")
    assert not any(
        r["below_best_known"] or r["below_lower_bound"]
        for r in runs
        if r["scenario"] == "narrow_gap"
    )


def test_best_known_outside_the_bracket_is_refused(tmp_path):
    from app.commands.bench_suite import ScenarioError, load_scenario

    data = json.loads((SUITE / "offset_sphere.json").read_text(encoding="utf-8"))
    data["suite"]["best_known_mm"] = 0.99 * data["suite"]["lower_mm"]
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(ScenarioError, match="best_known_mm"):
        load_scenario(p)
