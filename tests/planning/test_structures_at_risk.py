"""Structures at risk pace the fixator prescription alongside the fragment's own rate.

A nerve on the fragment, or a vessel in the soft tissue that follows the fragment by a
weight, may not travel faster than its rate (mm/day), measured like the fragment's rate
over every checked single-strut state of the day.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planning.certify import scene_state_margins
from planning.errors import InvalidInputError
from planning.fixator import TrackedPoints
from planning.pose import Pose, interpolate
from planning.robot import default_geometry, forward_kinematics
from planning.scene import Box, Scene
from planning.schedule import FixatorSchedule, FixatorSettings, fixator_schedule
from planning.smoothing import SmoothPath, smooth_path
from planning.treatment import StructureAtRisk, Treatment

SCENE = Scene(
    workspace=Box([-40.0, -40.0, 540.0], [40.0, 40.0, 640.0]), geometry=default_geometry()
)
NERVE = StructureAtRisk("peroneal nerve", [40.0, 0.0, -30.0], 0.5)  # on the fragment
VESSEL = StructureAtRisk("vessel", [0.0, 40.0, 585.0], 0.3, "soft_tissue", 0.5)


def straight_path(dz_mm: float, turn_deg: float) -> SmoothPath:
    """A lengthening of ``dz_mm`` with a ``turn_deg`` derotation, no obstacle."""
    start = Pose.from_euler_deg([1.0, 0.0, 596.0 - dz_mm], [turn_deg, 0.0, 0.0])
    goal = Pose.from_euler_deg([0.0, 0.0, 596.0], [0.0, 0.0, 0.0])
    pts = np.array([start.position_mm, goal.position_mm])
    _, rots = interpolate(start, goal, np.array([0.0, 1.0]))
    return smooth_path(start, goal, pts, rots, scene_state_margins(SCENE)).path


def with_structures(*structures: StructureAtRisk) -> Scene:
    return dataclasses.replace(SCENE, treatment=Treatment(structures_at_risk=structures))


def resimulate_point_travel(
    sch: FixatorSchedule, path: SmoothPath, structure: StructureAtRisk, step_mm: float = 0.01
) -> dict[int, float]:
    """Independent re-simulation: FK every ``step_mm`` of each prescribed strut turn, in
    order; the structure point's travel (soft tissue: weight x the coinciding fragment
    point's) summed per day."""
    g = SCENE.geometry
    p0, r0 = path.start.position_mm, path.start.rotation
    if structure.location == "fragment":
        local = np.asarray(structure.point_mm)
    else:
        local = r0.T @ (np.asarray(structure.point_mm) - p0)
    q = sch.start_strut_lengths_mm.copy()
    p, r = p0, r0
    x = p + r @ local
    out: dict[int, float] = {}
    for s in sch.sessions:
        for mv in s.moves:
            i = mv.strut - 1
            n = max(2, math.ceil(abs(mv.reading_mm - q[i]) / step_mm) + 1)
            for li in np.linspace(q[i], mv.reading_mm, n)[1:]:
                qq = q.copy()
                qq[i] = li
                fk = forward_kinematics(g, qq, p, r)
                assert fk.converged[0]
                p, r = fk.position_mm[0], fk.rotation[0]
                x_new = p + r @ local
                out[s.day] = out.get(s.day, 0.0) + structure.weight * float(
                    np.linalg.norm(x_new - x)
                )
                x = x_new
            q[i] = mv.reading_mm
    return out


def test_a_nerve_lengthens_the_schedule_by_what_its_rate_requires() -> None:
    """Days with the nerve / days without = (nerve travel / its rate) / (fragment travel /
    its rate), within one day: the duration is set by whichever limit needs more days.
    Continuous readings (graduation 0) so that both schedules pace equally finely."""
    path = straight_path(2.0, 1.0)
    cfg = FixatorSettings(graduation_mm=0.0, resolution_mm=0.2, strut_step_mm=0.2)
    plain = fixator_schedule(SCENE, path, cfg)
    slow = fixator_schedule(with_structures(NERVE), path, cfg)
    assert plain.passed and slow.passed, (plain.notes, slow.notes)
    assert plain.duration_set_by == "fragment at 1 mm/day"
    assert slow.duration_set_by == "structure 'peroneal nerve' at 0.5 mm/day"
    fragment_days = float(np.sum(plain.day_travel_mm)) / cfg.rate_mm_per_day
    nerve_days = float(np.sum(slow.day_point_travel_mm[:, 0])) / NERVE.rate_mm_per_day
    expected = plain.total_days * nerve_days / fragment_days
    assert slow.total_days > plain.total_days
    assert abs(slow.total_days - expected) <= 1.0, (slow.total_days, expected)
    assert np.max(slow.day_point_travel_mm[:, 0]) <= NERVE.rate_mm_per_day + 1e-9
    js = slow.as_dict()
    assert js["duration_set_by"] == "structure 'peroneal nerve' at 0.5 mm/day"
    rows = js["rows"]
    assert isinstance(rows, list)
    assert {r["limit"] for r in rows[1:]} <= {lim.label for lim in slow.limits}
    assert rows[1]["structure_travel_mm"][0] > 0.0


