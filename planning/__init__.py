"""hexaplan planning core: pure numerics (numpy, scipy). No web, database or 3D code.

Units: mm and radians inside; the Euler convention lives in :mod:`planning.units`.
"""

from planning.errors import InvalidInputError, KinematicsError, PlanningError
from planning.pose import (
    ROTATION_WEIGHT_MM_PER_RAD,
    Pose,
    distance_mm,
    euler_deg_from_matrix,
    interpolate,
    matrix_from_euler_deg,
    quat_wxyz_from_matrix,
)
from planning.robot import (
    ForwardKinematics,
    HexapodGeometry,
    InverseKinematics,
    LimitKind,
    LimitViolation,
    condition_number,
    default_geometry,
    feasibility_reports,
    feasible_mask,
    forward_kinematics,
    forward_kinematics_path,
    inverse_kinematics,
    jacobian,
    limit_violations,
    pose_report,
    rod_lengths_mm,
)
from planning.scene import BoneCylinder, Box, FragmentCylinder, PlanningProblem, Scene, Sphere
from planning.units import EULER_CONVENTION

__all__ = [
    "EULER_CONVENTION",
    "ROTATION_WEIGHT_MM_PER_RAD",
    "BoneCylinder",
    "Box",
    "ForwardKinematics",
    "FragmentCylinder",
    "HexapodGeometry",
    "InvalidInputError",
    "InverseKinematics",
    "KinematicsError",
    "LimitKind",
    "LimitViolation",
    "PlanningError",
    "PlanningProblem",
    "Pose",
    "Scene",
    "Sphere",
    "condition_number",
    "default_geometry",
    "distance_mm",
    "euler_deg_from_matrix",
    "feasibility_reports",
    "feasible_mask",
    "forward_kinematics",
    "forward_kinematics_path",
    "interpolate",
    "inverse_kinematics",
    "jacobian",
    "limit_violations",
    "matrix_from_euler_deg",
    "pose_report",
    "quat_wxyz_from_matrix",
    "rod_lengths_mm",
]
