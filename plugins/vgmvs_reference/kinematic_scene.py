"""A scene with nothing in it but a target pose and a task motion: enough for the oracle and the loop."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from vgmvs.interfaces import Robot, Scene
from vgmvs.poseconfig import PoseSpec
from vgmvs.task import LinearTask, run_linear_task


class KinematicSceneConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    # TCP target pose; the default looks straight down (TCP z = camera z = world -z) 0.3 m above the origin
    target: PoseSpec = PoseSpec(position=(0.0, 0.0, 0.3), quat_xyzw=(1.0, 0.0, 0.0, 0.0))
    look_at_distance: float = Field(0.15, gt=0)  # metres along the camera axis to the look-at point
    task: LinearTask = LinearTask()


class KinematicScene(Scene):
    name = "kinematic_scene"

    def __init__(self, config: KinematicSceneConfig) -> None:
        self.config = config
        self._robot: Robot | None = None

    def build(self, robot: Robot) -> None:
        self._robot = robot

    def target_ee_pose(self) -> np.ndarray:
        return self.config.target.matrix()

    def look_at_point(self) -> np.ndarray:
        T_w_c0 = self.target_ee_pose() @ self._robot.T_e_c
        return T_w_c0[:3, 3] + self.config.look_at_distance * T_w_c0[:3, 2]

    def run_task(self, robot: Robot, T_w_e_start: np.ndarray) -> bool:
        return run_linear_task(robot, self.target_ee_pose(), self.config.task)
