"""Issue 7, sections 2-3 must-shows: the whole robot in the planner's collision model, and
safety distances as true (uniform) offsets.

Every check here is an independent brute force: rods and fragment rebuilt from the
geometry, points sampled densely along the rods and along the returned path (the path's
edges interpolated with scipy's Slerp), distances by plain numpy norms.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from planning.planners import PostprocessConfig, Status, plan
from planning.pose import Pose
from planning.robot import HexapodGeometry
from planning.scene import (
    BoneCylinder,
    Box,
    FragmentCylinder,
    PlanningProblem,
    Scene,
    Sphere,
    docking_problem,
)
from planning.validity import make_validators

GEOM = HexapodGeometry.from_rings(rod_diameter_mm=20.0)  # the paper case's robot
START = Pose.from_euler_deg([10, 10, 560], [12, 15, 10])
GOAL = Pose.from_euler_deg([0, 0, 600], [0, 0, 0])
PAPER_SPHERE = Sphere(np.array([5.0, 5.0, 580.0]), 7.5, "keep-out")
WORKSPACE = Box(np.array([-35.0, -35, 540]), np.array([45.0, 45, 620]))


def _tips(p: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Platform joints in the base frame, (N, 6, 3), from first principles."""
    return p[:, None, :] + np.einsum("nij,kj->nki", r, GEOM.platform_joints_mm)


def _rod_point_at(pose: Pose, rod: int, from_ref_mm: float) -> np.ndarray:
    """The point of rod ``rod`` (0-based) at distance ``from_ref_mm`` from the reference point."""
    tip = _tips(pose.position_mm[None], pose.rotation[None])[0, rod]
    base = GEOM.base_joints_mm[rod]
    s = np.linspace(0.0, 1.0, 200001)
    pts = tip + s[:, None] * (base - tip)
    k = np.argmin(np.abs(np.linalg.norm(pts - pose.position_mm, axis=1) - from_ref_mm))
    return np.asarray(pts[k])


def _brute_rod_sphere_clearance(p: np.ndarray, r: np.ndarray, c: np.ndarray, rad: float):
    """(N, 6) min over 2001 points per rod of |x - c| - sphere radius - rod radius.

    An upper bound of the true clearance (sampled), above it by at most half the
    point spacing (< 0.2 mm for 800 mm rods).
    """
    s = np.linspace(0.0, 1.0, 2001)
    out = []
    for k in range(0, p.shape[0], 64):
        tips = _tips(p[k : k + 64], r[k : k + 64])
        pts = GEOM.base_joints_mm[None, :, None, :] + s[None, None, :, None] * (
            tips[:, :, None, :] - GEOM.base_joints_mm[None, :, None, :]
        )
        out.append(np.linalg.norm(pts - c, axis=-1).min(axis=2))
    return np.concatenate(out) - rad - 0.5 * GEOM.rod_diameter_mm


def _dense_path(positions: np.ndarray, rotations: np.ndarray, step_mm: float = 0.05):
    """Poses along a path: linear position, scipy Slerp rotation, <= ``step_mm`` apart."""
    ps, rs = [], []
    pairs = zip(positions[:-1], positions[1:], rotations[:-1], rotations[1:], strict=True)
    for a, b, ra, rb in pairs:
        n = max(int(np.ceil(np.linalg.norm(b - a) / step_mm)), 2)
        t = np.linspace(0.0, 1.0, n + 1)
        ps.append(a + t[:, None] * (b - a))
        rs.append(Slerp([0, 1], Rotation.from_matrix(np.stack([ra, rb])))(t).as_matrix())
    return np.concatenate(ps), np.concatenate(rs)


def _paper_with(sphere: Sphere) -> PlanningProblem:
    scene = Scene(workspace=WORKSPACE, geometry=GEOM, spheres=(PAPER_SPHERE, sphere))
    return PlanningProblem(scene, START, GOAL)


def test_sphere_on_rod_1_290_mm_from_the_fragment_is_refused_naming_rod_and_sphere():
    """The paper case plus a 15 mm sphere on rod 1, 290 mm from the fragment.

    Rod 1 sweeps only 26.7 mm past that point between start and goal (its distance from
    rod 1 at the goal), less than the 2 x 25 mm (sphere + rod radius) a sphere on the
    sweep would need to leave both ends clear, so the sphere sits on rod 1's segment at
    the start pose. Before the rods were in the collision model the planner returned an
    exact plan (length 45.1 mm) with rod 1 25 mm through it; now it refuses.
    """
    c = _rod_point_at(START, 0, 290.0)
    at_goal = _brute_rod_sphere_clearance(GOAL.position_mm[None], GOAL.rotation[None], c, 0.0)
    assert 0.5 * GEOM.rod_diameter_mm + at_goal[0, 0] < 50.0  # axis distance at the goal
    bf = _brute_rod_sphere_clearance(START.position_mm[None], START.rotation[None], c, 15.0)
    assert abs(bf[0, 0] + 25.0) < 0.2  # rod 1's axis through the centre: 25 mm inside
    res = plan(_paper_with(Sphere(c, 15.0, "nerve")), seed=0, postprocessing=PostprocessConfig())
    assert res.status is Status.INVALID_START
    assert "rod 1 passes 25.000 mm inside keep-out sphere 1 'nerve'" in res.reason


