"""A simulated cell for rehearsing the real-robot sequence (docs/real_robot.md) through the hardware code paths.

The ``franka`` plugin talks to ``franky.Robot``; here that one class is replaced by :class:`CellFranky`, which
drives a PyBullet arm (its Cartesian limiter, physics and IK) in a PyBullet scene. The ``realsense`` plugin reads
librealsense's own software device, which :class:`CellCamera` feeds with the arm's wrist-camera renders at the
D405's 480x640 mode: each frame is rendered at its exposure time, stamped in ``global_time`` (host epoch ms) and
delivered ``latency_s`` later. Everything else (the plugins, the safety layer, the loop) is what a real cell
runs; only the vendor's network is missing.

The clock is simulated and shared: the plugins' ``arm.CLOCK``, the realsense plugin's epoch clock and the
PyBullet arm's time advance together, only when the code under test sleeps or waits for a frame.
"""

from __future__ import annotations

import contextlib
import math
import types
from collections.abc import Iterator
from typing import Any

import numpy as np

EPOCH0 = 1.7e9  # host epoch seconds at the cell's clock 0


class CellClock:
    """Simulated seconds; ``sleep`` steps the PyBullet arm by whole physics steps (the remainder carries over)."""

    def __init__(self, arm: Any) -> None:
        self.arm = arm
        self.t = 0.0
        self._dt = 1.0 / arm.config.physics_hz
        self._owed = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        if seconds <= 0:
            return
        self.t += seconds
        self._owed += seconds
        steps = math.floor(self._owed / self._dt + 1e-9)
        if steps:
            self._owed -= steps * self._dt
            self.arm.advance(steps * self._dt)


class CellFranky:
    """``franky.Robot`` on the cell's PyBullet arm: the methods and attributes the franka plugin uses."""

    cell: Cell  # set by Cell.install

    def __init__(self, fci_hostname, relative_dynamics_factor=1.0, default_torque_threshold=20.0,
                 default_force_threshold=30.0, controller_mode=None, realtime_config=None, **kalman):
        import franky

        assert fci_hostname == "127.0.0.1", "the rehearsal connects to nothing but 127.0.0.1"
        self._franky = franky
        self.arm = self.cell.arm
        self.translation_velocity_limit = _Limit(self.arm.config.max_linear_speed)
        self.rotation_velocity_limit = _Limit(self.arm.config.max_angular_speed)
        self.has_errors = False
        self._goal: np.ndarray | None = None

    @property
    def current_pose(self):
        f = self._franky
        return f.RobotPose(f.Affine(np.ascontiguousarray(self.arm.ee_pose())))

    def move(self, motion, asynchronous=False, limit_rate=False, cutoff_frequency=100.0):
        from vgmvs.types import RobotError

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


class _Limit:
    def __init__(self, value: float) -> None:
        self.value = value

    def get(self) -> float:
        return self.value

    def set(self, value: float) -> None:
        self.value = float(value)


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


class Cell:
    """One simulated cell: a PyBullet arm in a scene, its fake FCI and its software RealSense."""

    def __init__(self, arm: Any, scene: Any | None = None, fps: int = 30, latency_s: float = 0.012) -> None:
        self.arm, self.scene = arm, scene
        self.clock = CellClock(arm)
        self.camera = CellCamera(self, fps, latency_s)

    @contextlib.contextmanager
    def install(self) -> Iterator[Cell]:
        """Route franky.Robot, the realsense device search, its syncer and its epoch clock to this cell (undone
        on exit)."""
        from unittest import mock

        import franky
        import pyrealsense2 as rs
        from vgmvs_hardware import arm as hw_arm
        from vgmvs_hardware import realsense

        CellFranky.cell = self
        epoch = types.SimpleNamespace(time=lambda: EPOCH0 + self.clock.now(), monotonic=self.clock.now)
        with contextlib.ExitStack() as stack:
            for owner, name, value in [(franky, "Robot", CellFranky), (hw_arm, "CLOCK", self.clock),
                                       (realsense, "find_device", lambda rs_, serial: self.camera.device),
                                       (rs, "syncer", self.camera.syncer_class()), (realsense, "time", epoch)]:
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
