"""The fused margins and the shared-end screen decide exactly as the code they replace.

:meth:`planning.validity.StateValidator.margins` takes a fused path
(:meth:`~planning.validity.StateValidator._margins_fast`) on scenes without meshes. Its
values must be those of the general path (``_margins_reference``: inverse kinematics,
rod gaps and :meth:`~planning.validity.StateValidator._clearances`, the code as it was)
to the last bit, on valid and invalid states alike, for every kind of scene. The
kinematic columns are also held against :mod:`planning.robot` and
:mod:`planning.collision` directly. The screen of motions with a shared end
(:meth:`planning.planners.base.Context.motions_valid`) only rejects what the full check
rejects.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.commands.bench_suite import load_scenario
from app.schemas.case import load_case
from app.services.cases import problem_from_case
from planning.collision import rod_capsule_gaps_mm
from planning.planners.base import CommonConfig, Context
from planning.robot import inverse_kinematics
from planning.scene import PlanningProblem, Scene, docking_problem
from planning.validity import MARGIN_COLUMNS, StateValidator, margins_ok

ROOT = Path(__file__).resolve().parents[2]
SUITE = ROOT / "benchmarks" / "suite"


def _suite(name: str) -> PlanningProblem:
    return load_scenario(SUITE / f"{name}.json").problem


def _rings(scene: Scene) -> Scene:
    g = replace(
        scene.geometry,
        base_ring_radius_mm=450.0,
        platform_ring_radius_mm=150.0,
        ring_tube_radius_mm=8.0,
    )
    return replace(scene, geometry=g)


def _offsets(scene: Scene) -> Scene:
    """Safety offsets on every body, and dock points (the bone margin tapers)."""
    spheres = tuple(replace(s, radius_mm=s.radius_mm + 0.5) for s in scene.spheres)
    bone = None if scene.bone is None else replace(scene.bone, safety_distance_mm=0.5)
    frag = None if scene.fragment is None else replace(scene.fragment, safety_distance_mm=0.3)
    return replace(scene, spheres=spheres, bone=bone, fragment=frag)


def _scenes() -> dict[str, tuple[Scene, PlanningProblem]]:
    out: dict[str, tuple[Scene, PlanningProblem]] = {}
    for name in ("paper", "several_spheres", "bone_across", "solid_fragment", "sixdof_dock"):
        problem = _suite(name)
        out[name] = (problem.scene, problem)
    dock = _suite("sixdof_dock")
    docked = docking_problem(_offsets(dock.scene), dock.start, dock.goal)
    out["sixdof_dock offsets+docks"] = (docked.scene, docked)
    out["sixdof_dock rings"] = (_rings(dock.scene), dock)
    solid = _suite("solid_fragment")
    out["solid_fragment offsets"] = (_offsets(solid.scene), solid)
    out["solid_fragment rings"] = (_rings(solid.scene), solid)
    bone = _suite("bone_across")
    out["bone_across rings+offsets"] = (_rings(_offsets(bone.scene)), bone)
    return out


SCENES = _scenes()


def _states(problem: PlanningProblem, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random poses around the workspace (valid and invalid), tilted up to 30 deg."""
    rng = np.random.default_rng(seed)
    ws = problem.scene.workspace
    p = rng.uniform(ws.low_mm - 10.0, ws.high_mm + 10.0, (n, 3))
    tilt = Rotation.from_rotvec(rng.normal(size=(n, 3)) * np.deg2rad(12.0))
    r = (tilt * Rotation.from_matrix(problem.start.rotation)).as_matrix()
    # some exactly at the start and goal (the docked scenes touch the bone there)
    p[:4] = problem.start.position_mm
    r[:4] = problem.start.rotation
    p[4:8] = problem.goal.position_mm
    r[4:8] = problem.goal.rotation
    return p, r


@pytest.mark.parametrize("name", sorted(SCENES))
def test_fused_margins_equal_the_general_path_bit_for_bit(name: str) -> None:
    scene, problem = SCENES[name]
    sv = StateValidator(scene)
    p, r = _states(problem, 400, seed=11)
    fast = sv.margins(p, r)
    reference = sv._margins_reference(p, r)
    np.testing.assert_array_equal(fast, reference)
    assert sv.states_checked == 400  # the reference call is not counted
    ok = margins_ok(fast)
    assert ok.any() and not ok.all(), "the states exercise both outcomes"
    # a batch of one and a strided view give the same rows
    np.testing.assert_array_equal(sv.margins(p[7:8], r[7:8]), reference[7:8])
    np.testing.assert_array_equal(sv.margins(p[::3], r[::3]), reference[::3])
    assert sv.margins(p[:0], r[:0]).shape == (0, len(MARGIN_COLUMNS))


