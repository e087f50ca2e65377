"""Fakes of the vendor connections, with the SDKs' own signatures (test_fake_signatures checks them against the
installed franky and ur_rtde), on a simulated clock that the plugins' CLOCK shares. What they share with the
rehearsal's cell (scripts/rehearsal_cell.py) is in vgmvs_hardware.simulated.

Only the classes that open a network connection are faked (``franky.Robot``, ``rtde_control.RTDEControlInterface``,
``rtde_receive.RTDEReceiveInterface``, ``dashboard_client.DashboardClient``); franky's data types (Affine,
RobotPose, CartesianMotion, exceptions) are the real ones. The simulated arm is kinematic: it moves toward its
target at the speed limits as the clock advances.
"""

from __future__ import annotations

import threading

import numpy as np
from pydantic import BaseModel, ConfigDict
from vgmvs_hardware.simulated import (
    Limit,
    SimulatedClock,
    SimulatedDashboard,
    SimulatedRTDEControl,
    SimulatedRTDEReceive,
    URBox,
    check_host,
    ur_pose_to_T,
)

from vgmvs import se3
from vgmvs.interfaces import Camera
from vgmvs.types import Frame

HOME = se3.make(se3.rotvec_to_matrix(np.array([np.pi, 0.0, 0.0])), np.array([0.45, 0.0, 0.35]))


class SimClock(SimulatedClock):
    """Simulated seconds from 1000 s, shared by the plugins (arm.CLOCK) and the fakes (a tick passes a whole RTDE
    period)."""

    def __init__(self) -> None:
        super().__init__(1000.0)


class KinematicArm:
    """A TCP that moves toward a target at linear / angular speed limits as the clock advances."""

    def __init__(self, clock: SimClock, T: np.ndarray = HOME) -> None:
        self.clock = clock
        self.T = T.copy()
        self.target = T.copy()
        self.v, self.w = 1.0, 2.0  # m/s, rad/s
        self._t = clock.now()
        self._lock = threading.Lock()

    def step(self) -> np.ndarray:
        with self._lock:  # the ur plugin's servo thread and the test's thread both move and read it
            return self._step()

    def _step(self) -> np.ndarray:
        dt, self._t = self.clock.now() - self._t, self.clock.now()
        T_rel = se3.inv(self.T) @ self.target
        d, a = se3.translation_norm(T_rel), se3.angle(T_rel)
        f = min(1.0, self.v * dt / d if d > 0 else 1.0, self.w * dt / a if a > 0 else 1.0)
        self.T = self.target.copy() if f >= 1.0 else se3.interpolate(self.T, self.target, f)
        return self.T

    def reached(self, tol: float = 1e-6) -> bool:
        return se3.translation_norm(se3.inv(self.step()) @ self.target) < tol


# ----------------------------------------------------------------------------------------------------- franky
FakeLimit = Limit  # franky.DoubleDynamicsLimit


class FakeFrankyRobot:
    """franky.Robot without FCI. ``fail_next`` (an exception) is raised by the running motion, as libfranka does."""

    clock: SimClock  # set by the fixture
    last: FakeFrankyRobot | None = None

    def __init__(self, fci_hostname, relative_dynamics_factor=1.0, default_torque_threshold=20.0,
                 default_force_threshold=30.0, controller_mode=None, realtime_config=None,
                 kalman_q_process_var=0.0001, kalman_dq_process_var=0.001, kalman_ddq_process_var=0.1,
                 kalman_control_process_var=1.0, kalman_q_obs_var=0.01, kalman_dq_obs_var=0.1,
                 kalman_q_d_obs_var=0.0001, kalman_dq_d_obs_var=0.0001, kalman_ddq_d_obs_var=0.0001,
                 kalman_control_adaptation_rate=0.1):
        check_host(fci_hostname)
        self.fci_hostname = fci_hostname
        self.init_kwargs = {"relative_dynamics_factor": relative_dynamics_factor,
                            "default_torque_threshold": default_torque_threshold,
                            "default_force_threshold": default_force_threshold, "realtime_config": realtime_config}
        self.arm = KinematicArm(self.clock)
        self.translation_velocity_limit = FakeLimit(3.0)
        self.rotation_velocity_limit = FakeLimit(2.5)
        self.moves: list[tuple[float, np.ndarray, bool, bool]] = []  # (time, target, asynchronous, holds)
        self.fail_next: Exception | None = None
        self.has_errors = False
        self.recoveries = 0
        self.stops = 0
        self._in_motion = False
        FakeFrankyRobot.last = self

    @property
    def current_pose(self):
        import franky

        return franky.RobotPose(franky.Affine(self.arm.step()))

    def _raise_pending(self) -> None:
        if self.fail_next is not None:
            exc, self.fail_next = self.fail_next, None
            self.has_errors, self._in_motion = True, False
            raise exc

    def move(self, motion, asynchronous=False, limit_rate=False, cutoff_frequency=100.0):
        import franky

        self._raise_pending()
        if self.has_errors:
            raise franky.ControlException("libfranka: Move command rejected: robot in Reflex mode")
        target = np.asarray(motion.target.pose.end_effector_pose.matrix)
        self.arm.step()
        self.arm.target = target
        scale = motion.relative_dynamics_factor.velocity
        self.arm.v = self.translation_velocity_limit.get() * scale
        self.arm.w = self.rotation_velocity_limit.get() * scale
        self.moves.append((self.clock.now(), target, asynchronous, not motion.return_when_finished))
        self._in_motion = True
        if not asynchronous:
            self.join_motion()

    def poll_motion(self):
        self._raise_pending()
        return self._in_motion and not self.arm.reached()

    def join_motion(self, timeout=None):
        t_end = None if timeout is None else self.clock.now() + timeout
        while not self.arm.reached():
            self._raise_pending()
            if t_end is not None and self.clock.now() >= t_end:
                return False
            self.clock.sleep(0.001)
        self._in_motion = False
        return True

    def recover_from_errors(self):
        self.has_errors = False
        self.recoveries += 1
        return True

    def stop(self):
        self.stops += 1
        self.arm.target = self.arm.step().copy()
        self._in_motion = False


