"""hexaplan planning core: pure numerics (numpy, scipy). No web, database or 3D code.

Units: mm and radians inside; the Euler convention lives in :mod:`planning.units`.
"""

from planning.certify import Certificate, CertificateLimits, certify_trajectory
from planning.errors import InvalidInputError, KinematicsError, PlanningError
from planning.planners import PLANNER_NAMES, PlanResult, PostprocessConfig, Status, plan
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
from planning.scene import (
    BoneCylinder,
    Box,
    FragmentCylinder,
    PlanningProblem,
    Scene,
    Sphere,
    inflated,
    inflated_problem,
)
from planning.schedule import FixatorSettings, fixator_schedule, robot_schedule
from planning.smoothing import SmoothingSettings, smooth_path
from planning.trajectory import FitKind, RodLimits, fit_trajectory
from planning.units import EULER_CONVENTION
from planning.validity import MotionValidator, Resolution, StateValidator, make_validators

__all__ = [
    "EULER_CONVENTION",
    "PLANNER_NAMES",
    "ROTATION_WEIGHT_MM_PER_RAD",
    "BoneCylinder",
    "Box",
    "Certificate",
    "CertificateLimits",
    "FitKind",
    "FixatorSettings",
    "ForwardKinematics",
    "FragmentCylinder",
    "HexapodGeometry",
    "InvalidInputError",
    "InverseKinematics",
    "KinematicsError",
    "LimitKind",
    "LimitViolation",
    "MotionValidator",
    "PlanResult",
    "PlanningError",
    "PlanningProblem",
    "Pose",
    "PostprocessConfig",
    "Resolution",
    "RodLimits",
    "Scene",
    "SmoothingSettings",
    "Sphere",
    "StateValidator",
    "Status",
    "certify_trajectory",
    "condition_number",
    "default_geometry",
    "distance_mm",
    "euler_deg_from_matrix",
    "feasibility_reports",
    "feasible_mask",
    "fit_trajectory",
    "fixator_schedule",
    "forward_kinematics",
    "forward_kinematics_path",
    "inflated",
    "inflated_problem",
    "interpolate",
    "inverse_kinematics",
    "jacobian",
    "limit_violations",
    "make_validators",
    "matrix_from_euler_deg",
    "plan",
    "pose_report",
    "quat_wxyz_from_matrix",
    "robot_schedule",
    "rod_lengths_mm",
    "smooth_path",
]
