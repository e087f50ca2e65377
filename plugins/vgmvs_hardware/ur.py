"""``ur``: a Universal Robots arm (CB3 / e-Series) through RTDE with ur_rtde, with any registered camera.

- A servo thread streams ``servoL`` setpoints toward the newest goal at ``frequency_hz``, timed by the SDK's
  ``initPeriod`` / ``waitPeriod``, from connect to close: the arm keeps moving while the loop captures and
  estimates. ``command`` only sets the goal. Each setpoint is at most ``max_linear_speed`` / ``max_angular_speed``
  times the period from the last one, and the controller's servo (lookahead filter, gain) follows the stream.
  All control-interface calls that move the arm (``servoL``, ``servoStop``) are made under one lock.
- Poses are the TCP configured on the pendant in the base frame: ``[x, y, z, rx, ry, rz]`` (metres, rotation
  vector), converted to and from T_w_e.
- Errors: ``isProtectiveStopped`` -> ``protective_stop``, ``isEmergencyStopped`` -> ``emergency_stop``, a lost
  RTDE link -> ``connection_lost``, the control script no longer running or a refused ``servoL`` (the servo
  thread's error) -> ``robot_error``; ``advance`` checks them every 2 ms.
- Recovery (``recover: true``): ``reset`` pauses the stream, reconnects a lost link, and after a protective stop
  unlocks it through the dashboard server and uploads the control script again; an emergency stop needs a person
  and stays an error. Then a blocking ``moveL``, and the stream resumes.
"""

from __future__ import annotations

import threading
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


def next_setpoint(T_w_s: np.ndarray, T_w_goal: np.ndarray, period: float, v_max: float, w_max: float) -> np.ndarray:
    """The setpoint T_w_s moved toward the goal by at most v_max / w_max (m/s, rad/s) times ``period`` (s)."""
    T_s_goal = se3.inv(T_w_s) @ T_w_goal
    dist, ang = se3.translation_norm(T_s_goal), se3.angle(T_s_goal)
    factor = min(1.0, v_max * period / dist if dist > 0 else 1.0, w_max * period / ang if ang > 0 else 1.0)
    return T_w_goal.copy() if factor >= 1.0 else se3.interpolate(T_w_s, T_w_goal, factor)


class ServoStream:
    """The thread that sends one ``servoL`` setpoint per RTDE period toward the newest goal (none: it idles)."""

    def __init__(self, robot: URRobot) -> None:
        self.robot = robot
        self.lock = threading.Lock()  # goal, setpoint and every servoL / servoStop
        self.goal: np.ndarray | None = None
        self.setpoint: np.ndarray | None = None
        self.error: RobotError | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self.error = None
        self._thread = threading.Thread(target=self._run, name="vgmvs-ur-servo", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._thread = None

    def set_goal(self, T_w_e_goal: np.ndarray, T_w_e_now: np.ndarray) -> None:
        with self.lock:
            if self.setpoint is None:
                self.setpoint = T_w_e_now
            self.goal = T_w_e_goal.copy()

    def halt(self, control: Any) -> None:
        """No goal any more, and the controller's servo stopped (no setpoint is in flight: same lock)."""
        with self.lock:
            self.goal = self.setpoint = None
            control.servoStop()

    def _run(self) -> None:
        robot, cfg = self.robot, self.robot.config
        control = robot._c
        period = 1.0 / cfg.frequency_hz
        t_last = robot.time()
        try:
            while not self._stop.is_set():
                start = control.initPeriod()
                now = robot.time()
                # the step follows the time that passed (one period, unless a period overran; capped at two so
                # a stall is not made up in one jump)
                dt, t_last = min(now - t_last, 2.0 * period), now
                with self.lock:
                    if self.goal is not None and dt > 0:
                        self.setpoint = next_setpoint(self.setpoint, self.goal, dt, cfg.max_linear_speed,
                                                      cfg.max_angular_speed)
                        if not control.servoL(matrix_to_pose(self.setpoint), 0.0, 0.0, period,
                                              cfg.servo_lookahead_s, cfg.servo_gain):
                            self.goal = self.setpoint = None
                            raise RobotError("servoL was refused (a stop, or the control script ended)",
                                             reason="robot_error")
                control.waitPeriod(start)
        except RobotError as exc:
            self.error = exc
        except Exception as exc:  # a dead stream must surface in the loop, not in a thread's traceback
            self.error = RobotError(f"the servo stream failed: {type(exc).__name__}: {exc}", reason="robot_error")


class URRobot(HardwareArm):
    """See the module docstring."""

    name = "ur"
    extra = UR

    def __init__(self, config: URConfig) -> None:
        self._control_mod, self._receive_mod, self._dashboard_mod = _sdk()
        self._c: Any = None  # RTDEControlInterface
        self._r: Any = None  # RTDEReceiveInterface
        self.stream = ServoStream(self)
        super().__init__(config)

    def _connect(self) -> None:
        cfg = self.config
        try:
            self._r = self._receive_mod.RTDEReceiveInterface(cfg.host, cfg.frequency_hz)
            self._c = self._control_mod.RTDEControlInterface(cfg.host, cfg.frequency_hz)
        except RuntimeError as exc:
            raise RobotError(f"cannot connect to the UR at {cfg.host}: {exc} (remote control on? "
                             "docs/real_robot.md)", reason="connection_lost") from None
        self.stream.start()

    def _disconnect(self) -> None:
        self.stream.stop()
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
        self.stream.set_goal(T_w_e_goal, self._read_pose())

    def _check(self) -> None:
        if not (self._r.isConnected() and self._c.isConnected()):
            raise RobotError("lost the RTDE connection", reason="connection_lost")
        if self._r.isEmergencyStopped():
            raise RobotError("the UR is emergency-stopped", reason="emergency_stop")
        if self._r.isProtectiveStopped():
            raise RobotError("the UR is protective-stopped (safety limit or contact); reset() unlocks it",
                             reason="protective_stop")
        if self.stream.error is not None:
            raise self.stream.error
        if not self._c.isProgramRunning():
            raise RobotError("the RTDE control script stopped running (the pendant took over?)", reason="robot_error")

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
        self.stream.stop()  # moveL and servoL do not mix; the stream resumes after the move
        self.stream.halt(self._c)
        if cfg.recover:
            self._recover()
        self._check()
        if not self._c.moveL(matrix_to_pose(T_w_e), cfg.reset_speed, cfg.reset_acceleration):
            self._check()
            raise RobotError("moveL to the reset pose was refused", reason="unreachable")
        self.stream.start()

    def _halt(self) -> None:
        if self._c is not None:
            self.stream.halt(self._c)
