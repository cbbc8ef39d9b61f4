"""``hexaplan plan`` with ``mesh_file``: an STL fragment plans and certifies like its cylinder."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import trimesh

from app.cli import main

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "mesh_fragment"


def _plan(path: Path, capsys) -> tuple[int, dict]:  # type: ignore[no-untyped-def]
    code = main(["plan", str(path), "--seed", "0", "--schedule", "robot", "--json"])
    return code, json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_stl_fragment_plans_and_certifies_close_to_the_cylinder(capsys) -> None:  # type: ignore[no-untyped-def]
    code_m, mesh = _plan(EXAMPLE / "paper_mesh_fragment.json", capsys)
    code_c, cyl = _plan(EXAMPLE / "paper_cylinder_fragment.json", capsys)
    assert code_m == 0 and code_c == 0
    for d in (mesh, cyl):
        assert d["status"] == "exact" and d["certificate"]["passed"] is True
    # the 48-gon prism lies inside the 5 mm cylinder: the same problem up to 0.01 mm
    assert abs(mesh["path_length_mm"] - cyl["path_length_mm"]) <= 0.02 * cyl["path_length_mm"]
    margins = {c["name"]: c["worst_margin"] for c in mesh["certificate"]["conditions"]}
    assert margins["obstacle_clearance"] >= 0.0


def test_missing_or_broken_mesh_file_is_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    case = json.loads((EXAMPLE / "paper_mesh_fragment.json").read_text())
    path = tmp_path / "case.json"
    path.write_text(json.dumps(case))
    assert main(["plan", str(path), "--json"]) == 2  # fragment_small.stl is not beside it
    err = json.loads(capsys.readouterr().out)
    assert err["problems"][0]["field"] == "fragment.mesh_file"
    holed = trimesh.load(EXAMPLE / "fragment_small.stl")
    holed.update_faces([i > 0 for i in range(len(holed.faces))])
    (tmp_path / "fragment_small.stl").write_bytes(holed.export(file_type="stl"))
    assert main(["plan", str(path), "--json"]) == 2
    problem = json.loads(capsys.readouterr().out)["problems"][0]
    assert problem["field"] == "fragment.mesh_file" and "watertight" in problem["message"]
    shutil.copy(EXAMPLE / "fragment_small.stl", tmp_path / "fragment_small.stl")
    assert main(["kinematics", str(path), "--json"]) == 0
