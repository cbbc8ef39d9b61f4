"""Strut sizes: each strut is mounted in a size; leaving its range means a swap, flagged on
the right day with the right size, and the certificate holds the active size's limits."""

from __future__ import annotations

import csv
import dataclasses
import io

import numpy as np
import pytest
from test_structures_at_risk import SCENE, straight_path

from planning.certify import CertificateLimits, certify_trajectory
from planning.errors import InvalidInputError
from planning.robot import StrutSize, choose_strut_sizes, rod_lengths_mm
from planning.scene import PlanningProblem, Scene
from planning.schedule import FixatorSettings, fixator_schedule
from planning.smoothing import SmoothPath
from planning.trajectory import fit_trajectory

SHORT = StrutSize("short", 600.0, 686.0, colour="blue")
LONG = StrutSize("long", 684.0, 760.0, 1.0, "green")  # its scale reads in whole mm
G = SCENE.geometry


def sized_scene(path: SmoothPath, *sizes: StrutSize) -> Scene:
    ends = [path.start, path.goal]
    lengths = rod_lengths_mm(
        G, np.stack([p.position_mm for p in ends]), np.stack([p.rotation for p in ends])
    )
    active = choose_strut_sizes(sizes, lengths[0], lengths[1])
    return dataclasses.replace(
        SCENE, geometry=dataclasses.replace(G, strut_sizes=sizes, strut_active_sizes=active)
    )


@pytest.fixture(scope="module")
def lengthening() -> SmoothPath:
    """6 mm of lengthening: every strut goes from about 683 mm to 688.4 mm."""
    return straight_path(6.0, 0.0)


def test_a_strut_leaving_its_size_is_swapped_on_the_day_it_would_leave(
    lengthening: SmoothPath,
) -> None:
    scene = sized_scene(lengthening, SHORT, LONG)
    assert scene.geometry.strut_active_sizes == (0,) * 6  # start ~683 mm: short, the smallest
    cfg = FixatorSettings()
    sch = fixator_schedule(scene, lengthening, cfg)
    assert sch.passed, (sch.failure, sch.notes)
    assert sch.start_strut_sizes == ("short",) * 6
    assert {w.strut for w in sch.swaps} == set(range(1, 7))  # every strut ends at 688.4 mm
    prev = sch.start_strut_lengths_mm.copy()
    swapped: set[int] = set()
    for st in sch.sessions:
        for w in st.swaps:
            i = w.strut - 1
            assert (w.from_size, w.to_size) == ("short", "long")
            assert (w.day, w.session) == (st.day, st.session)
            assert w.length_mm == pytest.approx(prev[i])  # swapped at the reading it had
            assert SHORT.contains(prev[i]) and LONG.contains(prev[i])
            # the right day: the first session that takes the strut to its size's end
            assert st.readings_mm[i] >= SHORT.length_max_mm - cfg.resolution_mm
            swapped.add(i)
        for i in range(6):
            if i not in swapped:  # before its swap a strut stays clear of short's end
                assert st.readings_mm[i] < SHORT.length_max_mm - cfg.resolution_mm
                assert st.strut_sizes[i] == "short"
            else:
                assert st.strut_sizes[i] == "long"
                assert st.readings_mm[i] == pytest.approx(round(st.readings_mm[i]))  # 1 mm scale
        prev = st.readings_mm.copy()
    # the per-move checks held the active size's range: no reading outside it
    assert sch.state_worst_margins["rod_length"] >= 0.0 and not sch.flags
    js = sch.as_dict()
    rows = js["rows"]
    assert isinstance(rows, list)
    assert rows[0]["strut_sizes"] == ["short"] * 6 and rows[0]["swap"] == []
    first = next(r for r in rows if r["swap"])
    assert {"strut", "from", "to"} <= set(first["swap"][0])
    assert any(f.startswith("swap strut") for f in first["flags"])
    table = list(csv.DictReader(io.StringIO(sch.to_csv())))
    swap_cells = [r["swap"] for r in table if r["swap"]]
    assert sorted(" ".join(swap_cells).split()) == sorted(f"{i}:short>long" for i in range(1, 7))
    assert table[-1]["strut_sizes"] == " ".join(f"{i}:long" for i in range(1, 7))