def test_sphere_swept_by_rod_1_is_avoided_by_every_rod_along_the_path():
    """A 1 mm sphere on rod 1 (290 mm from the fragment) halfway along the straight motion.

    Both ends are clear but the straight motion sweeps rod 1 through it: the motion
    validator refuses that motion, and the planner's post-processed path keeps every
    rod clear at every state 0.2 mm apart (brute force), or the planner refuses
    naming rod and sphere.
    """
    mid = Pose(0.5 * (START.position_mm + GOAL.position_mm), _mid_rotation())
    c = _rod_point_at(mid, 0, 290.0)
    problem = _paper_with(Sphere(c, 1.0, "nerve"))
    ends = _brute_rod_sphere_clearance(
        np.stack([START.position_mm, GOAL.position_mm]),
        np.stack([START.rotation, GOAL.rotation]),
        c,
        1.0,
    )
    assert ends.min() > 0.0
    assert not make_validators(problem.scene).check_motion(START, GOAL)
    for seed in (2,):
        res = plan(problem, seed=seed, postprocessing=PostprocessConfig())
        if res.status is not Status.EXACT:
            assert "rod 1" in res.reason and "'nerve'" in res.reason
            continue
        assert res.path is not None
        p, r = _dense_path(res.path.positions_mm, res.path.rotations, step_mm=0.2)
        bf = _brute_rod_sphere_clearance(p, r, c, 1.0)
        assert bf.min() >= 0.0, f"seed {seed}: a rod passes {-bf.min():.3f} mm inside"


def _mid_rotation() -> np.ndarray:
    rots = Rotation.from_matrix(np.stack([START.rotation, GOAL.rotation]))
    return np.asarray(Slerp([0, 1], rots)(0.5).as_matrix())


# ------------------------------------------------------------------ true offsets

BONE_RADIUS_MM = 15.0
BONE_TOP_MM = 515.0
FRAG_RADIUS_MM = 5.0
FRAG_LENGTH_MM = 60.0
SAFETY_MM = 0.5


def _end_face_problem() -> PlanningProblem:
    """A solid fragment carried across the bone's top end face (it docks nowhere near it).

    Vertical fragment and bone; the straight motion would push the fragment's far end
    5 mm into the bone, so every path must lift it over the end face.
    """
    scene = Scene(
        workspace=Box(np.array([-40.0, -20, 560]), np.array([40.0, 20, 600])),
        geometry=GEOM,
        bone=BoneCylinder(
            np.array([0.0, 0.0]), BONE_RADIUS_MM, 400.0, BONE_TOP_MM, safety_distance_mm=SAFETY_MM
        ),
        fragment=FragmentCylinder(FRAG_RADIUS_MM, FRAG_LENGTH_MM),
    )
    start = Pose.from_euler_deg([-30.0, 0.0, 570.0], [0, 0, 0])
    goal = Pose.from_euler_deg([30.0, 0.0, 570.0], [0, 0, 0])
    return docking_problem(scene, start, goal)


def test_solid_fragment_keeps_the_bone_safety_distance_from_the_end_face():
    """Before the offsets were uniform the end face was not grown: paths passed
    0.22-0.33 mm above it (lazy-rrt and prm, seeds 0-1) with a 0.5 mm safety distance.

    Independent check: both cylinders stay vertical, so their distance is closed form,
    ``hypot(max(0, rho - r_f - r_b), max(0, gap_z))`` (the Minkowski difference of two
    parallel cylinders is a cylinder), evaluated every 0.01 mm along the path; the
    path moves at most 0.01 mm between checks, so the tolerance is 0.01 mm.
    """
    problem = _end_face_problem()
    for planner in ("lazy-rrt",):
        res = plan(problem, planner, seed=0, postprocessing=PostprocessConfig())
        assert res.status is Status.EXACT, res.reason
        assert res.path is not None
        p, r = _dense_path(res.path.positions_mm, res.path.rotations, step_mm=0.01)
        np.testing.assert_allclose(r, np.broadcast_to(np.eye(3), r.shape), atol=1e-9)
        rho = np.linalg.norm(p[:, :2], axis=1)
        gap_z = (p[:, 2] - FRAG_LENGTH_MM) - BONE_TOP_MM
        d = np.hypot(np.maximum(rho - FRAG_RADIUS_MM - BONE_RADIUS_MM, 0.0), np.maximum(gap_z, 0))
        over = rho < FRAG_RADIUS_MM + BONE_RADIUS_MM  # fragment above the face, not its edge
        assert over.any()
        assert d[over].min() >= SAFETY_MM - 0.01, f"{planner}: {d[over].min():.3f} mm over it"
        assert d.min() >= SAFETY_MM - 0.01, f"{planner}: {d.min():.3f} mm from the bone"
