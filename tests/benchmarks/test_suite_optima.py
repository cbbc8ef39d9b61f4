"""The suite's independent optima: closed forms, their numeric cross-check, the files."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from app.commands.bench_suite import load_scenario, load_suite
from app.schemas.case import validate_case
from app.services.cases import problem_from_case

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


def _load(name: str) -> ModuleType:
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, SUITE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


optima = _load("optima")


def _scenario(name: str) -> tuple[dict, object]:
    data = json.loads((SUITE / f"{name}.json").read_text(encoding="utf-8"))
    return data, problem_from_case(validate_case(data["case"], reachability=False))


def test_paper_case_closed_form_is_the_known_optimum():
    d = optima.sphere_detour([10.0, 10, 560], [0.0, 0, 600], [5.0, 5, 580], 7.5)
    assert d.wraps
    assert d.length_mm == pytest.approx(45.10678, abs=5e-6)
    # the sampled path has the formula's length and touches, never enters, the ball
    assert optima.polyline_length_mm(d.points_mm) == pytest.approx(d.length_mm, abs=1e-3)
    assert np.linalg.norm(d.points_mm - [5.0, 5, 580], axis=1).min() >= 7.5 - 1e-9


def test_straight_when_the_segment_misses_the_ball():
    d = optima.sphere_detour([0.0, 0, 0], [0.0, 0, 10], [5.0, 0, 5], 4.0)
    assert not d.wraps and d.length_mm == pytest.approx(10.0)


@settings(max_examples=60)
@given(
    st.tuples(*[st.floats(-20, 20)] * 3),
    st.tuples(*[st.floats(-20, 20)] * 3),
    st.floats(1.0, 8.0),
)
def test_detour_is_a_clear_path_no_shorter_than_the_chord(s, off, r):
    s = np.array(s) + np.array([0.0, 0.0, -30.0])
    g = np.array(off) + np.array([0.0, 0.0, 30.0])
    c = np.zeros(3)
    d = optima.sphere_detour(s, g, c, r)
    assert d.length_mm >= np.linalg.norm(g - s) - 1e-9
    # the witness polygon is strictly clear (exact segment distances) and only O(eps) longer
    w = optima.safe_polygon(s, g, c, r, 0.01)
    assert optima.segment_point_distance_mm(w[:-1], w[1:], c).min() > r
    assert d.length_mm - 1e-9 <= optima.polyline_length_mm(w) <= d.length_mm + 0.02


@pytest.mark.parametrize(
    ("name", "kind"), [("offset_sphere", "ball"), ("bone_across", "disc"), ("narrow_gap", "ball")]
)
def test_closed_forms_agree_with_the_numeric_optimiser(name, kind):
    data, problem = _scenario(name)
    s, g = problem.start.position_mm, problem.goal.position_mm
    balls = [(b.center_mm, b.radius_mm) for b in problem.scene.spheres]
    discs = []
    if kind == "disc":
        discs = [(problem.scene.bone.center_xy_mm, problem.scene.bone.radius_mm)]
    axis = g - s
    side = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-9:  # a vertical start-goal line
        side = np.cross(axis, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    best = min(
        opt.length_mm
        for sign in (1.0, -1.0)
        if (
            opt := optima.polyline_optimum(s, g, balls, discs, side_mm=15.0 * sign * side)
        ).min_clearance_mm
        >= 0.0
    )
    closed = data["suite"]["optimum_mm"]
    # the numeric path is clear, so it cannot beat the optimum; it comes within its margin
    assert closed <= best <= closed * (1.0 + 3e-4)


def test_stored_bounds_match_the_closed_forms():
    for name, sphere in (("paper", 0), ("offset_sphere", 0), ("several_spheres", 0)):
        data, problem = _scenario(name)
        b = problem.scene.spheres[sphere]
        d = optima.sphere_detour(
            problem.start.position_mm, problem.goal.position_mm, b.center_mm, b.radius_mm
        )
        assert data["suite"]["lower_mm"] == pytest.approx(d.length_mm, abs=1e-9)
    data, problem = _scenario("solid_fragment")
    b, frag = problem.scene.spheres[0], problem.scene.fragment
    z0 = problem.start.position_mm[2]
    d = optima.sphere_detour(
        problem.start.position_mm,
        problem.goal.position_mm,
        [b.center_mm[0], b.center_mm[1], z0],
        b.radius_mm + frag.radius_mm,
    )
    assert data["suite"]["lower_mm"] == pytest.approx(d.length_mm, abs=1e-9)
    data, problem = _scenario("sixdof_dock")
    bone = problem.scene.bone
    lb = optima.rim_lower_bound_mm(
        problem.start.position_mm,
        problem.goal.position_mm,
        bone.center_xy_mm,
        bone.radius_mm,
        bone.z_min_mm,
    )
    turn = Rotation.from_matrix(problem.start.rotation.T @ problem.goal.rotation).magnitude()
    r = data["suite"]["rotation_weight_mm_per_rad"]
    assert data["suite"]["metric"] == "configuration"
    assert data["suite"]["method"] == "gate"
    assert data["suite"]["translational_lower_mm"] == pytest.approx(lb, abs=1e-9)
    # the gate bound is above the point model's (rim + rotation by Minkowski)
    assert data["suite"]["lower_mm"] > np.hypot(lb, r * turn) + 1.0
    assert data["suite"]["lower_mm"] <= data["suite"]["upper_mm"]


def test_witness_of_an_exact_optimum_is_valid_and_tight():
    data, problem = _scenario("narrow_gap")
    b = problem.scene.spheres[0]
    s, g = problem.start.position_mm, problem.goal.position_mm
    w = optima.safe_polygon(s, g, b.center_mm, b.radius_mm, 2e-3)
    assert optima.coupled_path_valid(problem, w)
    assert optima.polyline_length_mm(w) == pytest.approx(data["suite"]["upper_mm"], abs=1e-6)
    # through the gap: the witness passes the second sphere closer than 3 mm
    other = problem.scene.spheres[1]
    gap = optima.segment_point_distance_mm(w[:-1], w[1:], other.center_mm).min()
    assert 0.0 < gap - other.radius_mm < 3.0


def _dock_witness_chart(data):
    from planning.pose import Pose

    poses = [
        Pose.from_euler_deg(p["position_mm"], p["euler_deg"]) for p in data["suite"]["witness"]
    ]
    return optima.chart_of_poses(poses, data["suite"]["rotation_weight_mm_per_rad"])


def test_sixdof_dock_best_known_path_is_valid_and_its_length_is_stored():
    """The stored best known path: every chart motion (the planners' motion) accepted by
    the validator, its configuration length = upper_mm = best_known_mm, inside the
    certified bracket; the direct motion is invalid."""
    data, problem = _scenario("sixdof_dock")
    suite = data["suite"]
    assert suite["witness_motion"] == "chart"
    r = suite["rotation_weight_mm_per_rad"]
    x = _dock_witness_chart(data)
    assert optima.chart_path_valid(problem, x, r).all()
    length = optima.chart_path_length_mm(x)
    assert length == pytest.approx(suite["upper_mm"], abs=1e-9)
    assert suite["best_known_mm"] == suite["upper_mm"]
    assert suite["lower_mm"] < length
    # the same figure as the planners' metric (configuration_length_mm of the poses)
    poses = optima.chart_poses(problem, x, r)
    assert optima.configuration_length_mm(poses, r) == pytest.approx(length, abs=1e-9)
    trans = optima.polyline_length_mm(x[:, :3])
    assert trans == pytest.approx(suite["translational_upper_mm"], abs=1e-9)
    assert np.allclose(x[0], optima.chart_of_poses([problem.start], r)[0])
    assert np.allclose(x[-1, :3], problem.goal.position_mm, atol=1e-12)
    # ends in a pure translation into contact, the goal rotation held
    assert np.allclose(x[-2, 3:], x[-1, 3:], atol=1e-9) and x[-2, 2] < x[-1, 2]
    assert not optima.pose_path_valid(problem, [problem.start, problem.goal])
    # the stored checks are consistent with the figure
    checks = suite["best_known_checks"]
    assert checks["edges"] == x.shape[0] - 1
    assert checks["valid_pieces_0_005_mm"] and checks["certificate_worst_margin"] >= 0.0
    assert checks["certificate_unproven_intervals"] == 0
    lo, hi = checks["restart_spread_mm"]
    assert length <= lo <= hi
    assert sum(q["valid"] for q in checks["restarts"]) >= 5
    assert checks["refinement"][-1]["length_mm"] == pytest.approx(length, abs=1e-9)


def test_sixdof_dock_best_known_path_has_no_valid_shortening_move():
    """Local optimality on the stored path: random waypoint moves that shorten it are
    rejected by the validator, or shorten it by less than 1e-4 of its length (the slack
    of the clearance it keeps: its last refinement, 0.002 -> 0.0005 mm, gained more)."""
    data, problem = _scenario("sixdof_dock")
    r = data["suite"]["rotation_weight_mm_per_rad"]
    x = _dock_witness_chart(data)
    length = optima.chart_path_length_mm(x)
    rng = np.random.default_rng(11)
    got = optima.shortening_moves(problem, x, r, rng, trials=400)
    assert got.shorter > 30  # the moves do test shorter paths
    assert got.best_mm < 1e-4 * length
    steps = data["suite"]["best_known_checks"]["refinement"]
    assert got.best_mm < steps[-2]["length_mm"] - steps[-1]["length_mm"]
    # ... while the same moves do find the slack of a path that is not taut
    y = x.copy()
    y[8:16, 1] += 1.0 * np.sin(np.pi * np.arange(1, 9) / 9)
    assert optima.chart_path_valid(problem, y, r).all()
    slack = optima.shortening_moves(problem, y, r, np.random.default_rng(11), trials=200)
    assert slack.best_mm > 10 * got.best_mm


def test_chart_motions_are_the_slerp_motions_on_one_axis():
    """On one rotation axis through the start the chart's straight line is the slerp:
    the two motion checks agree (valid and invalid cases)."""
    data, problem = _scenario("sixdof_dock")
    r = data["suite"]["rotation_weight_mm_per_rad"]
    x_s, x_g = optima.chart_of_poses([problem.start, problem.goal], r)
    below = x_g.copy()
    below[:3] = [23.0, 0.0, 598.0]
    out = x_s.copy()
    out[:3] = [23.0, 0.0, 598.0]
    for path in ([x_s, x_g], [x_s, out, below, x_g], [x_s, out]):
        x = np.stack(path)
        poses = optima.chart_poses(problem, x, r)
        assert optima.chart_path_valid(problem, x, r).tolist() == [
            optima.pose_path_valid(problem, poses[i : i + 2], 20) for i in range(len(x) - 1)
        ]


def test_fragment_bone_clearance_agrees_with_the_validity():
    """The optimiser's smooth constraint against the scene's validity on sampled poses
    near the bone: the same sign as the validator's fragment-bone clearance, and no
    valid pose inside by it."""
    from planning.validity import make_validators

    data, problem = _scenario("sixdof_dock")
    r = data["suite"]["rotation_weight_mm_per_rad"]
    rng = np.random.default_rng(3)
    n = 3000
    x = np.column_stack(
        [
            rng.uniform(-5.0, 25.0, n),
            rng.uniform(-8.0, 8.0, n),
            rng.uniform(590.0, 606.0, n),
            rng.uniform(-5.0, 5.0, (n, 3)),
        ]
    )
    c = optima.fragment_bone_clearance_mm(problem, x, r)
    poses = optima.chart_poses(problem, x, r)
    check = make_validators(problem.scene).states.check(
        x[:, :3], np.stack([p.rotation for p in poses])
    )
    assert (c > 1e-3).sum() > 300 and (c < -1e-3).sum() > 300
    # the validity's own figure has the same sign away from contact, and no valid pose is
    # inside by the optimiser's
    theirs = check.fragment_bone_clearance_mm
    far = np.abs(c) > 1e-5
    assert np.array_equal(c[far] > 0, theirs[far] > 0)
    assert check.valid.sum() > 300 and np.all(c[check.valid] >= -1e-5)


def test_dock_optimiser_turns_an_invalid_start_into_a_valid_path():
    """A small run of the free 6-DOF optimiser: from an invalid start (one waypoint
    below the face, half turned) a path the validator accepts, no shorter than the
    certified lower bound; the exchange ends with every fine-grid point at half the
    margin."""
    data, problem = _scenario("sixdof_dock")
    r = data["suite"]["rotation_weight_mm_per_rad"]
    x0 = optima.resample_chart_path(
        compute_optima.dock_starts(problem, r)["diagonal below the face"], 3
    )
    assert not optima.chart_path_valid(problem, x0, r).all()
    res = optima.optimise_dock_path(problem, x0, r, 0.05, 5e-3, max_rounds=6)
    assert res.converged and res.min_sampled_clearance_mm >= 0.025
    assert optima.chart_path_valid(problem, res.x, r).all()
    assert data["suite"]["lower_mm"] < res.length_mm == optima.chart_path_length_mm(res.x)
    assert np.allclose(res.x[[0, -1]], optima.chart_of_poses([problem.start, problem.goal], r))


def _tilt_start(problem):
    rv = Rotation.from_matrix(problem.start.rotation).as_rotvec()
    r = problem.scene.fragment.radius_mm
    return r * float(np.linalg.norm(rv)), float(problem.start.position_mm[2] - 600.0), r


def test_tilt_optimum_is_stored_exact_and_beats_no_valid_path():
    data, problem = _scenario("sixdof_tilt")
    suite = data["suite"]
    u_a, z_a, r = _tilt_start(problem)
    opt = optima.tilt_dock_optimum(u_a, z_a, r)
    assert suite["exact"] and suite["metric"] == "configuration"
    assert suite["lower_mm"] == pytest.approx(opt.length_mm, abs=2e-9)
    assert suite["lower_mm"] <= opt.length_mm
    # the straight 6-D motion is shorter than the optimum and collides; so does the
    # paper's coupled orientation (progress slerp) on that line
    straight = optima.configuration_length_mm([problem.start, problem.goal], r)
    assert straight < suite["lower_mm"]
    assert not optima.pose_path_valid(problem, [problem.start, problem.goal], 200)
    line = np.linspace(problem.start.position_mm, problem.goal.position_mm, 400)
    assert not optima.coupled_path_valid(problem, line)
    # the witness: strictly below the relaxed obstacle, valid, within 4e-3 mm
    uz = optima.tilt_witness_uz(u_a, z_a, r, 1e-2, 2e-3)
    assert np.all(uz[1:-1, 1] < optima.tilt_curve_mm(uz[1:-1, 0], r))
    assert suite["upper_mm"] - suite["lower_mm"] < 4e-3


@settings(max_examples=40, deadline=None)
@given(st.floats(5.0, 60.0), st.floats(0.02, 1.0), st.integers(0, 2**32 - 1))
def test_no_polyline_below_the_tilt_curve_is_shorter_than_the_optimum(tilt_deg, gap, seed):
    r = 10.0
    u_a = r * np.deg2rad(tilt_deg)
    z_a = float(optima.tilt_curve_mm(np.array(u_a), r)) - gap
    opt = optima.tilt_dock_optimum(u_a, z_a, r)
    assert opt.length_mm >= np.hypot(u_a, z_a) - 1e-12
    # the eps-witness stays strictly in the region and is only O(eps) longer
    w = optima.tilt_witness_uz(u_a, z_a, r, 1e-2, 5e-2)
    assert np.all(w[1:-1, 1] < optima.tilt_curve_mm(w[1:-1, 0], r))
    wl = float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum())
    assert opt.length_mm - 1e-9 <= wl <= opt.length_mm + 0.05
    # random polylines inside the region (densely checked) are never shorter
    rng = np.random.default_rng(seed)
    for _ in range(20):
        k = int(rng.integers(1, 6))
        u = np.sort(rng.uniform(0.0, u_a, k))[::-1]
        z = optima.tilt_curve_mm(u, r) - rng.uniform(0.0, 3.0, k)
        pts = np.vstack([[u_a, z_a], np.stack([u, z], axis=1), [0.0, 0.0]])
        dense = optima.subdivided_2d(pts, 1e-3)
        if np.all(dense[:, 1] <= optima.tilt_curve_mm(dense[:, 0], r) + 1e-12):
            length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
            assert length >= opt.length_mm - 1e-9


def test_every_scenario_file_loads_with_a_sound_bracket():
    scenarios = load_suite(str(SUITE))
    names = {s.name for s in scenarios}
    assert len(scenarios) >= 7 and "paper" in names
    assert {s.orientation for s in scenarios} == {"interpolate", "plan"}
    for s in scenarios:
        assert 0 < s.lower_mm <= s.upper_mm
        straight = np.linalg.norm(s.problem.goal.position_mm - s.problem.start.position_mm)
        assert s.lower_mm >= straight
        if s.exact:
            assert s.upper_mm - s.lower_mm < 5e-3


def test_bad_scenario_files_are_refused_with_the_field(tmp_path):
    from app.commands.bench_suite import ScenarioError

    data = json.loads((SUITE / "paper.json").read_text(encoding="utf-8"))
    del data["suite"]["lower_mm"]
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(ScenarioError, match="lower_mm"):
        load_scenario(p)
    data["suite"]["lower_mm"] = 50.0
    data["suite"]["upper_mm"] = 40.0
    p.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(ScenarioError, match="bracket"):
        load_scenario(p)


compute_optima = _load("compute_optima")


def _dock_gates():
    data, problem = _scenario("sixdof_dock")
    return data["suite"], problem, compute_optima.dock_gates(problem, data["suite"])


def test_sixdof_dock_gate_bound_is_recomputed():
    suite, _, gates = _dock_gates()
    stored = suite["lower_mm"]
    assert stored == max(suite["gate_lower_mm"], suite["lean_gate_lower_mm"])
    # without the lean: a coarse run certifies less; its best exact point is a value
    fast = optima.gate_lower_bound(gates, suite["upper_mm"], gap_mm=0.1)
    assert fast.lower_mm - 1e-6 <= suite["gate_lower_mm"] <= fast.value_mm
    assert fast.value_mm - fast.lower_mm <= 0.1 + 1e-9
    t1, t2 = np.deg2rad(suite["gate_tilts_deg"])
    _, value, _ = optima.gate_cell_bound(gates, (t1, t1), (t2, t2), suite["upper_mm"])
    assert value == pytest.approx(suite["gate_value_mm"], abs=1e-6)
    assert suite["gate_lower_mm"] <= value <= suite["gate_lower_mm"] + compute_optima.GATE_GAP_MM
    # with the lean: the stored bound is within its gap of the value at the stored point
    assert suite["lean_gate_complete"]
    t1, b1, f1 = np.deg2rad(suite["lean_gate_cell_deg"])
    cap = gates.tilt_cap_rad(suite["upper_mm"])
    cell = ((t1, t1), (b1, b1), (f1, f1), (0.0, cap))
    _, value, _ = optima.lean_cell_bound(gates, cell, suite["upper_mm"])
    assert value == pytest.approx(suite["lean_gate_value_mm"], abs=1e-6)
    lean = suite["lean_gate_lower_mm"]
    assert lean <= value <= lean + compute_optima.GATE_LEAN_GAP_MM + 1e-9
    # tilts above the cap make a path longer than the witness
    assert 0.0 < cap < np.pi / 2
    assert (
        np.hypot(gates.dist_ab_mm, gates.r_mm * (2 * cap - gates.tilt_a_rad))
        >= suite["upper_mm"] - 1e-9
    )


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(1e-3, 0.2), st.integers(0, 2**32 - 1))
def test_gate_cell_bound_is_below_the_cells_feasible_points(u1, u2, width, seed):
    _, _, g = _dock_gates()
    cap = 1.1
    t1 = (u1 * cap, min(u1 * cap + width, cap))
    t2 = (u2 * cap, min(u2 * cap + width, cap))
    lb, val, _ = optima.gate_cell_bound(g, t1, t2, 40.0)
    assert lb <= val + 1e-9
    rng = np.random.default_rng(seed)
    for _ in range(30):
        a, b = rng.uniform(*t1), rng.uniform(*t2)
        rho1 = g.bone_r_mm + g.r_mm * np.cos(a) - g.tol_mm
        z1 = g.tol_mm + g.r_mm * np.sin(a) - rng.exponential(2.0)
        z2 = g.tol_mm - rng.exponential(1.0)
        a1 = abs(g.tilt_a_rad - a) + rng.exponential(0.1)
        a2 = abs(a - b) + rng.exponential(0.1)
        a3 = b + rng.exponential(0.1)
        a3 += max(0.0, g.theta_rad - a1 - a2 - a3, a - a2 - a3)
        a2 += max(0.0, abs(g.tilt_a_rad - b) - a1 - a2)
        assert g.value_mm(np.array([rho1, z1, z2, a1, a2, a3])) >= lb - 1e-9


def _axis(tilt, lean):
    return np.stack(
        [np.sin(tilt) * np.cos(lean), np.sin(tilt) * np.sin(lean), np.cos(tilt)], axis=-1
    )


@settings(max_examples=30, deadline=None)
@given(
    st.floats(0.0, 0.9),
    st.floats(-np.pi, np.pi - 0.5),
    st.floats(-np.pi, np.pi - 0.3),
    st.floats(1e-3, 0.3),
    st.integers(0, 2**32 - 1),
)
def test_lean_cell_bound_is_below_the_cells_exact_points(t_lo, b_lo, f_lo, width, seed):
    """Exact gate-1 points (tilt, lean, azimuth inside the cell) are never below its bound."""
    _, _, g = _dock_gates()
    cell = ((t_lo, t_lo + width), (b_lo, b_lo + 2 * width), (f_lo, f_lo + width), (0.0, 1.1))
    lb, val, _ = optima.lean_cell_bound(g, cell, 40.0)
    assert lb <= val + 1e-9
    rng = np.random.default_rng(seed)
    n_a = _axis(g.tilt_a_rad, g.lean_a_rad)
    for _ in range(30):
        t, b, f = (rng.uniform(*cell[k]) for k in range(3))
        psi = np.arctan(np.tan(t) * -np.cos(b - f))
        rho1 = g.bone_r_mm + g.r_mm * np.cos(psi) - g.tol_mm
        z1 = g.tol_mm + g.r_mm * np.sin(psi) - rng.exponential(2.0)
        z2 = g.tol_mm - rng.exponential(1.0)
        a1 = np.arccos(np.clip(n_a @ _axis(t, b), -1, 1)) + rng.exponential(0.1)
        a2, a3 = rng.exponential(0.2), rng.exponential(0.2)
        a3 += max(0.0, t - a2 - a3)
        a3 += max(0.0, g.theta_rad - a1 - a2 - a3)
        assert g.value_mm(np.array([rho1, z1, z2, a1, a2, a3]), f) >= lb - 1e-9


def test_gate_inequality_holds_on_sampled_valid_poses():
    """The relaxation's inequality on the scene's own validity: near its boundary, in
    every lean direction, at random twists; and the boundary is attained (a face leaning
    towards the bone pivots on the edge), so the start's tilt cannot be assumed fixed."""
    from planning.validity import make_validators

    _, problem, g = _dock_gates()
    sv = make_validators(problem.scene).states
    rng = np.random.default_rng(7)
    n = 4000
    rho = rng.uniform(g.bone_r_mm - 1.0, g.bone_r_mm + g.r_mm + 0.5, n)
    phi = rng.uniform(-np.pi, np.pi, n)
    tilt = rng.uniform(0.0, np.deg2rad(40.0), n)
    lean = rng.uniform(-np.pi, np.pi, n)
    lean[: n // 2] = phi[: n // 2] + np.pi + rng.normal(0.0, 0.3, n // 2)  # towards the bone
    twist = rng.uniform(-0.5, 0.5, n)
    # the face's slope towards the axis, and the inequality's roof (lean-aware)
    psi = np.arctan(np.tan(tilt) * -np.cos(lean - phi))
    near = rho < g.bone_r_mm + g.r_mm * np.cos(psi) - g.tol_mm
    roof = np.where(
        psi >= 0.0,
        g.tol_mm + np.tan(psi) * np.maximum(0.0, rho - g.bone_r_mm + g.tol_mm),
        g.tol_mm + g.r_mm * np.sin(psi),
    )
    roof = np.where(near, roof, 3.0)
    z = roof + rng.uniform(-0.5, 0.5, n)
    k = np.stack([-np.sin(lean), np.cos(lean), np.zeros(n)], axis=1)  # tilt n towards `lean`
    rot = (
        Rotation.from_rotvec(k * tilt[:, None])
        * Rotation.from_rotvec(np.outer(twist, [0.0, 0.0, 1.0]))
    ).as_matrix()
    assert np.allclose(rot[:, :, 2], _axis(tilt, lean))
    p = np.stack([rho * np.cos(phi), rho * np.sin(phi), 600.0 + z], axis=1)
    valid = sv.valid_mask(p, rot)
    assert valid.sum() > 600
    assert (valid & near).sum() > 200
    assert np.all(z[valid & near] <= roof[valid & near] + 1e-9)
    # the direction-free form (gate_lower_bound's): psi <= t
    free = valid & (rho < g.bone_r_mm + g.r_mm * np.cos(tilt) - g.tol_mm)
    free_roof = g.tol_mm + np.tan(tilt) * np.maximum(0.0, rho - g.bone_r_mm + g.tol_mm)
    assert free.sum() > 200 and np.all(z[free] <= free_roof[free] + 1e-9)
    inside = valid & (rho <= g.rho_2_mm)
    assert np.all(z[inside] <= g.tol_mm)
    # tight: valid poses within 0.02 mm of the roof
    assert np.max((z - roof)[valid & near]) > -0.02
    # attained: leaning towards the bone by 27 deg, the face pivots on the edge
    t = np.deg2rad(27.0)
    r_lean = Rotation.from_rotvec([0.0, -t, 0.0]).as_matrix()
    for x in (2.0, 5.0, 8.0):
        p0 = np.array([g.bone_r_mm + x, 0.0, 600.0 + np.tan(t) * x])
        below, above = p0 - np.array([0, 0, 0.01]), p0 + np.array([0, 0, 0.01])
        assert sv.valid_mask(below[None], r_lean[None])[0]
        assert not sv.valid_mask(above[None], r_lean[None])[0]
    # ... above the corner of the start's tilt: fixing that tilt would not be a relaxation
    assert g.bone_r_mm + 5.0 < g.bone_r_mm + g.r_mm * np.cos(g.tilt_a_rad)
    assert np.tan(t) * 5.0 > g.r_mm * np.sin(g.tilt_a_rad)
