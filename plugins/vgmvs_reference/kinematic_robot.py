"""A free-flying camera on a perfect Cartesian robot: exact tracking under velocity limits, no images."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from vgmvs import se3
from vgmvs.interfaces import Robot
from vgmvs.poseconfig import PoseSpec
from vgmvs.types import Frame, RobotError


class KinematicRobotConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    mount: PoseSpec = PoseSpec(position=(0.0, 0.05, 0.0))  # nominal camera pose in the TCP frame (T_e_c)
    mount_error_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)  # true mount = nominal shifted by this (camera frame)
    mount_error_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # ... and rotated by this rotation vector
    max_linear_speed: float = Field(0.25, gt=0)  # m/s
    max_angular_speed: float = Field(1.0, gt=0)  # rad/s
    workspace_min: tuple[float, float, float] = (-2.0, -2.0, -2.0)  # metres, world box the TCP must stay in
    workspace_max: tuple[float, float, float] = (2.0, 2.0, 2.0)
    image_hw: tuple[int, int] = (48, 64)  # the camera returns a blank image of this size
    fx: float = 60.0  # pixels; fy = fx, principal point at the image centre


class KinematicRobot(Robot):
    """Tracks the latest goal in a straight line (SLERP for rotation) at no more than the speed limits."""

    name = "kinematic"

    def __init__(self, config: KinematicRobotConfig) -> None:
        self.config = config
        self._T_e_c = config.mount.matrix()
        error = se3.make(se3.rotvec_to_matrix(np.radians(config.mount_error_deg)),
                         np.array(config.mount_error_mm) / 1000.0)
        self.T_e_c_true = self._T_e_c @ error  # the mount the camera really has
        self._T_w_e = np.eye(4)
        self._goal = np.eye(4)
        self._t = 0.0
        h, w = config.image_hw
        self._K = np.array([[config.fx, 0, (w - 1) / 2], [0, config.fx, (h - 1) / 2], [0, 0, 1.0]])

    @property
    def T_e_c(self) -> np.ndarray:
        return self._T_e_c

    def ee_pose(self) -> np.ndarray:
        return self._T_w_e.copy()

    def true_T_w_c(self) -> np.ndarray:
        return self._T_w_e @ self.T_e_c_true

    def _check_workspace(self, T_w_e: np.ndarray) -> None:
        p = T_w_e[:3, 3]
        if np.any(p < self.config.workspace_min) or np.any(p > self.config.workspace_max):
            raise RobotError(f"goal {np.round(p, 3).tolist()} m is outside the workspace box", "workspace")

    def command(self, T_w_e_goal: np.ndarray) -> None:
        T_w_e_goal = se3.check_pose(T_w_e_goal, "T_w_e_goal")
        self._check_workspace(T_w_e_goal)
        # nearest rotation: goals are products of estimates and poses, and a pose taken verbatim would let
        # round-off in its rotation grow tick after tick (se3.inv assumes an orthonormal rotation)
        self._goal = se3.make(se3.rotvec_to_matrix(se3.matrix_to_rotvec(T_w_e_goal[:3, :3])), T_w_e_goal[:3, 3])

    def stop(self) -> None:
        """Hold the current pose: the latest goal is dropped."""
        self._goal = self._T_w_e.copy()

    def advance(self, dt: float) -> None:
        T_e_goal = se3.inv(self._T_w_e) @ self._goal
        dist = se3.translation_norm(T_e_goal)
        ang = se3.angle(T_e_goal)
        # one factor for both parts, so translation and rotation arrive together
        factor = min(1.0,
                     self.config.max_linear_speed * dt / dist if dist > 0 else 1.0,
                     self.config.max_angular_speed * dt / ang if ang > 0 else 1.0)
        self._T_w_e = self._goal.copy() if factor >= 1.0 else se3.interpolate(self._T_w_e, self._goal, factor)
        self._t += dt

    def capture(self) -> Frame:
        h, w = self.config.image_hw
        return Frame(rgb=np.zeros((h, w, 3), np.uint8), K=self._K.copy(), timestamp=self._t,
                     T_w_c=self.true_T_w_c(), T_w_e=self.ee_pose())

    def time(self) -> float:
        return self._t

    def reset(self, T_w_e: np.ndarray) -> None:
        self._T_w_e = se3.check_pose(T_w_e, "T_w_e").copy()
        self._goal = self._T_w_e.copy()

