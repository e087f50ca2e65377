"""The predefined task motion after convergence (a short linear move) and its success check."""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from vgmvs import se3
from vgmvs.interfaces import Robot
from vgmvs.types import RobotError


class LinearTask(BaseModel):
    """A straight move of ``length_mm`` along ``axis_e`` (end-effector frame) and its tolerance.

    Success: at the end of the move the TCP is within ``lateral_tol_mm`` of the ideal line (the same move
    started from the true target) and within ``angle_tol_deg`` of its orientation. The tolerances stand
    for the part's real clearance at the port or slot.
    """

    model_config = ConfigDict(extra="forbid")
    axis_e: tuple[float, float, float] = (0.0, 0.0, 1.0)  # unit direction in the TCP frame
    length_mm: float = Field(20.0, ge=0)
    lateral_tol_mm: float = Field(0.5, gt=0)
    angle_tol_deg: float = Field(1.0, gt=0)
    speed_mm_s: float = Field(20.0, gt=0)


def task_errors(T_w_e_end: np.ndarray, T_w_e0_true: np.ndarray, task: LinearTask) -> tuple[float, float]:
    """(lateral mm, angle deg) of the TCP after the move against the ideal end pose."""
    axis = np.asarray(task.axis_e, dtype=np.float64)
    axis /= np.linalg.norm(axis)
    T_w_ideal = T_w_e0_true @ se3.make(t=axis * task.length_mm / 1000.0)
    d = se3.inv(T_w_ideal) @ T_w_e_end
    lateral = d[:3, 3] - np.dot(d[:3, 3], axis) * axis
    return float(np.linalg.norm(lateral) * 1000.0), math.degrees(se3.angle(d))


def move_linear(robot: Robot, task: LinearTask, rate_hz: float = 30.0) -> str | None:
    """Move ``length_mm`` along the task axis from where the robot is, at ``speed_mm_s``, plus a second to
    settle. Returns None, or the message of the RobotError that stopped the move."""
    axis = np.asarray(task.axis_e, dtype=np.float64)
    axis /= np.linalg.norm(axis)
    T_w_goal = robot.ee_pose() @ se3.make(t=axis * task.length_mm / 1000.0)
    dt = 1.0 / rate_hz
    duration = task.length_mm / task.speed_mm_s + 1.0  # the move plus a second to settle
    T_w_start = robot.ee_pose()
    try:
        for i in range(1, int(math.ceil(duration / dt)) + 1):
            alpha = min(1.0, i * dt * task.speed_mm_s / max(task.length_mm, 1e-9))
            robot.command(se3.interpolate(T_w_start, T_w_goal, alpha))
            robot.advance(dt)
    except RobotError as exc:
        return str(exc)
    return None


def run_linear_task(robot: Robot, T_w_e0_true: np.ndarray, task: LinearTask, rate_hz: float = 30.0) -> bool:
    """Move along the task axis from where the robot is, then check the tolerance. Refusals fail the task."""
    if move_linear(robot, task, rate_hz) is not None:
        return False
    lateral_mm, angle_deg = task_errors(robot.ee_pose(), T_w_e0_true, task)
    return lateral_mm < task.lateral_tol_mm and angle_deg < task.angle_tol_deg