def test_soft_tissue_vessel_rate_holds_strut_by_strut_at_the_default_scale() -> None:
    """Default 0.5 mm graduation: the vessel (soft tissue, weight 0.5, 0.3 mm/day) sets the
    duration, and an independent FK re-simulation of the prescribed turns confirms its
    daily travel stays within the rate (polyline on 0.01 mm strut steps: within 1e-3 mm
    of the schedule's own figure)."""
    path = straight_path(3.0, 1.0)
    plain = fixator_schedule(SCENE, path)
    sch = fixator_schedule(with_structures(VESSEL), path)
    assert plain.passed and sch.passed, sch.notes
    assert sch.total_days > plain.total_days
    assert sch.duration_set_by == VESSEL.label
    travel = resimulate_point_travel(sch, path, VESSEL)
    for day, mm in travel.items():
        assert mm <= VESSEL.rate_mm_per_day + 1e-3, (day, mm)
        assert mm == pytest.approx(sch.day_point_travel_mm[day - 1, 0], abs=1e-3)
    assert sch.max_day_travel_mm <= 1.0


@settings(max_examples=40, deadline=None)
@given(
    w=st.floats(0.0, 1.0),
    x=st.lists(st.floats(-50.0, 50.0), min_size=3, max_size=3),
    seed=st.integers(0, 2**32 - 1),
)
def test_soft_tissue_travel_is_weight_times_the_coinciding_fragment_point(
    w: float, x: list[float], seed: int
) -> None:
    """x(t) = x0 + w (T(t) x0 - x0): along any rigid motion its path length is w times that
    of the fragment point coinciding with it at the start."""
    rng = np.random.default_rng(seed)
    p0, r0 = np.array([1.0, 2.0, 590.0]), Pose.from_euler_deg([0, 0, 0], [5.0, -3.0, 2.0]).rotation
    tissue = StructureAtRisk("v", x, 1.0, "soft_tissue", w)
    local = tissue.platform_point_mm(p0, r0)
    assert np.allclose(p0 + r0 @ local, x)
    eul = np.cumsum(rng.normal(0.0, 1.0, (20, 3)), axis=0)
    poses = [Pose.from_euler_deg(p0 + rng.normal(0, 1, 3), e) for e in eul]
    pos = np.stack([p0] + [q.position_mm for q in poses])
    rot = np.stack([r0] + [q.rotation for q in poses])
    tracked = TrackedPoints(local[None, :], np.array([w]))
    x0 = np.asarray(x)
    direct = x0 + w * (pos + np.einsum("nij,j->ni", rot, local) - x0)  # the model itself
    expect = float(np.sum(np.linalg.norm(np.diff(direct, axis=0), axis=1)))
    assert tracked.travel_mm(pos, rot)[0] == pytest.approx(expect, rel=1e-9, abs=1e-9)


def test_first_order_point_rates_match_a_finite_difference() -> None:
    """``TrackedPoints.rates_mm``: travel per mm of each strut, from the inverse Jacobian,
    equals the FK displacement of a small single-strut change (first order)."""
    from planning.robot import jacobian, rod_lengths_mm

    g = SCENE.geometry
    p, r = np.array([1.0, 0.0, 594.0]), Pose.from_euler_deg([0, 0, 0], [1.0, 0.0, 0.0]).rotation
    tracked = TrackedPoints(np.array([[40.0, 0.0, -30.0], [0.0, 0.0, 0.0]]), np.array([1.0, 0.5]))
    rates = tracked.rates_mm(np.linalg.inv(jacobian(g, p, r)[0]), r)
    q = rod_lengths_mm(g, p, r)[0]
    h = 1e-4
    for i in range(6):
        qq = q.copy()
        qq[i] += h
        fk = forward_kinematics(g, qq, p, r)
        pos = np.stack([p, fk.position_mm[0]])
        rot = np.stack([r, fk.rotation[0]])
        assert tracked.travel_mm(pos, rot) / h == pytest.approx(rates[:, i], rel=1e-3)


def test_structures_are_validated() -> None:
    with pytest.raises(InvalidInputError, match="rate_mm_per_day"):
        StructureAtRisk("n", [0, 0, 0], 0.0)
    with pytest.raises(InvalidInputError, match="weight"):
        StructureAtRisk("n", [0, 0, 0], 1.0, "soft_tissue", 1.5)
    with pytest.raises(InvalidInputError, match="on the fragment"):
        StructureAtRisk("n", [0, 0, 0], 1.0, "fragment", 0.5)
    with pytest.raises(InvalidInputError, match="distinct"):
        Treatment(structures_at_risk=(NERVE, NERVE))
    with pytest.raises(InvalidInputError, match="six"):
        Treatment(strut_colours=("red",))


def test_a_structure_slower_than_one_graduation_is_named_as_what_stops_the_schedule() -> None:
    """A structure whose rate is below what one graduation of the strut the path needs
    moves it: the refusal names that strut and that structure (it named the cheapest
    strut's figures, all within the limits, on clinical_risk)."""
    path = straight_path(2.0, 1.0)
    crawl = StructureAtRisk("peroneal nerve", [40.0, 0.0, -30.0], 0.05)
    sch = fixator_schedule(with_structures(crawl), path, FixatorSettings())
    assert not sch.passed
    (note,) = sch.notes
    m = re.search(
        r"changes strut (\d) by ([0-9.]+) mm, which alone moves structure 'peroneal nerve' "
        r"about ([0-9.]+) mm \(its limit 0.05 mm a day\); a finer graduation",
        note,
    )
    assert m is not None, note
    assert float(m.group(3)) > 0.05