# ---------------------------------------------------------------------------------------------------- ur_rtde
class URController(URBox):
    """The controller box both RTDE interfaces and the dashboard talk to, on a kinematic arm."""

    def __init__(self, clock: SimClock) -> None:
        super().__init__(clock)
        self.arm = KinematicArm(clock)
        self.servo: list[tuple[float, list[float], tuple]] = []  # (time, pose, (speed, acc, t, lookahead, gain))
        self.movel: list[tuple[list[float], float, float]] = []
        self.uploads = 0

    def tcp(self) -> np.ndarray:
        return self.arm.step()


class FakeRTDEControl(SimulatedRTDEControl):
    box: URController  # set by the fixture

    def reuploadScript(self):
        self.box.uploads += 1
        self.box.script_running = True
        return True

    def _servo(self, pose, params: tuple) -> None:
        self.box.servo.append((self.box.clock.now(), list(pose), params))
        self.box.arm.step()
        self.box.arm.target = ur_pose_to_T(pose)
        self.box.arm.v, self.box.arm.w = 10.0, 20.0  # servo tracking: the setpoints themselves are rate-limited

    def servoStop(self, a=10.0):
        self.box.arm.target = self.box.arm.step().copy()
        return True

    def moveL(self, pose, speed=0.25, acceleration=1.2, asynchronous=False):
        self.box.movel.append((list(pose), speed, acceleration))
        self.box.arm.step()
        self.box.arm.target = ur_pose_to_T(pose)
        self.box.arm.v = speed
        while not self.box.arm.reached():
            self.box.clock.advance(0.002)
        return True


class FakeRTDEReceive(SimulatedRTDEReceive):
    box: URController


class FakeDashboardClient(SimulatedDashboard):
    box: URController


# ----------------------------------------------------------------------------------------------------- camera
class FakeCameraConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    image_hw: tuple[int, int] = (48, 64)
    fps: float = 30.0
    latency_s: float = 0.004  # exposure to arrival


class FakeCamera(Camera):
    """Frames of a fixed random texture at ``fps`` on the bound clock; ``capture`` waits for the next frame."""

    name = "fake_camera"

    def __init__(self, config: FakeCameraConfig) -> None:
        self.config = config
        self.clock = None
        self.started = self.closed = False
        h, w = config.image_hw
        self.rgb = np.random.default_rng(0).integers(0, 256, (h, w, 3), dtype=np.uint8)
        self.K = np.array([[60.0, 0, (w - 1) / 2], [0, 60.0, (h - 1) / 2], [0, 0, 1]])

    def bind_clock(self, clock) -> None:
        self.clock = clock

    def start(self) -> None:
        self.started = True

    def capture(self) -> Frame:
        from vgmvs_hardware import arm

        period = 1.0 / self.config.fps
        t_next = (np.floor(self.clock() / period) + 1) * period  # the next exposure ...
        arm.CLOCK.sleep(t_next + self.config.latency_s - self.clock())  # ... arrives latency_s after it
        return Frame(rgb=self.rgb.copy(), K=self.K.copy(), timestamp=t_next, dist=np.zeros(5))

    def close(self) -> None:
        self.closed = True
