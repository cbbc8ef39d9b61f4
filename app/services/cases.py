"""Case schema -> planning problem."""

from __future__ import annotations

import dataclasses

import numpy as np

from app.schemas.case import BoneCylinder as BoneSpec
from app.schemas.case import CaseSpec, FieldProblem, FragmentSpec
from planning.errors import InvalidInputError
from planning.mesh import TriangleMesh
from planning.robot import HexapodGeometry, choose_strut_sizes, rod_lengths_mm
from planning.scene import (
    BoneCylinder,
    Box,
    FragmentCylinder,
    PlanningProblem,
    Scene,
    Sphere,
    docking_problem,
)
from planning.validity import StateValidator


def _loaded_mesh(name: str, part: BoneSpec | FragmentSpec) -> TriangleMesh | None:
    """The mesh a case part refers to, as loaded by :func:`app.schemas.case.attach_meshes`."""
    ref = part.mesh_id or part.mesh_file
    if ref is None:
        return None
    if part._mesh is None:
        kind = "mesh_id" if part.mesh_id else "mesh_file"
        raise InvalidInputError(f"{name}.{kind} {ref!r}: the mesh is not loaded")
    return part._mesh


def scene_from_case(case: CaseSpec) -> Scene:
    """Build the core's scene (no dock points; see :func:`problem_from_case`).

    A sphere's safety margin is folded into its effective radius (a ball offset by a
    ball is a ball); the bone keeps its true radius and carries its safety distance
    as a uniform offset, and so does the fragment. A part with a mesh reference
    carries the mesh loaded into the case (:func:`app.schemas.case.attach_meshes`).
    """
    bone = None
    if case.bone_cylinder is not None:
        b = case.bone_cylinder
        bone = BoneCylinder(
            center_xy_mm=np.asarray(b.center_xy_mm, dtype=float),
            radius_mm=b.radius_mm,
            z_min_mm=b.z_min_mm,
            z_max_mm=b.z_max_mm,
            safety_distance_mm=b.safety_distance_mm,
            mesh=_loaded_mesh("bone_cylinder", b),
        )
    fragment = None
    if case.fragment is not None:
        fragment = FragmentCylinder(
            radius_mm=case.fragment.radius_mm,
            length_mm=case.fragment.length_mm,
            safety_distance_mm=case.fragment.safety_distance_mm,
            mesh=_loaded_mesh("fragment", case.fragment),
        )
    geometry = geometry_from_case(case)
    if case.follow_up is not None:  # a follow-up: platform joints in the fragment frame
        from planning.residual import geometry_with_mounting

        geometry = geometry_with_mounting(geometry, case.follow_up.mounting.to_pose())
    return Scene(
        workspace=Box(
            np.asarray(case.workspace.low_mm, float), np.asarray(case.workspace.high_mm, float)
        ),
        geometry=geometry,
        spheres=tuple(
            Sphere(np.asarray(o.center_mm, float), o.effective_radius_mm, o.name)
            for o in case.obstacles
        ),
        bone=bone,
        fragment=fragment,
        goal_tolerance_mm=case.goal_tolerance_mm,
        treatment=case.treatment(),
    )


def geometry_from_case(case: CaseSpec) -> HexapodGeometry:
    """The robot of a case, with its strut sizes mounted.

    Each strut is in its declared size (``robot.strut_start_sizes``), else in the
    smallest size that holds its start and goal lengths, else the smallest that holds
    its start length (:func:`planning.robot.choose_strut_sizes`).

    Raises
    ------
    planning.errors.InvalidInputError
        A strut's start length fits no size, or not its declared one.
    """
    g = case.robot.to_geometry()
    if not case.robot.strut_sizes:
        return g
    sizes = tuple(sz.to_size() for sz in case.robot.strut_sizes)
    ends = [case.start.to_pose(), case.goal.to_pose()]
    lengths = rod_lengths_mm(
        g, np.stack([p.position_mm for p in ends]), np.stack([p.rotation for p in ends])
    )
    active = choose_strut_sizes(sizes, lengths[0], lengths[1], case.robot.declared_start_sizes())
    return dataclasses.replace(g, strut_sizes=sizes, strut_active_sizes=active)


def problem_from_case(case: CaseSpec) -> PlanningProblem:
    """The planning problem of a case.

    With a bone cylinder the problem docks (:func:`planning.scene.docking_problem`):
    the start and the goal may touch the bone, and the bone's safety offset tapers to
    0 near them; everywhere else it holds in full.
    """
    scene = scene_from_case(case)
    start, goal = case.start.to_pose(), case.goal.to_pose()
    if case.bone_cylinder is not None:
        return docking_problem(scene, start, goal)
    return PlanningProblem(scene=scene, start=start, goal=goal)


def collision_problems(case: CaseSpec) -> list[FieldProblem]:
    """Start and goal against the planner's own collision rules, as field problems.

    Everything :class:`planning.validity.StateValidator` checks about obstacles
    (offset bone, solid fragment, rods and rings against spheres, bone and fragment)
    except the reference point against the spheres, which
    :func:`app.schemas.case.reachability_problems` words itself. The rules are the
    planner's, dock points included, so a case passes this check exactly when its
    ends are collision-free for the planner.
    """
    problem = problem_from_case(case)
    sv = StateValidator(problem.scene)
    out: list[FieldProblem] = []
    for field, pose, where in (
        ("start", problem.start, "the start pose"),
        ("goal", problem.goal, "the goal pose"),
    ):
        check = sv.check(pose.position_mm, pose.rotation)
        for message in sv.collision_reasons(check, f" at {where}", point_spheres=False):
            out.append(
                FieldProblem(
                    field=f"{field}.position_mm",
                    message=message,
                    value=[float(x) for x in pose.position_mm],
                    limit=0.0,
                )
            )
    return out
