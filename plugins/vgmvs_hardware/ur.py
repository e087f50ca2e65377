"""``ur``: a Universal Robots arm (CB3 / e-Series) through RTDE with ur_rtde, with any registered camera.

- ``command`` sets the goal; ``advance(dt)`` streams ``servoL`` setpoints toward it at ``frequency_hz``, timed by
  the SDK's ``initPeriod`` / ``waitPeriod``. Each setpoint is at most ``max_linear_speed`` / ``max_angular_speed``
  times the period from the last one, and the controller's servo (lookahead filter, gain) follows the stream.
- Poses are the TCP configured on the pendant in the base frame: ``[x, y, z, rx, ry, rz]`` (metres, rotation
  vector), converted to and from T_w_e.
- Errors: ``isProtectiveStopped`` -> ``protective_stop``, ``isEmergencyStopped`` -> ``emergency_stop``, a lost
  RTDE link -> ``connection_lost``, the control script no longer running -> ``robot_error``.
- Recovery (``recover: true``): ``reset`` reconnects a lost link, and after a protective stop unlocks it through
  the dashboard server and uploads the control script again. An emergency stop needs a person; it stays an error.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vgmvs import se3
from vgmvs.config import ConfigError
from vgmvs.types import RobotError
from vgmvs_hardware.arm import HardwareArm
from vgmvs_hardware.config import UR, URConfig


def _sdk() -> tuple[Any, Any, Any]:
    try:
        import dashboard_client
        import rtde_control
        import rtde_receive
    except ImportError as exc:
        raise ConfigError(f"robot type 'ur': ur_rtde does not import ({exc}); install it with {UR.pip}") from None
    return rtde_control, rtde_receive, dashboard_client


def pose_to_matrix(pose: list[float]) -> np.ndarray:
    """UR ``[x, y, z, rx, ry, rz]`` (m, rotation vector) -> T_w_e."""
    p = np.asarray(pose, dtype=np.float64)
    return se3.make(se3.rotvec_to_matrix(p[3:6]), p[:3])


def matrix_to_pose(T: np.ndarray) -> list[float]:
    """T_w_e -> UR ``[x, y, z, rx, ry, rz]``."""
    return [float(v) for v in (*T[:3, 3], *se3.matrix_to_rotvec(T[:3, :3]))]


class URRobot(HardwareArm):
    """See the module docstring."""

    name = "ur"
    extra = UR

    def __init__(self, config: URConfig) -> None:
        self._control_mod, self._receive_mod, self._dashboard_mod = _sdk()
        self._c: Any = None  # RTDEControlInterface
        self._r: Any = None  # RTDEReceiveInterface
        self._goal: np.ndarray | None = None
        self._setpoint: np.ndarray | None = None
        super().__init__(config)

    def _connect(self) -> None:
        cfg = self.config
        try:
            self._r = self._receive_mod.RTDEReceiveInterface(cfg.host, cfg.frequency_hz)
            self._c = self._control_mod.RTDEControlInterface(cfg.host, cfg.frequency_hz)
        except RuntimeError as exc:
            raise RobotError(f"cannot connect to the UR at {cfg.host}: {exc} (remote control on? "
                             "docs/real_robot.md)", reason="connection_lost") from None

    def _disconnect(self) -> None:
        if self._c is not None:
            try:
                self._c.servoStop()
                self._c.stopScript()
            finally:
                self._c.disconnect()
                self._c = None
        if self._r is not None:
            self._r.disconnect()
            self._r = None

    def _read_pose(self) -> np.ndarray:
        return pose_to_matrix(self._r.getActualTCPPose())

    def _send(self, T_w_e_goal: np.ndarray) -> None:
        if self._setpoint is None:
            self._setpoint = self._read_pose()
        self._goal = T_w_e_goal.copy()

    def _check(self) -> None:
        if not (self._r.isConnected() and self._c.isConnected()):
            raise RobotError("lost the RTDE connection", reason="connection_lost")
        if self._r.isEmergencyStopped():
            raise RobotError("the UR is emergency-stopped", reason="emergency_stop")
        if self._r.isProtectiveStopped():
            raise RobotError("the UR is protective-stopped (safety limit or contact); reset() unlocks it",
                             reason="protective_stop")
        if not self._c.isProgramRunning():
            raise RobotError("the RTDE control script stopped running (the pendant took over?)", reason="robot_error")

    def _next_setpoint(self, period: float) -> np.ndarray:
        """The newest setpoint moved toward the goal by at most the speed limits times one period."""
        cfg = self.config
        T_s_goal = se3.inv(self._setpoint) @ self._goal
        dist, ang = se3.translation_norm(T_s_goal), se3.angle(T_s_goal)
        factor = min(1.0, cfg.max_linear_speed * period / dist if dist > 0 else 1.0,
                     cfg.max_angular_speed * period / ang if ang > 0 else 1.0)
        return self._goal.copy() if factor >= 1.0 else se3.interpolate(self._setpoint, self._goal, factor)

    def _track(self, until: float) -> None:
        cfg = self.config
        period = 1.0 / cfg.frequency_hz
        while self.time() < until:
            start = self._c.initPeriod()
            self._check()
            if self._goal is not None:
                self._setpoint = self._next_setpoint(period)
                if not self._c.servoL(matrix_to_pose(self._setpoint), 0.0, 0.0, period, cfg.servo_lookahead_s,
                                      cfg.servo_gain):
                    self._check()
                    raise RobotError("servoL was refused", reason="robot_error")
            self._c.waitPeriod(start)

    def _recover(self) -> None:
        cfg = self.config
        if not (self._r.isConnected() and self._c.isConnected()):
            if not (self._r.reconnect() and self._c.reconnect()):
                raise RobotError(f"cannot reconnect to the UR at {cfg.host}", reason="connection_lost")
        if self._r.isEmergencyStopped():
            raise RobotError("the UR is emergency-stopped: release the button and restart it on the pendant",
                             reason="emergency_stop")
        if self._r.isProtectiveStopped():
            dashboard = self._dashboard_mod.DashboardClient(cfg.host)
            dashboard.connect()
            try:
                dashboard.closeSafetyPopup()
                dashboard.unlockProtectiveStop()
            finally:
                dashboard.disconnect()
            if self._r.isProtectiveStopped():
                raise RobotError("the protective stop did not unlock (the controller allows it 5 s after the "
                                 "stop)", reason="protective_stop")
        if not self._c.isProgramRunning() and not self._c.reuploadScript():
            raise RobotError("could not upload the RTDE control script again", reason="robot_error")

    def _move_to(self, T_w_e: np.ndarray) -> None:
        cfg = self.config
        if cfg.recover:
            self._recover()
        self._check()
        self._c.servoStop()
        if not self._c.moveL(matrix_to_pose(T_w_e), cfg.reset_speed, cfg.reset_acceleration):
            self._check()
            raise RobotError("moveL to the reset pose was refused", reason="unreachable")
        self._goal = self._setpoint = None

    def _halt(self) -> None:
        if self._c is not None:
            self._c.servoStop()
        self._goal = self._setpoint = None
