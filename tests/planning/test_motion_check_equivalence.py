"""The fast motion check decides exactly as the grid rule written out here.

:meth:`planning.validity.MotionValidator.check_sampled` checks a motion's grid coarse to
fine and :meth:`planning.validity.StateValidator.margins` keeps cheap bounds for bodies
far apart (rods far from the bone and fragment, a fragment far from the bone). These
tests hold both against a reference written out here: every grid state of the motion
evaluated, every grid step certified (or, failing only its fragment-bone cone, halved
recursively below the resolution), with the exact clearances of the old code.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.commands.bench_suite import load_scenario
from planning.collision import capsule_cylinder_clearance_mm
from planning.planners.base import CommonConfig, Context
from planning.scene import PlanningProblem, docking_problem
from planning.validity import REFINE_BELOW_MM, MotionValidator, StateValidator, margins_ok

SUITE = Path(__file__).resolve().parents[2] / "benchmarks" / "suite"


def exact_margins(sv: StateValidator) -> StateValidator:
    """A validator of the same scene whose fragment-bone pairs are bracketed below
    ``REFINE_BELOW_MM`` (the old threshold of the motion check)."""
    ref = StateValidator(sv.scene, sv.contact_tolerance_mm)
    ref._margins_solid_far_mm = REFINE_BELOW_MM
    return ref


ROBOT_COLUMNS = [0, 2, 3, 4, 5, 7, 8, 9, 10]
SOLID_COLUMNS = [6, 12]  # fragment-bone clearances (whole, far part): halved below the grid


def _only(m: np.ndarray, columns: list[int]) -> np.ndarray:
    """Margin rows with every condition but ``columns`` made vacuous (``+inf``)."""
    out = np.array(m, dtype=float)
    others = [c for c in (*ROBOT_COLUMNS, *SOLID_COLUMNS, 1) if c not in columns]
    out[:, others] = np.inf
    return out


def uniform_rule(
    mv: MotionValidator, sv: StateValidator, p0, p1, angles, rotations_at, axis_turn=None
) -> np.ndarray:
    """The motion check written out: point model, then every grid state and step; a
    step whose other cones pass but whose fragment-bone cone fails is halved (midpoint state
    valid, each half's solid cone, recursively) up to ``mv.subgrid_depth`` times. The
    fragment's cones use the angle its axis turns, ``axis_turn * angle`` (a cylinder
    fragment spun about its own axis does not move)."""
    fangles = angles if axis_turn is None else angles * axis_turn
    ok = mv.point_model_ok(p0, p1)
    todo = np.flatnonzero(ok)
    if todo.size == 0:
        return ok
    length = np.sqrt(((p1[todo] - p0[todo]) ** 2).sum(axis=1))
    counts = np.maximum(
        np.ceil(length / mv.resolution.translation_mm),
        np.ceil(angles[todo] / mv.resolution.rotation_rad),
    )
    counts = np.maximum(counts, 1).astype(int)
    per = counts + 1
    owner = np.repeat(np.arange(todo.size), per)
    starts = np.cumsum(per) - per
    step = np.arange(owner.size) - starts[owner]
    frac = step / counts[owner]
    sel = todo[owner]
    pos = p0[sel] + frac[:, None] * (p1[sel] - p0[sel])
    mar = sv.margins(pos, rotations_at(todo, owner, frac))
    good = margins_ok(mar)
    k = np.flatnonzero(step[1:] > 0)
    inv = 1.0 / counts[owner[k + 1]]
    cone = mv.certified(
        mar[k],
        mar[k + 1],
        (p1[sel[k]] - p0[sel[k]]) * inv[:, None],
        angles[sel[k]] * inv,
        contact=False,
        fragment_angle_rad=fangles[sel[k]] * inv,
    )
    bad = set(owner[~good].tolist())
    for i in np.flatnonzero(~cone):
        o = int(owner[k[i] + 1])
        if o in bad:
            continue
        j = int(todo[o])
        dq, ang, fang = p1[j] - p0[j], angles[j], fangles[j]

        def piece_ok(fa, fb, ma, mb, level, o=o, j=j, dq=dq, ang=ang, fang=fang):
            part = fb - fa
            args = (dq[None] * part, np.array([ang * part]))
            if mv.certified(
                _only(ma, SOLID_COLUMNS),
                _only(mb, SOLID_COLUMNS),
                *args,
                False,
                fragment_angle_rad=np.array([fang * part]),
            )[0]:
                return True
            if level == mv.subgrid_depth:
                return False
            fm = 0.5 * (fa + fb)
            rot = rotations_at(np.array([j]), np.array([0]), np.array([fm]))
            mm = sv.margins((p0[j] + fm * dq)[None], rot)
            if not margins_ok(mm)[0]:
                return False
            return piece_ok(fa, fm, ma, mm, level + 1) and piece_ok(fm, fb, mm, mb, level + 1)

        a, b = mar[k[i] : k[i] + 1], mar[k[i] + 1 : k[i] + 2]
        fa = float(frac[k[i]])
        fb = float(frac[k[i] + 1])
        robot = mv.certified(
            _only(a, ROBOT_COLUMNS),
            _only(b, ROBOT_COLUMNS),
            (p1[j] - p0[j])[None] * (fb - fa),
            np.array([angles[j] * (fb - fa)]),
            contact=False,
            fragment_angle_rad=np.array([fangles[j] * (fb - fa)]),
        )[0]
        if not (robot and piece_ok(fa, fb, a, b, 0)):
            bad.add(o)
    ok[todo[sorted(bad)]] = False
    return ok


def docked_with_margin(problem: PlanningProblem) -> PlanningProblem:
    """The problem with a 0.5 mm bone safety distance tapered at its dock points."""
    scene = problem.scene
    assert scene.bone is not None
    scene = replace(scene, bone=replace(scene.bone, safety_distance_mm=0.5))
    return docking_problem(scene, problem.start, problem.goal)


CASES = [
    ("bone_across", "interpolate", False),
    ("solid_fragment", "interpolate", False),
    ("solid_fragment", "plan", False),
    ("sixdof_dock", "plan", False),
    ("sixdof_dock", "plan", True),
    ("paper", "interpolate", False),
    ("sixdof_tilt", "plan", False),
]


@pytest.mark.parametrize(("name", "orientation", "margin"), CASES)
def test_fast_motion_check_matches_the_uniform_grid_rule(name, orientation, margin):
    problem = load_scenario(SUITE / f"{name}.json").problem
    if margin:
        problem = docked_with_margin(problem)
    ctx = Context(problem, CommonConfig(), orientation)
    mv = ctx.validator
    ref = exact_margins(mv.states)
    seen: dict[str, tuple] = {}
    kernel = mv.check_sampled

    def spy(p0, p1, angles, rotations_at, axis_turn=None):
        seen["args"] = (p0, p1, angles, rotations_at, axis_turn)
        return kernel(p0, p1, angles, rotations_at, axis_turn)

    mv.check_sampled = spy  # type: ignore[method-assign]
    rng = np.random.default_rng(7)
    valid = invalid = halved = 0
    for it in range(12):
        m = 24
        a = ctx.sample_uniform(rng, m)
        if it % 3 == 0:  # from the goal (docked in sixdof_dock: contact, dock zone)
            a[:] = ctx.goal_x
        b = a + (0.5, 2.0, 8.0, 30.0)[it % 4] * rng.normal(size=a.shape)
        b[:, :3] = np.clip(b[:, :3], ctx.low, ctx.high)
        if it % 3 == 1:
            b[:] = ctx.start_x
        got = ctx.motions_valid(a, b)
        want = uniform_rule(mv, ref, *seen["args"])
        np.testing.assert_array_equal(got, want, err_msg=f"{name} {orientation} batch {it}")
        valid += int(want.sum())
        invalid += int((~want).sum())
        depth, mv.subgrid_depth = mv.subgrid_depth, 0
        plain = uniform_rule(mv, ref, *seen["args"])
        mv.subgrid_depth = depth
        assert not (plain & ~want).any()  # the halving only ever accepts more
        halved += int((want & ~plain).sum())
    # the batches exercise both outcomes, and on the 6-DOF docks (no bone margin) the
    # halving
    assert valid > 10 and invalid > 5
    if name.startswith("sixdof") and not margin:
        assert halved > 5
    if ctx.problem.scene.bone is None:  # keep-out spheres are never halved below the grid
        assert halved == 0


@pytest.mark.parametrize("name", ["bone_across", "solid_fragment", "sixdof_dock"])
def test_rod_screens_are_lower_bounds_and_exact_where_near(name):
    problem = load_scenario(SUITE / f"{name}.json").problem
    ctx = Context(problem, CommonConfig(), "plan")
    sv = ctx.validator.states
    scene = problem.scene
    g = scene.geometry
    rng = np.random.default_rng(3)
    x = ctx.sample_uniform(rng, 64)
    p, r = ctx.poses(x)
    c = sv.check(p, r)
    tips = p[:, None, :] + np.einsum("nij,kj->nki", r, g.platform_joints_mm)
    base = np.broadcast_to(g.base_joints_mm, (64, 6, 3)).reshape(-1, 3)
    bodies = []
    if scene.bone is not None:
        b0, b1 = sv._bone_ends()
        bodies.append((c.rod_bone_clearance_mm, b0, b1, scene.bone.radius_mm, sv._bone_sd))
    if scene.fragment is not None:
        e0, e1 = sv._fragment_ends(p, r)
        bodies.append(
            (
                c.rod_fragment_clearance_mm,
                np.repeat(e0, 6, axis=0),
                np.repeat(e1, 6, axis=0),
                scene.fragment.radius_mm,
                sv._frag_sd,
            )
        )
    assert bodies
    for got, e0, e1, radius, sd in bodies:
        exact = (
            capsule_cylinder_clearance_mm(
                base, tips.reshape(-1, 3), sv._rod_radius, e0, e1, radius
            ).reshape(64, 6)
            - sd
        )
        near = exact < REFINE_BELOW_MM
        np.testing.assert_allclose(got[near], exact[near], atol=1e-9)
        assert np.all(got <= exact + 1e-6)  # exact: golden section, 1e-7 slack
        assert np.all(got[~near] >= REFINE_BELOW_MM - sd - 1e-9)
