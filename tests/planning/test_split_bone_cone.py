"""The split fragment-bone cone of the motion check (:meth:`MotionValidator._cones`).

The fragment's near part (its first radius of length from the reference point) moves by
a lever of ``hypot(r, r)`` instead of the whole fragment's ``hypot(length, r)``; the far
part is held by its own clearance bound, margins column 12
(:meth:`StateValidator._far_bone_column`, from
:func:`planning.collision.cylinder_zcylinder_separation_lower_mm`). These tests hold the
bound below the truth, the column to its promises, and the motion rule to a superset of
the whole-fragment rule that is clear at dense samples and costs fewer states.
"""

from __future__ import annotations

from dataclasses import replace
from itertools import pairwise
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from tilt_support import dense_ok, on_curve

from app.commands.bench_suite import load_scenario
from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning import validity
from planning.collision import (
    cylinder_cylinder_clearance_mm,
    cylinder_zcylinder_separation_lower_mm,
    point_cylinder_clearance_mm,
)
from planning.planners.base import CommonConfig, Context
from planning.scene import docking_problem
from planning.validity import MARGIN_COLUMNS, NEAR_PART_RADII, StateValidator, margins_ok

ROOT = Path(__file__).resolve().parents[2]
SUITE = ROOT / "benchmarks" / "suite"
TILT = load_scenario(SUITE / "sixdof_tilt.json").problem
DOCK = load_scenario(SUITE / "sixdof_dock.json").problem
BONE0 = np.array([0.0, 0.0, 0.0])
BONE1 = np.array([0.0, 0.0, 100.0])
R_BONE = 10.0
COL6 = MARGIN_COLUMNS.index("bone_clearance_mm")
COL12 = MARGIN_COLUMNS.index("fragment_far_bone_clearance_mm")


def _surface_samples(a0: np.ndarray, a1: np.ndarray, radius: float, n: int = 64) -> np.ndarray:
    """``(M, 3)`` points on the surface of one cylinder: rims, lateral lines, end discs."""
    u = (a1 - a0) / np.linalg.norm(a1 - a0)
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    phi = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    t = np.linspace(0.0, 1.0, 17)
    lateral = (a0 + t[:, None, None] * (a1 - a0) + radius * ring[None]).reshape(-1, 3)
    rad = np.linspace(0.0, 1.0, 9)
    discs = [(c + radius * rad[:, None, None] * ring[None]).reshape(-1, 3) for c in (a0, a1)]
    return np.concatenate([lateral, *discs])


@settings(max_examples=60, deadline=None)
@given(
    centre=st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(-70, 170)),
    theta=st.floats(0.0, np.pi),
    phi=st.floats(0.0, 2.0 * np.pi),
    length=st.floats(2.0, 60.0),
    radius=st.floats(1.0, 12.0),
)
def test_separation_bound_is_below_the_distance(centre, theta, phi, length, radius):
    u = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    a0 = np.asarray(centre) - 0.5 * length * u
    a1 = a0 + length * u
    lower = float(
        cylinder_zcylinder_separation_lower_mm(
            a0[None], a1[None], radius, (0.0, 0.0), 0.0, 100.0, R_BONE
        )[0]
    )
    # the bone's exact signed distance at points of the fragment's surface: their
    # minimum is at least the signed clearance (an upper bound of the distance when
    # apart; a point inside the bone shows they overlap)
    sdf = point_cylinder_clearance_mm(_surface_samples(a0, a1, radius), BONE0, BONE1, R_BONE)
    assert lower <= float(sdf.min()) + 1e-9
    if sdf.min() < 0.0:
        assert lower <= 1e-9
    exact, _ = cylinder_cylinder_clearance_mm(a0[None], a1[None], radius, BONE0, BONE1, R_BONE)
    if exact[0] > 0.0:  # apart: the bracket's lower bound is the distance
        assert lower <= float(exact[0]) + 1e-9


