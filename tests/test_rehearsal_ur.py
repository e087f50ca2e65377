"""The rehearsal's UR cell (scripts/rehearsal_cell.py): the ur plugin's servo thread drives the PyBullet arm
through the stand-ins of ur_rtde's connection classes, on the cell's clock, and no two threads call PyBullet at
once. The whole six-step rehearsal on it takes about 43 s: ``python scripts/rehearsal.py --robot ur`` (its
output in docs/real_robot.md)."""

from __future__ import annotations

import contextlib
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.config import parse_run_config, resolve_component
from vgmvs.types import RobotError

pytest.importorskip("rtde_control")
pytest.importorskip("pyrealsense2")
pytest.importorskip("pybullet")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import rehearsal  # noqa: E402


class _Watch:
    """Wraps the arm's PyBullet-calling methods: counts overlapping calls and which threads step the physics."""

    def __init__(self, arm) -> None:
        self.busy = threading.RLock()  # reentrant: advance() reads ee_pose() itself
        self.overlaps = 0
        self.stepped_by: set[str] = set()
        for name in ("advance", "ee_pose", "command"):
            setattr(arm, name, self._wrap(getattr(arm, name), name == "advance"))
        arm.camera.render = self._wrap(arm.camera.render, False)

    def _wrap(self, fn, physics: bool):
        def call(*args, **kwargs):
            if not self.busy.acquire(blocking=False):
                self.overlaps += 1
                self.busy.acquire()
            try:
                if physics:
                    self.stepped_by.add(threading.current_thread().name)
                return fn(*args, **kwargs)
            finally:
                self.busy.release()

        return call


@pytest.fixture
def ur_cell():
    cell = rehearsal.build_cell(robot="ur")
    cell.arm.reset(rehearsal.board_view_pose(cell))  # jogged there (the reset below is then a short moveL)
    watch = _Watch(cell.arm)
    try:
        yield cell, watch
    finally:
        cell.arm.close()


@contextlib.contextmanager
def _ur_robot(cell, registry):
    """The ur plugin's robot on the installed cell, reset to where the arm stands (yielded with it); closed on
    exit."""
    start = cell.arm.ee_pose()
    section = rehearsal.robot_section(rehearsal._pose(cell.arm.T_e_c), "ur")
    cfg = parse_run_config({"scene": {"type": "kinematic_scene"}, "estimator": {"type": "oracle"},
                            "robot": section})
    r = resolve_component("robot", cfg.robot, registry, "test.yaml")
    with cell.install():
        robot = r.entry.cls(r.config)
        try:
            robot.reset(start)
            yield robot, start
        finally:
            robot.close()


def test_the_servo_thread_moves_the_pybullet_arm_while_the_loop_sleeps(ur_cell, registry):
    cell, watch = ur_cell
    with _ur_robot(cell, registry) as (robot, start):
        np.testing.assert_allclose(robot.ee_pose(), cell.arm.ee_pose(), atol=1e-9)
        goal = start @ se3.make(t=np.array([0.01, -0.005, 0.0]))
        t0 = robot.time()
        frames = []
        for _ in range(30):  # one second of a 30 Hz loop: capture, command, pace
            frames.append(robot.capture())
            robot.command(goal)
            robot.advance(1 / 30)
        # 30 ticks of 1/30 s, after the first frame's wait for its exposure and delivery (12 ms)
        assert 1.0 - 1e-6 <= robot.time() - t0 <= 1.0 + 1 / 30 + 0.012 + 1e-6
        d = se3.inv(robot.ee_pose()) @ goal
        assert se3.translation_norm(d) < 1e-4 and se3.angle(d) < 1e-3
        # a frame per tick at the camera's 30 Hz (the first tick, started from the reset, skips one exposure)
        stamps = np.diff([f.timestamp for f in frames])
        np.testing.assert_allclose(stamps[1:], 1 / 30, atol=1e-6)
    assert cell.ur.servo_calls > 100  # the plugin's servoL stream, not a blocking move, took the arm there
    assert "vgmvs-ur-servo" in watch.stepped_by  # the physics stepped in the servo thread's waitPeriod ...
    assert watch.overlaps == 0  # ... and never while the main thread called PyBullet


def test_a_protective_stop_is_the_plugins_reason_and_reset_unlocks_it(ur_cell, registry):
    cell, _ = ur_cell
    with _ur_robot(cell, registry) as (robot, start):
        cell.ur.protective_stop = True  # what an unreachable setpoint or a collision makes on the cell
        with pytest.raises(RobotError) as err:
            robot.advance(1 / 30)
        assert err.value.reason == "protective_stop"
        robot.reset(start)  # dashboard unlock, the control script uploaded again, moveL
        assert not cell.ur.protective_stop and cell.ur.script_running
        robot.command(start @ se3.make(t=np.array([0.0, 0.0, 0.002])))
        robot.advance(0.2)
        assert se3.translation_norm(se3.inv(start) @ robot.ee_pose()) > 1e-3


def test_a_goal_the_arm_cannot_take_is_a_protective_stop(ur_cell, registry):
    cell, _ = ur_cell
    with _ur_robot(cell, registry) as (robot, start):
        far = start @ se3.make(t=np.array([0.0, 0.0, -1.5]))  # 1.5 m up the tool axis: out of reach
        with pytest.raises(RobotError) as err:
            for _ in range(100):
                robot.command(far)
                robot.advance(1 / 30)
        assert err.value.reason == "protective_stop"
        assert cell.ur.stop_reason
