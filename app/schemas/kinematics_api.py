"""Kinematics bodies: inverse kinematics of poses, forward kinematics of rod lengths."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

from app.schemas.case import PoseSpec, RobotSpec

MAX_POSES = 1000
RodLength = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=1.0e4)]
Coord = Annotated[float, Field(allow_inf_nan=False, ge=-1.0e4, le=1.0e4)]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class InverseRequest(_Body):
    robot: RobotSpec = Field(default_factory=RobotSpec, description="default: the default robot")
    poses: list[PoseSpec] = Field(min_length=1, max_length=MAX_POSES)


class ForwardRequest(_Body):
    robot: RobotSpec = Field(default_factory=RobotSpec)
    rod_lengths_mm: list[Annotated[list[RodLength], Field(min_length=6, max_length=6)]] = Field(
        min_length=1, max_length=MAX_POSES, description="N sets of six rod lengths, mm"
    )
    initial_position_mm: Annotated[list[Coord], Field(min_length=3, max_length=3)] = Field(
        default_factory=lambda: [0.0, 0.0, 600.0],
        description="Newton start (position); the start rotation is the identity",
    )


class KinematicsList(BaseModel):
    count: int
    items: list[dict[str, Any]]
