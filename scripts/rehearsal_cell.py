"""A simulated cell for rehearsing the real-robot sequence (docs/real_robot.md) through the hardware code paths.

The ``franka`` plugin talks to ``franky.Robot``; here that one class is replaced by :class:`CellFranky`, which
drives a PyBullet arm (its Cartesian limiter, physics and IK) in a PyBullet scene. The ``realsense`` plugin reads
librealsense's own software device, which :class:`CellCamera` feeds with the arm's wrist-camera renders at the
D405's 480x640 mode: each frame is rendered at its exposure time, stamped in ``global_time`` (host epoch ms) and
delivered ``latency_s`` later. Everything else (the plugins, the safety layer, the loop) is what a real cell
runs; only the vendor's network is missing.

The ``ur`` plugin talks to ``rtde_control.RTDEControlInterface``, ``rtde_receive.RTDEReceiveInterface`` and
``dashboard_client.DashboardClient``; here those three are replaced by :class:`CellRTDEControl`,
:class:`CellRTDEReceive` and :class:`CellDashboard` on the same PyBullet arm (:class:`CellUR`, the controller box).
What these stand-ins share with the hardware tests' fakes (the clock's threading, the UR connections' state) is in
``vgmvs_hardware.simulated``.

The clock is simulated and shared: the plugins' ``arm.CLOCK``, the realsense plugin's epoch clock and the
PyBullet arm's time advance together, only when the code under test sleeps or waits for a frame. While the ur
plugin's servo thread runs, the time passes in that thread's ``waitPeriod`` and only while the main thread sleeps
(:class:`CellClock`); the physics steps there, so no two threads ever call PyBullet at once.
"""

from __future__ import annotations

import contextlib
import math
import types
from collections.abc import Iterator
from typing import Any

import numpy as np
from vgmvs_hardware import simulated

from vgmvs.types import RobotError

EPOCH0 = 1.7e9  # host epoch seconds at the cell's clock 0


class CellClock(simulated.SimulatedClock):
    """Simulated seconds from 0; the time passing steps the PyBullet arm by whole physics steps (the remainder
    carries over).

    Alone, ``sleep`` advances the time. While a servo thread drives the clock (``drivers`` > 0: the ur plugin's
    stream, through :meth:`CellRTDEControl.waitPeriod`), a sleep waits for :meth:`tick`, which passes at most one
    RTDE period at a time, steps the physics under ``cond`` and only while the sleeper waits: the main thread's
    PyBullet calls (renders, poses) and the servo thread's never overlap, and a run does the same however the
    threads are scheduled. ``cond`` is also the lock of the fake controller's own PyBullet calls.
    """

    def __init__(self, arm: Any) -> None:
        super().__init__(0.0)
        self.arm = arm
        self._dt = 1.0 / arm.config.physics_hz
        self._owed = 0.0
        self.before_step: Any = None  # called with the time about to pass, under cond (the UR box's servo)
        self.on_fault: Any = None  # called with a RobotError of the arm's physics instead of raising it (UR box)

    def advance(self, seconds: float) -> None:
        """Let ``seconds`` pass now, the arm stepping with them (the caller is the only one moving it)."""
        with self.cond:
            if self.before_step is not None:
                self.before_step(seconds)
            super().advance(seconds)
            self._owed += seconds
            steps = math.floor(self._owed / self._dt + 1e-9)
            if steps:
                self._owed -= steps * self._dt
                try:
                    self.arm.advance(steps * self._dt)
                except RobotError as exc:
                    if self.on_fault is None:
                        raise
                    self.on_fault(exc)

    def tick_seconds(self, period: float) -> float:
        """Up to the sleeper's wake-up time."""
        return min(period, self.until - self.t)


