"""What a real arm shares, whatever its vendor: the composed camera, the clock, the loop's pacing, stop and close.

The robot's clock is the host's monotonic clock (``CLOCK``; the tests swap in a simulated one that the fake SDKs
share). ``advance(dt)`` waits until the tick's deadline while it watches the vendor's error state, so the loop
runs at its rate on a real arm as it does in simulation; a tick that took longer than dt is not made up for.
"""

from __future__ import annotations

import abc
import time
from typing import Any

import numpy as np

from vgmvs import se3
from vgmvs.interfaces import Camera, Robot
from vgmvs.types import Frame, RobotError
from vgmvs_hardware.config import HardwareArmConfig
from vgmvs_hardware.pose_history import PoseHistory


class WallClock:
    """The host's monotonic clock (s) and a sleep on it."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


CLOCK: Any = WallClock()  # module-level so a test can swap it for a simulated one; read it as arm.CLOCK, not by name


class HardwareArm(Robot):
    """A vendor arm with a composed camera. Subclasses talk to the SDK; this class keeps the contract."""

    poll_s = 0.002  # how often advance() looks at the vendor's error state while it waits

    def __init__(self, config: HardwareArmConfig) -> None:
        self.config = config
        self._T_e_c = config.mount.matrix()
        self._deadline: float | None = None
        self.camera: Camera = config.camera.build()
        self.camera.bind_clock(self.time)
        self.last_command_time: float | None = None  # robot clock at the latest command() (robot check)
        # measured poses on the robot's clock, to pose each frame at its exposure (pose_history.py)
        self.poses = PoseHistory(span_s=config.pose_history_s)
        self._connect()
        try:
            self.camera.start()
        except BaseException:
            self._disconnect()
            raise

    # ----- vendor side -----
    @abc.abstractmethod
    def _connect(self) -> None:
        """Open the SDK's connection (raise RobotError(reason="connection_lost") when it cannot)."""

    @abc.abstractmethod
    def _disconnect(self) -> None:
        """Stop motion and close the connection."""

    @abc.abstractmethod
    def _read_pose(self) -> np.ndarray:
        """T_w_e measured by the controller (world = the robot's base frame)."""

    @abc.abstractmethod
    def _send(self, T_w_e_goal: np.ndarray) -> None:
        """Hand the goal to the vendor's motion generation, non-blocking."""

    @abc.abstractmethod
    def _check(self) -> None:
        """Raise RobotError with the vendor's error state mapped to a reason, if there is one."""

    @abc.abstractmethod
    def _move_to(self, T_w_e: np.ndarray) -> None:
        """Blocking move to T_w_e at config.reset_speed, after recovering from errors where the SDK can."""

    def _track(self, until: float) -> None:
        """Keep the motion going until the robot clock reads ``until`` (vendors that stream setpoints)."""
        while CLOCK.now() < until:
            self._check()
            self._measure()
            CLOCK.sleep(min(self.poll_s, until - CLOCK.now()))

    def _halt(self) -> None:  # noqa: B027 - vendors override
        """Stop the current motion now (vendor stop)."""

    # ----- Robot -----
    @property
    def T_e_c(self) -> np.ndarray:
        return self._T_e_c

    def time(self) -> float:
        return CLOCK.now()

    def ee_pose(self) -> np.ndarray:
        return self._measure()

    def _measure(self) -> np.ndarray:
        """Read the TCP pose and keep it in the history."""
        T_w_e = self._read_pose()
        self.poses.add(CLOCK.now(), T_w_e)
        return T_w_e

    def command(self, T_w_e_goal: np.ndarray) -> None:
        T_w_e_goal = se3.check_pose(T_w_e_goal, "T_w_e_goal")
        self._check()
        self._send(T_w_e_goal)
        self.last_command_time = self.time()

    def advance(self, dt: float) -> None:
        now = CLOCK.now()
        deadline = (self._deadline if self._deadline is not None else now) + dt
        self._deadline = max(deadline, now)  # a late tick starts the next period from now, no catching up
        self._track(self._deadline)
        self._check()

    def capture(self) -> Frame:
        frame = self.camera.capture()
        self._measure()  # the pose on arrival, a few ms after the exposure: the history's newest sample
        # the pose at exposure, between the poses measured before and after it (the arm moved meanwhile)
        frame.T_w_e = self.poses.pose_at(frame.timestamp if self.config.pose_at_exposure else CLOCK.now())
        return frame

    def reset(self, T_w_e: np.ndarray) -> None:
        T_w_e = se3.check_pose(T_w_e, "T_w_e")
        self._move_to(T_w_e)
        T_e_goal = se3.inv(self._read_pose()) @ T_w_e
        if se3.translation_norm(T_e_goal) * 1000.0 > self.config.reset_tol_mm:
            raise RobotError(f"reset ended {se3.translation_norm(T_e_goal) * 1000.0:.2f} mm from its goal "
                             f"(reset_tol_mm {self.config.reset_tol_mm})", reason="unreachable")
        self._deadline = None
        self.poses.clear()  # the blocking move is not paced: its poses are not in the history
        self._measure()

    def stop(self) -> None:
        """Stop moving now (the safety layer calls it on any fault)."""
        self._halt()

    def close(self) -> None:
        try:
            self.camera.close()
        finally:
            self._disconnect()
