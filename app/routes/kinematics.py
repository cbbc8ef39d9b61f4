"""Kinematics: inverse (poses -> rods, hinges, feasibility), forward (rods -> pose), robot."""

from __future__ import annotations

from typing import Any

import numpy as np
from fastapi import APIRouter, Request

from app.jobs import finite_json
from app.reports import geometry_json, pose_report_json
from app.schemas.api_common import error_responses, json_body
from app.schemas.case import RobotSpec
from app.schemas.kinematics_api import ForwardRequest, InverseRequest, KinematicsList
from app.services.records import parse_json_body
from planning.pose import Pose, euler_deg_from_matrix
from planning.robot import forward_kinematics, pose_report

router = APIRouter(tags=["kinematics"])

_PAPER_POSE = {"position_mm": [10.0, 10.0, 560.0], "euler_deg": [12.0, 15.0, 10.0]}


@router.get("/robot/default", summary="The default robot: its parameters and joints")
def robot_default() -> dict[str, Any]:
    spec = RobotSpec()
    return {"robot": spec.model_dump(mode="json"), "geometry": geometry_json(spec.to_geometry())}


@router.post(
    "/kinematics/inverse",
    response_model=KinematicsList,
    summary="Inverse kinematics: rods, twelve hinges, condition number, feasibility per pose",
    openapi_extra=json_body("InverseRequest", {"poses": [_PAPER_POSE]}),
    responses=error_responses(401, 413, 422),
)
async def inverse(request: Request) -> Any:
    body = parse_json_body(InverseRequest, await request.body())
    geometry = body.robot.to_geometry()
    items = [
        finite_json(pose_report_json(pose_report(geometry, p.to_pose()), f"pose {i}"))
        for i, p in enumerate(body.poses)
    ]
    return {"count": len(items), "items": items}


@router.post(
    "/kinematics/forward",
    response_model=KinematicsList,
    summary="Forward kinematics (Newton) of rod-length sets, with the feasibility of the pose "
    "reached; non-converged ones say so",
    openapi_extra=json_body("ForwardRequest", {"rod_lengths_mm": [[691.8] * 6]}),
    responses=error_responses(401, 413, 422),
)
async def forward(request: Request) -> Any:
    body = parse_json_body(ForwardRequest, await request.body())
    geometry = body.robot.to_geometry()
    fk = forward_kinematics(geometry, np.asarray(body.rod_lengths_mm), body.initial_position_mm)
    items = []
    for k in range(len(body.rod_lengths_mm)):
        ok = bool(fk.converged[k]) and bool(np.all(np.isfinite(fk.position_mm[k])))
        item: dict[str, Any] = {
            "converged": ok,
            "iterations": int(fk.iterations[k]),
            "residual_mm": float(fk.residual_mm[k]) if np.isfinite(fk.residual_mm[k]) else None,
            "position_mm": np.round(fk.position_mm[k], 6).tolist() if ok else None,
            "euler_deg": np.round(euler_deg_from_matrix(fk.rotation[k]), 6).tolist()
            if ok
            else None,
            "feasible": None,  # unknown: no pose was found
            "condition_number": None,
            "violations": [],
        }
        if ok:  # the pose the rods reach, checked against the limits like an inverse pose
            pose = Pose(np.asarray(fk.position_mm[k], float), np.asarray(fk.rotation[k], float))
            report = pose_report_json(pose_report(geometry, pose), f"rod set {k}")
            for key in ("feasible", "condition_number", "violations"):
                item[key] = report[key]
        items.append(finite_json(item))
    return {"count": len(items), "items": items}