class CellFranky:
    """``franky.Robot`` on the cell's PyBullet arm: the methods and attributes the franka plugin uses."""

    cell: Cell  # set by Cell.install

    def __init__(self, fci_hostname, relative_dynamics_factor=1.0, default_torque_threshold=20.0,
                 default_force_threshold=30.0, controller_mode=None, realtime_config=None, **kalman):
        import franky

        simulated.check_host(fci_hostname)
        self._franky = franky
        self.arm = self.cell.arm
        self.translation_velocity_limit = simulated.Limit(self.arm.config.max_linear_speed)
        self.rotation_velocity_limit = simulated.Limit(self.arm.config.max_angular_speed)
        self.has_errors = False
        self._goal: np.ndarray | None = None

    @property
    def current_pose(self):
        f = self._franky
        return f.RobotPose(f.Affine(np.ascontiguousarray(self.arm.ee_pose())))

    def move(self, motion, asynchronous=False, limit_rate=False, cutoff_frequency=100.0):
        goal = np.asarray(motion.target.pose.end_effector_pose.matrix, dtype=np.float64)
        try:
            self.arm.command(goal)  # the arm's own Cartesian limiter paces the motion
        except RobotError as exc:  # an unreachable goal: libfranka would refuse the motion
            self.has_errors = True
            raise self._franky.ControlException(str(exc)) from None
        self._goal = goal
        if not asynchronous:
            self.join_motion()

    def _reached(self) -> bool:
        from vgmvs import se3

        if self._goal is None:
            return True
        d = se3.inv(self.arm.ee_pose()) @ self._goal
        return se3.translation_norm(d) < 2e-5 and se3.angle(d) < math.radians(0.005)

    def poll_motion(self):
        return not self._reached()

    def join_motion(self, timeout=None):
        t_end = None if timeout is None else self.cell.clock.now() + timeout
        while not self._reached():
            if t_end is not None and self.cell.clock.now() >= t_end:
                return False
            self.cell.clock.sleep(0.002)
        return True

    def recover_from_errors(self):
        self.has_errors = False
        return True

    def stop(self):
        self._goal = None
        self.arm.command(self.arm.ee_pose())


class CellCamera:
    """librealsense's software device showing the arm's wrist-camera renders (D405 colour mode, 480x640)."""

    def __init__(self, cell: Cell, fps: int, latency_s: float) -> None:
        import pyrealsense2 as rs

        self.rs, self.cell = rs, cell
        self.period, self.latency_s = 1.0 / fps, latency_s
        arm = cell.arm
        h, w = arm.config.camera.height, arm.config.camera.width
        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.serial_number, "CELL0001")
        self.device.register_info(rs.camera_info.name, "rehearsal D405 (PyBullet renders)")
        self.sensor = self.device.add_sensor("Stereo Module")
        K = arm.camera.K
        intr = rs.intrinsics()
        intr.width, intr.height = w, h
        intr.fx, intr.fy, intr.ppx, intr.ppy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        intr.model = rs.distortion.brown_conrady
        intr.coeffs = [0.0] * 5  # the renderer draws a pinhole
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid, vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = (rs.stream.color, 0, 1, w, h, fps,
                                                                                   3, rs.format.rgb8)
        vs.intrinsics = intr
        self.profile = self.sensor.add_video_stream(vs).as_video_stream_profile()
        self.number = 0
        self.last_exposure = -math.inf  # of the newest frame handed to the syncer
        self.fresh = False  # a frame was pushed that nobody has waited for yet
        self.exposures: list[float] = []

    def next_frame(self) -> None:
        """Wait (simulated) for the next exposure, render it there, deliver it ``latency_s`` later."""
        clock, arm = self.cell.clock, self.cell.arm
        t_exp = math.floor(clock.now() / self.period + 1.0 + 1e-9) * self.period
        clock.sleep(t_exp - clock.now())
        rgb, _ = arm.camera.render([arm.ee_pose() @ arm.T_e_c_true])
        clock.sleep(self.latency_s)
        f = self.rs.software_video_frame()
        f.pixels, f.bpp, f.stride = np.ascontiguousarray(rgb), 3, rgb.shape[1] * 3
        self.number += 1
        f.timestamp, f.domain = (EPOCH0 + t_exp) * 1000.0, self.rs.timestamp_domain.global_time
        f.frame_number, f.profile = self.number, self.profile
        self.sensor.on_video_frame(f)
        self.exposures.append(t_exp)

    def syncer_class(self) -> type:
        camera = self

        class CellSyncer(self.rs.syncer):
            """The plugin's syncer; a wait for frames lets the cell's time run to the next frame."""

            def wait_for_frames(self, timeout_ms=5000):
                camera.next_frame()
                return super().wait_for_frames(timeout_ms)

        return CellSyncer