@pytest.mark.parametrize("name", sorted(SCENES))
def test_a_subset_of_columns_has_the_same_values(name: str) -> None:
    """``columns`` computes those columns exactly as without it and leaves the rest
    ``inf``, for every single column and random subsets, with and without the bone's
    linearisation."""
    scene, problem = SCENES[name]
    sv = StateValidator(scene)
    p, r = _states(problem, 150, seed=13)
    full, lin = sv.margins_for_gradient(p, r)
    rng = np.random.default_rng(2)
    subsets = [{k} for k in range(len(MARGIN_COLUMNS))]
    subsets += [set(rng.choice(len(MARGIN_COLUMNS), size=4, replace=False)) for _ in range(6)]
    for cols in subsets:
        need = frozenset(int(k) for k in cols)
        if need & {6, 12}:
            need |= {6, 12}  # the bone's columns come together
        got, got_lin = sv.margins_for_gradient(p, r, columns=need)
        held = sorted(need)
        rest = [k for k in range(len(MARGIN_COLUMNS)) if k not in need]
        np.testing.assert_array_equal(got[:, held], full[:, held], err_msg=str(held))
        # the others are skipped (inf) or, computed alongside, the same values
        np.testing.assert_array_equal(np.where(np.isinf(got), full, got)[:, rest], full[:, rest])
        if lin is not None and 6 in need:
            assert got_lin is not None
            np.testing.assert_array_equal(got_lin, lin)
            probe, _ = sv.margins_for_gradient(p, r, lin, columns=need)
            want, _ = sv.margins_for_gradient(p, r, lin)
            np.testing.assert_array_equal(probe[:, held], want[:, held])
    # the bone's columns alone skip the robot (inverse kinematics, rods, rings)
    if scene.bone is not None and scene.fragment is not None:
        got, _ = sv.margins_for_gradient(p, r, columns=frozenset({6, 12}))
        assert np.isinf(got[:, [0, 1, 2, 3, 4, 5, 7, 8, 9, 10]]).all()


@pytest.mark.parametrize("name", ["paper", "solid_fragment rings", "sixdof_dock"])
def test_kinematic_margins_match_the_robot_module(name: str) -> None:
    scene, problem = SCENES[name]
    g = scene.geometry
    sv = StateValidator(scene)
    p, r = _states(problem, 200, seed=5)
    m = sv.margins(p, r)
    ik = inverse_kinematics(g, p, r)
    lengths = ik.rod_lengths_mm
    tips = p[:, None, :] + np.einsum("nij,kj->nki", r, g.platform_joints_mm)
    want = {
        "rod_length_margin_mm": np.minimum(
            lengths - g.rod_length_min_mm, g.rod_length_max_mm - lengths
        ).min(axis=1),
        "shortest_rod_mm": lengths.min(axis=1),
        "base_hinge_margin_rad": g.hinge_max_rad - ik.base_hinge_rad.max(axis=1),
        "platform_hinge_margin_rad": g.hinge_max_rad - ik.platform_hinge_rad.max(axis=1),
        "rod_gap_mm": rod_capsule_gaps_mm(g.base_joints_mm, tips, g.rod_diameter_mm).min(axis=1),
    }
    for column, values in want.items():
        got = m[:, MARGIN_COLUMNS.index(column)]
        np.testing.assert_allclose(got, values, rtol=0.0, atol=1e-9, err_msg=column)


def test_mesh_scenes_keep_the_general_path() -> None:
    problem = problem_from_case(load_case(ROOT / "examples" / "mesh_fragment" / "case.json"))
    assert problem.scene.fragment is not None and problem.scene.fragment.mesh is not None
    sv = StateValidator(problem.scene)
    p, r = _states(problem, 24, seed=2)
    np.testing.assert_array_equal(sv.margins(p, r), sv._margins_reference(p, r))
    assert not sv.screen_invalid(p, r).any()  # no screen on a mesh fragment


@pytest.mark.parametrize(
    "name", ["solid_fragment", "solid_fragment offsets", "solid_fragment rings"]
)
def test_screen_rejects_only_states_the_margins_reject(name: str) -> None:
    scene, problem = SCENES[name]
    sv = StateValidator(scene)
    p, r = _states(problem, 600, seed=9)
    screened = sv.screen_invalid(p, r)
    m = sv.margins(p, r)
    column = m[:, MARGIN_COLUMNS.index("fragment_sphere_clearance_mm")]
    assert screened.any()
    assert np.all(column[screened] < 0.0)
    assert not margins_ok(m[screened]).any()
    # and it misses only what is within the rounding band or not inside a sphere
    assert np.all(screened | (column >= -1e-9))


@pytest.mark.parametrize("name", ["solid_fragment", "solid_fragment offsets"])
def test_the_one_pose_screen_agrees_with_the_batch_screen(name: str) -> None:
    scene, problem = SCENES[name]
    sv = StateValidator(scene)
    p, r = _states(problem, 600, seed=13)
    batch = sv.screen_invalid(p, r)
    one = [sv.screen_invalid_pose(tuple(p[i]), tuple(r[i][:, 2])) for i in range(600)]
    np.testing.assert_array_equal(np.array(one), batch)
    assert batch.sum() > 10


