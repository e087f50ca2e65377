"""On real hardware only: skipped unless an environment variable names the device.

- ``VGMVS_REALSENSE_SERIAL``: a connected RealSense (colour 480x640 @ 30 Hz).
- ``VGMVS_FRANKA_HOST`` / ``VGMVS_UR_HOST``: a robot on the robot network, with a RealSense on its wrist
  (``VGMVS_REALSENSE_SERIAL``, or the only one connected). The arm moves 2 mm along its tool z and back, at the
  plugins' default 5 cm/s: clear the cell first.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from vgmvs import se3

SERIAL = os.environ.get("VGMVS_REALSENSE_SERIAL")
CAMERA = {"type": "realsense", "serial": SERIAL} if SERIAL else {"type": "realsense"}


@pytest.mark.skipif(not SERIAL, reason="set VGMVS_REALSENSE_SERIAL to test a connected RealSense")
def test_a_connected_realsense_streams_at_its_rate():
    pytest.importorskip("pyrealsense2")
    from vgmvs_hardware.config import RealsenseConfig
    from vgmvs_hardware.realsense import RealsenseCamera

    cam = RealsenseCamera(RealsenseConfig(serial=SERIAL))
    cam.start()
    try:
        stamps = [cam.capture().timestamp for _ in range(31)]
    finally:
        cam.close()
    assert 30 / (stamps[-1] - stamps[0]) == pytest.approx(30.0, rel=0.05)


@pytest.mark.parametrize("kind, env, module", [("franka", "VGMVS_FRANKA_HOST", "franky"),
                                               ("ur", "VGMVS_UR_HOST", "rtde_control")])
def test_the_arm_reads_its_pose_and_follows_a_small_command(kind, env, module):
    host = os.environ.get(env)
    if not host:
        pytest.skip(f"set {env} to the controller's address to test a real {kind} arm")
    pytest.importorskip(module)
    from vgmvs.config import parse_run_config, resolve_component
    from vgmvs.plugins import build_registry

    cfg = parse_run_config({"scene": {"type": "kinematic_scene"}, "estimator": {"type": "oracle"},
                            "robot": {"type": kind, "host": host, "mount": {}, "camera": CAMERA}})
    r = resolve_component("robot", cfg.robot, build_registry(), "<test>")
    robot = r.entry.cls(r.config)
    try:
        T0 = robot.ee_pose()
        goal = T0 @ se3.make(t=np.array([0.0, 0.0, 0.002]))
        for _ in range(30):  # one second at 30 Hz
            robot.command(goal)
            robot.advance(1 / 30)
        assert se3.translation_norm(se3.inv(robot.ee_pose()) @ goal) < 0.5e-3
        robot.reset(T0)
        assert robot.capture().rgb.shape == (480, 640, 3)
    finally:
        robot.close()