class CellUR(simulated.URBox):
    """The UR controller box on the cell's PyBullet arm: what the three RTDE / dashboard stand-ins share.

    ``servoL`` only keeps the setpoint (the servo thread calls it); the clock hands the newest one to the arm's
    Cartesian limiter before a physics step, at most every ``command_period_s`` (:meth:`before_step`). A goal the
    arm cannot take (IK, workspace, a collision) is a protective stop, as the UR's own safety system would make
    it."""

    def __init__(self, cell: Cell) -> None:
        super().__init__(cell.clock)
        self.cell = cell
        self.setpoint: np.ndarray | None = None
        self.stop_reason: str | None = None
        self.servo_calls = 0
        # the newest setpoint goes to the arm's limiter every command_period_s (each goal costs a full IK solve)
        self.command_period_s = 0.01
        self._next_command = -math.inf
        cell.clock.before_step, cell.clock.on_fault = self.before_step, self._protective

    def before_step(self, seconds: float) -> None:
        clock = self.cell.clock
        if self.setpoint is None or self.protective_stop or clock.t < self._next_command:
            return
        try:
            self.cell.arm.command(self.setpoint)
        except RobotError as exc:
            self._protective(exc)
        self.setpoint, self._next_command = None, clock.t + self.command_period_s

    def _protective(self, exc: Exception) -> None:
        self.protective_stop, self.script_running, self.stop_reason = True, False, str(exc)

    def hold(self) -> None:
        """The arm stops where it is (servoStop; the main thread, under the clock's lock)."""
        with self.cell.clock.cond:
            self.setpoint = None
            if not self.protective_stop:
                self.cell.arm.command(self.cell.arm.ee_pose())

    def tcp(self) -> np.ndarray:
        with self.cell.clock.cond:
            return self.cell.arm.ee_pose()


class CellRTDEControl(simulated.SimulatedRTDEControl):
    """``rtde_control.RTDEControlInterface`` on the cell (the methods the ur plugin uses, with the SDK's
    signatures)."""

    box: CellUR  # set by Cell.install

    def __init__(self, hostname, frequency=-1.0, flags=1, ur_cap_port=50002, rt_priority=0):
        super().__init__(hostname, frequency, flags, ur_cap_port, rt_priority)
        self.box.connected = True
        self.box.script_running = not self.box.protective_stop  # the interface uploads its control script

    def reuploadScript(self):
        self.box.script_running = not self.box.protective_stop
        return self.box.script_running

    def _servo(self, pose, params: tuple) -> None:
        self.box.setpoint = simulated.ur_pose_to_T(pose)
        self.box.servo_calls += 1

    def servoStop(self, a=10.0):
        self.box.hold()
        return True

    def moveL(self, pose, speed=0.25, acceleration=1.2, asynchronous=False):
        """Blocking (the servo stream is stopped meanwhile), along the straight line through waypoints 5 mm /
        1.5 deg apart that the arm's own limiter paces, each goal IK-checked from near the last (the UR's IK is
        analytic); false when no waypoint ahead can be taken, or after 60 s."""
        from vgmvs import se3

        clock, arm, goal, dt = self.box.clock, self.box.cell.arm, simulated.ur_pose_to_T(pose), 0.002
        T0 = arm.ee_pose()
        d = se3.inv(T0) @ goal
        n = max(1, math.ceil(se3.translation_norm(d) / 0.005), math.ceil(math.degrees(se3.angle(d)) / 1.5))
        k = 0
        for _ in range(int(60.0 / dt)):
            near = se3.inv(arm.ee_pose()) @ (se3.interpolate(T0, goal, k / n) if k else T0)
            if k < n and se3.translation_norm(near) < 0.002 and se3.angle(near) < math.radians(0.6):
                for j in range(k + 1, n + 1):  # the next waypoint the arm can take
                    try:
                        with clock.cond:
                            arm.command(goal if j == n else se3.interpolate(T0, goal, j / n))
                    except RobotError:
                        continue
                    k = j
                    break
                else:
                    return False  # the controller refuses a target it cannot reach
            if k == n:
                d = se3.inv(arm.ee_pose()) @ goal
                if se3.translation_norm(d) < 2e-5 and se3.angle(d) < math.radians(0.005):
                    return True
            clock.advance(dt)
            if self.box.protective_stop:
                return False
        return False