def test_no_size_to_swap_to_fails_naming_the_strut_and_day(lengthening: SmoothPath) -> None:
    gap = StrutSize("long", 687.0, 760.0)  # nothing holds 686-687 mm
    sch = fixator_schedule(sized_scene(lengthening, SHORT, gap), lengthening)
    assert not sch.passed and sch.failure is not None
    assert sch.failure.conditions == ("strut_size",)
    assert f"strut {sch.failure.strut}" in sch.failure.message
    assert f"day {sch.failure.day}" in sch.failure.message
    assert "no declared size holds both" in sch.failure.message


def _robot_trajectory(path: SmoothPath):  # type: ignore[no-untyped-def]
    d = path.dense(0.1)
    u, pos, rot = path.at_arc_length(np.linspace(0, 1, 60))
    return fit_trajectory(np.interp(u, d.u, d.s_pose_mm), rod_lengths_mm(G, pos, rot)), d


def test_certificate_refuses_a_trajectory_beyond_the_active_size(lengthening: SmoothPath) -> None:
    scene = sized_scene(lengthening, SHORT, LONG)
    traj, dense = _robot_trajectory(lengthening)
    limits = CertificateLimits(v_max_mm_s=2.0, a_max_mm_s2=1.0)
    sized = PlanningProblem(scene, lengthening.start, lengthening.goal)
    cert = certify_trajectory(sized, traj, dense.positions_mm, dense.rotations, limits)
    rod = cert.condition("rod_length")
    assert not cert.passed and not rod.passed
    goal_len = rod_lengths_mm(G, lengthening.goal.position_mm, lengthening.goal.rotation)[0]
    assert rod.worst_margin == pytest.approx(SHORT.length_max_mm - goal_len.max(), abs=1e-3)
    # the same motion with every strut free in the overall range passes that condition
    free = PlanningProblem(
        dataclasses.replace(scene, geometry=scene.geometry.any_size()),
        lengthening.start,
        lengthening.goal,
    )
    ok = certify_trajectory(free, traj, dense.positions_mm, dense.rotations, limits)
    assert ok.condition("rod_length").passed


def test_choose_strut_sizes_declared_smallest_and_refusals() -> None:
    start = np.full(6, 683.0)
    assert choose_strut_sizes((LONG, SHORT), start, np.full(6, 685.0)) == (1,) * 6
    assert choose_strut_sizes((SHORT, LONG), start, np.full(6, 700.0)) == (0,) * 6
    start[2] = 700.0  # only long holds it
    assert choose_strut_sizes((SHORT, LONG), start)[2] == 1
    with pytest.raises(InvalidInputError, match=r"strut 3 length 700.00 mm .* declared size"):
        choose_strut_sizes((SHORT, LONG), start, declared=(None, None, 0, None, None, None))
    with pytest.raises(InvalidInputError, match=r"strut 1 length 590\.00 mm at the start fits no"):
        choose_strut_sizes((SHORT, LONG), np.full(6, 590.0))
    with pytest.raises(InvalidInputError, match="length_min_mm < length_max_mm"):
        StrutSize("bad", 700.0, 600.0)
    with pytest.raises(InvalidInputError, match="strut_active_sizes"):
        dataclasses.replace(G, strut_sizes=(SHORT,), strut_active_sizes=(0, 0, 0))
    lo, hi = dataclasses.replace(
        G, strut_sizes=(SHORT, LONG), strut_active_sizes=(0, 1, 0, 1, 0, 1)
    ).rod_length_limits_mm
    assert lo.tolist() == [600.0, 684.0] * 3 and hi.tolist() == [686.0, 760.0] * 3