def test_separation_bound_is_exact_below_and_beside_the_bone():
    # coaxial below the bone's lower face, tilted: the gap to the face plane
    for tilt in (0.0, 0.3, 0.7):
        u = np.array([0.0, np.sin(tilt), -np.cos(tilt)])
        a0 = np.array([0.0, 0.0, -2.5])
        a1 = a0 + 40.0 * u
        top = -2.5 + 8.0 * np.sin(tilt)  # the highest rim point
        got = cylinder_zcylinder_separation_lower_mm(
            a0[None], a1[None], 8.0, (0.0, 0.0), 0.0, 100.0, R_BONE
        )
        np.testing.assert_allclose(got, [0.0 - top], atol=1e-12)
    # parallel, beside the bone: the lateral gap
    a0 = np.array([[23.0, 0.0, 10.0]])
    got = cylinder_zcylinder_separation_lower_mm(
        a0, a0 + np.array([0.0, 0.0, 50.0]), 8.0, (0.0, 0.0), 0.0, 100.0, R_BONE
    )
    np.testing.assert_allclose(got, [23.0 - 8.0 - R_BONE], atol=1e-12)


def _states(problem, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` poses in (and a little around) the workspace, rotations up to ~45 deg."""
    rng = np.random.default_rng(seed)
    lo = np.asarray(problem.scene.workspace.low_mm) - 5.0
    hi = np.asarray(problem.scene.workspace.high_mm) + 5.0
    p = rng.uniform(lo, hi, size=(n, 3))
    v = rng.normal(size=(n, 3))
    v *= rng.uniform(0.0, 0.8, size=(n, 1)) / np.linalg.norm(v, axis=1, keepdims=True)
    from scipy.spatial.transform import Rotation

    return p, Rotation.from_rotvec(v).as_matrix()


def _with_bone_margin(problem):
    scene = problem.scene
    assert scene.bone is not None
    scene = replace(scene, bone=replace(scene.bone, safety_distance_mm=0.5))
    return docking_problem(scene, problem.start, problem.goal)


def test_far_part_column_bounds_the_far_part_and_never_undercuts_column_6():
    for problem in (TILT, DOCK, _with_bone_margin(DOCK)):
        sv = StateValidator(problem.scene)
        f, b = problem.scene.fragment, problem.scene.bone
        assert f is not None and b is not None
        assert sv.near_part_mm == NEAR_PART_RADII * f.radius_mm
        p, r = _states(problem, 400, seed=3)
        m = sv.margins(p, r)
        assert (m[:, COL12] >= m[:, COL6]).all()
        # the far part's own exact clearance (independent bracket, every pair refined),
        # offsets taken off as in column 6
        taper = (
            sv._bone_sd
            if sv._docks is None
            else np.minimum(
                sv._bone_sd, 0.5 * np.linalg.norm(p[:, None] - sv._docks[None], axis=-1).min(axis=1)
            )
        )
        _, upper = cylinder_cylinder_clearance_mm(
            p - sv.near_part_mm * r[:, :, 2],
            p - f.length_mm * r[:, :, 2],
            f.radius_mm,
            sv._bone_b0,
            sv._bone_b1,
            b.radius_mm,
        )
        far_upper = upper - taper - f.safety_distance_mm + sv.contact_tolerance_mm
        apart = upper > 0.0
        assert (m[apart, COL12] <= far_upper[apart] + 1e-9).all()
        # and it is worth having: well above column 6 on some states near the bone
        near = (m[:, COL6] > 0.0) & (m[:, COL6] < 5.0)
        assert near.any() and (m[near, COL12] > m[near, COL6] + 1.0).any()
        # column 12 adds no condition: validity as before
        assert (margins_ok(m) == margins_ok(np.delete(m, COL12, axis=1))).all()


def test_mesh_fragment_has_no_split():
    problem = problem_from_case(load_case(ROOT / "examples" / "mesh_fragment" / "case.json"))
    sv = StateValidator(problem.scene)
    assert sv.near_part_mm is None


def _ctx(split: bool = True) -> Context:
    ctx = Context(TILT, CommonConfig(), "plan")
    if not split:  # the whole-fragment cone (before the split)
        ctx.validator.states.near_part_mm = None
    return ctx


def test_split_cone_checks_near_contact_turning_with_fewer_states(monkeypatch):
    monkeypatch.setattr(validity, "HALVING_LEVELS", 1)  # the recursion level by level
    # chords of the contact curve 0.02 - 0.6 mm under the face: both rules accept them
    # (by halving their grid steps near contact), the split one with fewer states
    # (measured: 588 vs 1164 at 0.02 mm, 106 vs 300 at 0.1, 34 vs 84 at 0.6)
    for below in (0.02, 0.1, 0.6):
        x = on_curve(np.linspace(0.5, 6.5, 13), below)
        split, whole = _ctx(), _ctx(split=False)
        assert whole.motions_valid(x[:-1], x[1:]).all()
        assert split.motions_valid(x[:-1], x[1:]).all()
        assert split.validator.states_checked < whole.validator.states_checked
        assert all(dense_ok(split, a, b) for a, b in pairwise(x))


@settings(max_examples=40, deadline=None)
@given(
    u0=st.floats(0.0, 6.9),
    du=st.floats(-3.0, 3.0),
    below0=st.floats(-0.02, 0.6),
    below1=st.floats(-0.02, 0.6),
    y=st.floats(-0.9, 0.9),
)
def test_split_cone_accepts_a_superset_soundly(u0, du, below0, below1, y):
    a = on_curve(np.array([u0]), below0, y)[0]
    b = on_curve(np.array([min(max(u0 + du, 0.0), 6.98)]), below1, y)[0]
    got = bool(_ctx().motions_valid(a, b)[0])
    want = bool(_ctx(split=False).motions_valid(a, b)[0])
    assert got or not want
    if got:
        assert dense_ok(_ctx(), a, b)


def test_face_pairs_are_decided_exactly_in_mixed_batches():
    # the bracket decides pairs whose closest point lies on the bone's end face first
    # (collision._cylinder_cylinder_bracket_mm, step 1); a batch mixing them with pairs
    # beside the bone gives each row as computed alone, the face rows in closed form
    rng = np.random.default_rng(8)
    rows = []
    want = []
    for k in range(40):
        tilt = rng.uniform(0.0, 0.7)
        lean = rng.uniform(0.0, 2.0 * np.pi)
        u = np.array([np.sin(tilt) * np.cos(lean), np.sin(tilt) * np.sin(lean), -np.cos(tilt)])
        if k % 2:  # below the face, its highest rim point under the face disc
            gap = rng.uniform(1e-4, 3.0)
            top = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), -gap - 8.0 * np.sin(tilt)])
            rows.append((top, top + 40.0 * u))
            want.append(gap)
        else:  # beside the bone
            top = np.array([rng.uniform(19.0, 30.0), rng.uniform(-3, 3), rng.uniform(5.0, 60.0)])
            rows.append((top, top + 40.0 * u))
            want.append(np.nan)
    a0 = np.array([r[0] for r in rows])
    a1 = np.array([r[1] for r in rows])
    lower, upper = cylinder_cylinder_clearance_mm(a0, a1, 8.0, BONE0, BONE1, R_BONE)
    for i in range(len(rows)):
        lo1, up1 = cylinder_cylinder_clearance_mm(
            a0[i : i + 1], a1[i : i + 1], 8.0, BONE0, BONE1, R_BONE
        )
        assert lower[i] == lo1[0] and upper[i] == up1[0]
        if np.isfinite(want[i]):
            assert abs(lower[i] - want[i]) <= 1e-9 and abs(upper[i] - want[i]) <= 1e-9
        sdf = point_cylinder_clearance_mm(_surface_samples(a0[i], a1[i], 8.0), BONE0, BONE1, R_BONE)
        assert lower[i] <= float(sdf.min()) + 1e-9