class CellRTDEReceive(simulated.SimulatedRTDEReceive):
    """``rtde_receive.RTDEReceiveInterface`` on the cell."""

    box: CellUR


class CellDashboard(simulated.SimulatedDashboard):
    """``dashboard_client.DashboardClient`` on the cell: unlocks a protective stop."""

    box: CellUR


class Cell:
    """One simulated cell: a PyBullet arm in a scene, its fake FCI and its software RealSense."""

    def __init__(self, arm: Any, scene: Any | None = None, fps: int = 30, latency_s: float = 0.012,
                 robot: str = "franka") -> None:
        self.arm, self.scene, self.robot = arm, scene, robot
        self.clock = CellClock(arm)
        self.camera = CellCamera(self, fps, latency_s)
        self.ur = CellUR(self) if robot == "ur" else None

    @contextlib.contextmanager
    def install(self) -> Iterator[Cell]:
        """Route the arm's connection classes (franky.Robot, or ur_rtde's three), the realsense device search, its
        syncer and its epoch clock to this cell (undone on exit)."""
        from unittest import mock

        import pyrealsense2 as rs
        from vgmvs_hardware import arm as hw_arm
        from vgmvs_hardware import realsense

        epoch = types.SimpleNamespace(time=lambda: EPOCH0 + self.clock.now(), monotonic=self.clock.now)
        patches = [(hw_arm, "CLOCK", self.clock), (realsense, "find_device", lambda rs_, serial: self.camera.device),
                   (rs, "syncer", self.camera.syncer_class()), (realsense, "time", epoch)]
        if self.robot == "ur":
            import dashboard_client
            import rtde_control
            import rtde_receive

            for cls in (CellRTDEControl, CellRTDEReceive, CellDashboard):
                cls.box = self.ur
            patches += [(rtde_control, "RTDEControlInterface", CellRTDEControl),
                        (rtde_receive, "RTDEReceiveInterface", CellRTDEReceive),
                        (dashboard_client, "DashboardClient", CellDashboard)]
        else:
            import franky

            CellFranky.cell = self
            patches.append((franky, "Robot", CellFranky))
        with contextlib.ExitStack() as stack:
            for owner, name, value in patches:
                stack.enter_context(mock.patch.object(owner, name, value))
            yield self

    def place_board(self, centre_w: np.ndarray, yaw_deg: float = 0.0) -> None:
        """Lay the bundled ChArUco board (scenes/charuco_board.*) flat on the table at ``centre_w``, its columns
        along world x turned by ``yaw_deg``."""
        import pybullet as p

        from vgmvs.resources import folder

        scenes, cid = folder("scenes"), self.arm.client
        vis = p.createVisualShape(p.GEOM_MESH, fileName=str(scenes / "charuco_board.obj"), rgbaColor=[1, 1, 1, 1],
                                  physicsClientId=cid)
        quat = p.getQuaternionFromEuler([0.0, 0.0, math.radians(yaw_deg)])
        self.board = p.createMultiBody(0.0, -1, vis, list(map(float, centre_w)), quat, physicsClientId=cid)
        tex = p.loadTexture(str(scenes / "charuco_board.png"), physicsClientId=cid)
        p.changeVisualShape(self.board, -1, textureUniqueId=tex, physicsClientId=cid)

    def remove_board(self) -> None:
        import pybullet as p

        p.removeBody(self.board, physicsClientId=self.arm.client)
        self.board = None
