"""``franka``: a Franka Panda / FR3 through FCI with franky (franky-control), with any registered camera.

Why franky and not pylibfranka (docs/real_robot.md): the loop sends a new Cartesian goal every tick, and
``franky.Robot.move(motion, asynchronous=True)`` takes over the running motion with a new jerk-limited one
(Ruckig) inside libfranka's 1 kHz loop, in C++; pylibfranka would have us write that 1 kHz motion generator in
Python. The two cannot share a process (they register the same pybind11 types), so vgmvs uses franky only.

- ``command`` starts an absolute ``CartesianMotion`` that holds its target (``return_when_finished=False``),
  asynchronously: the vendor's motion generation tracks the newest goal under the robot's dynamics limits,
  scaled by ``relative_dynamics_factor`` and capped at ``max_linear_speed`` / ``max_angular_speed``.
- Errors: a ``ControlException`` from the running motion (franky re-raises it in ``poll_motion`` / ``move``) is
  a ``reflex`` (libfranka's reflexes: collision, limits, discontinuities), a joint-limit violation a
  ``joint_limit``; a ``NetworkException`` is ``connection_lost``; anything else franky raises is ``robot_error``.
- Recovery: ``reset`` calls libfranka's automatic error recovery when the robot has errors (``recover: true``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vgmvs.config import ConfigError
from vgmvs.types import RobotError
from vgmvs_hardware.arm import HardwareArm
from vgmvs_hardware.config import FRANKA, FrankaConfig


def _franky() -> Any:
    try:
        import franky
    except ImportError as exc:  # also: pylibfranka imported first in this process
        raise ConfigError(f"robot type 'franka': franky does not import ({exc}); install it with {FRANKA.pip}, "
                          "and do not import pylibfranka in the same process") from None
    return franky


def robot_error(franky: Any, exc: BaseException) -> RobotError:
    """A franky exception as a RobotError with the vendor's reason."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, franky.NetworkException):
        return RobotError(f"lost the FCI connection: {text}", reason="connection_lost")
    if isinstance(exc, franky.ControlException):
        reason = "joint_limit" if "joint_position_limits" in text else "reflex"
        return RobotError(f"libfranka: {text}", reason=reason)
    return RobotError(f"franky {type(exc).__name__}: {text}", reason="robot_error")


class FrankaRobot(HardwareArm):
    """See the module docstring."""

    name = "franka"
    extra = FRANKA

    def __init__(self, config: FrankaConfig) -> None:
        self._sdk = _franky()
        self._robot: Any = None
        super().__init__(config)

    def _call(self, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except self._sdk.Exception as exc:
            raise robot_error(self._sdk, exc) from None

    def _connect(self) -> None:
        f, cfg = self._sdk, self.config
        rt = f.RealtimeConfig.Enforce if cfg.realtime else f.RealtimeConfig.Ignore
        try:
            self._robot = f.Robot(cfg.host, relative_dynamics_factor=f.RelativeDynamicsFactor(
                cfg.relative_dynamics_factor), default_torque_threshold=cfg.collision_torque_nm,
                default_force_threshold=cfg.collision_force_n, realtime_config=rt)
        except f.Exception as exc:
            raise RobotError(f"cannot connect to the Franka at {cfg.host}: {exc} (FCI activated in Desk? "
                             "docs/real_robot.md)", reason="connection_lost") from None
        self._call(self._robot.translation_velocity_limit.set, cfg.max_linear_speed)
        self._call(self._robot.rotation_velocity_limit.set, cfg.max_angular_speed)

    def _disconnect(self) -> None:
        if self._robot is not None:
            try:
                self._robot.stop()
            except self._sdk.Exception:
                pass  # already stopped by a reflex or a lost link
            self._robot = None

    def _read_pose(self) -> np.ndarray:
        pose = self._call(lambda: self._robot.current_pose)
        return np.asarray(pose.end_effector_pose.matrix, dtype=np.float64)

    def _motion(self, T_w_e: np.ndarray, hold: bool, factor: float = 1.0) -> Any:
        f = self._sdk
        return f.CartesianMotion(f.RobotPose(f.Affine(np.ascontiguousarray(T_w_e))), f.ReferenceType.Absolute,
                                 relative_dynamics_factor=f.RelativeDynamicsFactor(factor),
                                 return_when_finished=not hold)

    def _send(self, T_w_e_goal: np.ndarray) -> None:
        self._call(self._robot.move, self._motion(T_w_e_goal, hold=True), asynchronous=True)

    def _check(self) -> None:
        self._call(self._robot.poll_motion)  # re-raises what ended the running motion (a reflex, a lost link)
        if self._robot.has_errors:
            raise RobotError("the Franka reports errors (reflex); reset() recovers", reason="reflex")

    def _move_to(self, T_w_e: np.ndarray) -> None:
        cfg = self.config
        if self._robot.has_errors:
            if not cfg.recover:
                raise RobotError("the Franka has errors and recover is false", reason="reflex")
            if not self._call(self._robot.recover_from_errors):
                raise RobotError("libfranka's automatic error recovery failed", reason="reflex")
        factor = min(1.0, cfg.reset_speed / cfg.max_linear_speed)  # of the servoing limits set at connect
        self._call(self._robot.move, self._motion(T_w_e, hold=False, factor=factor), asynchronous=True)
        if not self._call(self._robot.join_motion, cfg.reset_timeout_s):
            self._halt()
            raise RobotError(f"reset move did not finish within {cfg.reset_timeout_s} s", reason="robot_error")

    def _halt(self) -> None:
        if self._robot is not None:
            self._call(self._robot.stop)
