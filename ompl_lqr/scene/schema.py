"""What the two YAML schemas share: a scene (:mod:`.scene`) and an assembly scenario
(:mod:`ompl_lqr.mission.scenario`) are both strict pydantic models built of the pieces below and
both start with :class:`FileHeader` (name, robot, and how keep-outs are grown for it).
"""
from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, field_validator

from .. import resources
from .keepouts import Inflation

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Factor = Annotated[float, Field(ge=1, allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
PositiveVec3 = tuple[Positive, Positive, Positive]


class Spec(BaseModel):
    """A part of a file: unknown keys are errors, values are frozen once read."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class FileHeader(Spec):
    """The fields a scene and a scenario both have."""

    name: str
    description: str = ""
    robot: str = "astrobee_arm"          # a shipped robot (data/robots/<robot>.yaml)
    robot_radius: NonNegative = 0.25      # the base is a ball of this radius for the planners [m]
    safety_factor: Factor = 1.0           # the paper's P_obs factor: semi-axes times this, then + the ball
    k_sigma: Positive = 3.0               # confidence scale of keep-out position covariances

    @field_validator("robot")
    @classmethod
    def _shipped_robot(cls, robot: str) -> str:
        if not resources.robot_file(robot).is_file():
            raise ValueError(f"unknown robot {robot!r} (no {robot}.yaml in {resources.data_dir() / 'robots'})")
        return robot

    def inflation(self, margin: float = 0.0) -> Inflation:
        """How the file's keep-outs are grown for the robot; ``margin`` [m] enlarges the ball."""
        return Inflation(self.robot_radius + margin, self.safety_factor, self.k_sigma)