def test_no_screen_without_a_fragment_or_spheres() -> None:
    for name in ("paper", "bone_across"):
        scene, problem = SCENES[name]
        p, r = _states(problem, 50, seed=1)
        sv = StateValidator(scene)
        assert not sv.screen_invalid(p, r).any()
        assert not sv.screen_invalid_pose(tuple(p[0]), tuple(r[0][:, 2]))


@pytest.mark.parametrize("orientation", ["interpolate", "plan"])
def test_shared_end_motions_decide_as_without_the_screen(
    orientation: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    problem = _suite("solid_fragment")
    ctx = Context(problem, CommonConfig(), orientation)
    rng = np.random.default_rng(4)
    batches = []
    for it in range(40):
        m = int(rng.integers(1, 12))
        single = ctx.sample_uniform(rng, 1)
        others = single + (1.0, 4.0, 12.0)[it % 3] * rng.normal(size=(m, ctx.dim))
        others[:, :3] = np.clip(others[:, :3], ctx.low, ctx.high)
        batches.append((others, single) if it % 2 else (single, others))
    screened_ctx = Context(problem, CommonConfig(), orientation)
    got = [screened_ctx.motions_valid(a, b) for a, b in batches]
    rejected = screened_ctx.validator.motions_checked
    monkeypatch.setattr(
        StateValidator, "screen_invalid", lambda self, p, r: np.zeros(p.shape[0], dtype=bool)
    )
    want = [ctx.motions_valid(a, b) for a, b in batches]
    for k, (g, w) in enumerate(zip(got, want, strict=True)):
        np.testing.assert_array_equal(g, w, err_msg=f"batch {k}")
    assert rejected == ctx.validator.motions_checked  # screened motions are counted
    outcomes = np.concatenate(want)
    assert outcomes.any() and not outcomes.all()
    # the screen decided some batches alone (their shared end inside the sphere)
    assert sum(not w.any() for w in want) >= 3


@pytest.mark.parametrize(
    "name", ["paper", "bone_across", "solid_fragment rings", "sixdof_dock offsets+docks"]
)
def test_recalled_margins_equal_the_computed_ones(name: str) -> None:
    scene, problem = SCENES[name]
    sv = StateValidator(scene)
    assert sv.row_wise
    p, r = _states(problem, 120, seed=21)
    want = sv._margins_fast(p, r)
    # a batch of ends: known states, repeats, new states, in any order
    order = np.concatenate([np.arange(60), np.repeat(30, 10), np.arange(119, 40, -1)])
    sv.recall_next()
    np.testing.assert_array_equal(sv.margins(p[:60], r[:60]), want[:60])
    sv.recall_next()
    np.testing.assert_array_equal(sv.margins(p[order], r[order]), want[order])
    # every distinct state kept once (the first four are the start, the next four the goal)
    distinct = np.unique(np.concatenate([p, r.reshape(-1, 9)], axis=1), axis=0).shape[0]
    assert distinct == 114
    assert sv._memo_index is not None and len(sv._memo_index) == distinct
    # only the next call recalls; without the hint nothing is kept
    sv.margins(p[:5] + 1.0, r[:5])
    assert len(sv._memo_index) == distinct
    assert sv.states_checked == 60 + order.size + 5  # recalled states are counted


@pytest.mark.parametrize("name", ["sixdof_dock", "sixdof_dock offsets+docks", "sixdof_dock rings"])
def test_fragment_bone_rows_do_not_depend_on_the_batch(name: str) -> None:
    # what the recall rests on (row_wise): any sub-batch, in any order, gives the
    # full batch's rows bit for bit, also near contact (the bracket's rim search and
    # fallback directions run on subsets of rows)
    scene, problem = SCENES[name]
    sv = StateValidator(scene)
    assert sv.row_wise
    p, r = _states(problem, 300, seed=17)
    near = problem.goal.position_mm + np.random.default_rng(2).normal(scale=0.5, size=(100, 3))
    p = np.concatenate([p, near])
    r = np.concatenate([r, np.broadcast_to(problem.goal.rotation, (100, 3, 3))])
    want = sv._margins_fast(p, r)
    assert (np.abs(want[:, 6]) < 1.0).sum() > 20  # near-contact rows among them
    rng = np.random.default_rng(5)
    for _ in range(25):
        idx = rng.choice(p.shape[0], size=int(rng.integers(1, 90)), replace=False)
        got = sv._margins_fast(np.ascontiguousarray(p[idx]), np.ascontiguousarray(r[idx]))
        np.testing.assert_array_equal(got, want[idx])


def test_no_recall_where_the_margins_depend_on_the_batch() -> None:
    problem = problem_from_case(load_case(ROOT / "examples" / "mesh_fragment" / "case.json"))
    sv = StateValidator(problem.scene)
    assert not sv.row_wise
    sv.recall_next()
    p, r = _states(problem, 10, seed=1)
    np.testing.assert_array_equal(sv.margins(p, r), sv._margins_reference(p, r))
    assert sv._memo_index is None
