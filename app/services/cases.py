"""Case schema -> planning problem."""

from __future__ import annotations

import numpy as np

from app.schemas.case import CaseSpec
from planning.scene import BoneCylinder, Box, FragmentCylinder, PlanningProblem, Scene, Sphere


def scene_from_case(case: CaseSpec) -> Scene:
    """Build the core's scene; safety margins are folded into effective radii here."""
    bone = None
    if case.bone_cylinder is not None:
        b = case.bone_cylinder
        bone = BoneCylinder(
            center_xy_mm=np.asarray(b.center_xy_mm, dtype=float),
            radius_mm=b.radius_mm + b.safety_distance_mm,
            z_min_mm=b.z_min_mm,
            z_max_mm=b.z_max_mm,
        )
    fragment = None
    if case.fragment is not None:
        fragment = FragmentCylinder(
            radius_mm=case.fragment.radius_mm, length_mm=case.fragment.length_mm
        )
    return Scene(
        workspace=Box(
            np.asarray(case.workspace.low_mm, float), np.asarray(case.workspace.high_mm, float)
        ),
        geometry=case.robot.to_geometry(),
        spheres=tuple(
            Sphere(np.asarray(o.center_mm, float), o.effective_radius_mm, o.name)
            for o in case.obstacles
        ),
        bone=bone,
        fragment=fragment,
        goal_tolerance_mm=case.goal_tolerance_mm,
    )


def problem_from_case(case: CaseSpec) -> PlanningProblem:
    return PlanningProblem(
        scene=scene_from_case(case), start=case.start.to_pose(), goal=case.goal.to_pose()
    )
