"""The ``ur`` robot against fakes of ur_rtde's RTDE interfaces and dashboard client, on a simulated clock."""

from __future__ import annotations

import numpy as np
import pytest
from fakes import HOME

from vgmvs import se3
from vgmvs.config import parse_run_config, resolve_component
from vgmvs.types import RobotError

pytest.importorskip("rtde_control")

MOUNT = {"position": [0.0, 0.06, 0.02], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]}


MADE = []


@pytest.fixture(autouse=True)
def _close_robots():
    yield
    while MADE:  # each robot runs a servo thread until it is closed
        MADE.pop().close()


def _robot(hw_registry, **options):
    cfg = parse_run_config({"scene": {"type": "kinematic_scene"}, "estimator": {"type": "oracle"},
                            "robot": {"type": "ur", "host": "127.0.0.1", "mount": MOUNT,
                                      "camera": {"type": "fake_camera"}, **options}})
    r = resolve_component("robot", cfg.robot, hw_registry, "test.yaml")
    MADE.append(r.entry.cls(r.config))
    return MADE[-1]


def test_pose_conversion_round_trips():
    from vgmvs_hardware.ur import matrix_to_pose, pose_to_matrix

    T = se3.make(se3.rotvec_to_matrix(np.array([0.3, -2.0, 0.7])), np.array([0.4, -0.1, 0.3]))
    np.testing.assert_allclose(pose_to_matrix(matrix_to_pose(T)), T, atol=1e-12)


def test_servo_stream_at_the_rtde_rate_under_the_speed_limit(ur_box, hw_registry):
    robot = _robot(hw_registry, frequency_hz=500, max_linear_speed=0.05, servo_lookahead_s=0.05, servo_gain=400)
    np.testing.assert_allclose(robot.ee_pose(), HOME, atol=1e-12)
    goal = HOME @ se3.make(t=np.array([0.0, 0.0, 0.02]))
    t0 = robot.time()
    robot.command(goal)
    robot.advance(1 / 30)
    assert robot.time() - t0 == pytest.approx(1 / 30, abs=2 / 500)
    times = np.array([t for t, _, _ in ur_box.servo])
    np.testing.assert_allclose(np.diff(times), 1 / 500, atol=1e-9)  # one servoL per RTDE period
    _, pose, (speed, acc, t, lookahead, gain) = ur_box.servo[-1]
    assert (t, lookahead, gain) == (pytest.approx(1 / 500), 0.05, 400)
    steps = np.linalg.norm(np.diff([p[:3] for _, p, _ in ur_box.servo], axis=0), axis=1)
    assert steps.max() <= 0.05 / 500 + 1e-12  # setpoints never outrun max_linear_speed
    for _ in range(20):
        robot.command(goal)
        robot.advance(1 / 30)
    np.testing.assert_allclose(robot.ee_pose(), goal, atol=1e-6)


@pytest.mark.parametrize("flag, reason", [("protective_stop", "protective_stop"),
                                          ("emergency_stop", "emergency_stop")])
def test_safety_stops_map_to_reasons(ur_box, hw_registry, flag, reason):
    robot = _robot(hw_registry)
    robot.command(HOME @ se3.make(t=np.array([0.0, 0.0, 0.01])))
    robot.advance(1 / 30)
    setattr(ur_box, flag, True)
    with pytest.raises(RobotError) as err:
        robot.advance(1 / 30)
    assert err.value.reason == reason


def test_lost_connection_and_a_stopped_script(ur_box, hw_registry):
    robot = _robot(hw_registry)
    ur_box.connected = False
    with pytest.raises(RobotError) as err:
        robot.command(HOME)
    assert err.value.reason == "connection_lost"
    ur_box.connected = True
    ur_box.script_running = False
    with pytest.raises(RobotError) as err:
        robot.advance(1 / 30)
    assert err.value.reason == "robot_error"


def test_reset_unlocks_a_protective_stop_and_reuploads_the_script(ur_box, hw_registry):
    robot = _robot(hw_registry, reset_speed=0.1)
    ur_box.protective_stop = True
    target = HOME @ se3.make(t=np.array([0.01, 0.0, 0.0]))
    robot.reset(target)
    assert ur_box.unlocks == 1 and ur_box.uploads == 1 and not ur_box.protective_stop
    pose, speed, _ = ur_box.movel[-1]
    assert speed == 0.1
    np.testing.assert_allclose(robot.ee_pose(), target, atol=1e-9)


def test_an_emergency_stop_is_not_recovered(ur_box, hw_registry):
    robot = _robot(hw_registry)
    ur_box.emergency_stop = True
    with pytest.raises(RobotError) as err:
        robot.reset(HOME)
    assert err.value.reason == "emergency_stop" and ur_box.unlocks == 0
