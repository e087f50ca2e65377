"""The ``franka`` robot against a fake franky.Robot connection (real franky types), on a simulated clock."""

from __future__ import annotations

import numpy as np
import pytest
from fakes import HOME

from vgmvs import se3
from vgmvs.config import parse_run_config, resolve_component
from vgmvs.types import RobotError

franky = pytest.importorskip("franky")

MOUNT = {"position": [0.0, 0.06, 0.02], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]}


def _robot(hw_registry, **options):
    cfg = parse_run_config({"scene": {"type": "kinematic_scene"}, "estimator": {"type": "oracle"},
                            "robot": {"type": "franka", "host": "127.0.0.1", "mount": MOUNT,
                                      "camera": {"type": "fake_camera"}, **options}})
    r = resolve_component("robot", cfg.robot, hw_registry, "test.yaml")
    return r.entry.cls(r.config)


def test_connects_with_the_config_and_reads_the_tcp_pose(fake_franky, hw_registry):
    robot = _robot(hw_registry, relative_dynamics_factor=0.2, max_linear_speed=0.04, realtime=False)
    sdk = fake_franky.last
    assert sdk.init_kwargs["relative_dynamics_factor"].velocity == pytest.approx(0.2)
    assert sdk.init_kwargs["realtime_config"] == franky.RealtimeConfig.Ignore
    assert sdk.translation_velocity_limit.get() == pytest.approx(0.04)
    np.testing.assert_allclose(robot.ee_pose(), HOME, atol=1e-12)
    np.testing.assert_allclose(robot.T_e_c[:3, 3], [0.0, 0.06, 0.02])
    assert robot.camera.started
    robot.close()
    assert robot.camera.closed and sdk.stops >= 1


def test_commands_are_held_asynchronous_cartesian_motions_tracked_at_the_loop_rate(fake_franky, hw_registry, clock):
    robot = _robot(hw_registry)
    sdk = fake_franky.last
    goal = HOME @ se3.make(t=np.array([0.004, -0.002, 0.003]))
    t0 = robot.time()
    for _ in range(3):
        robot.command(goal)
        robot.advance(1 / 30)
    assert robot.time() - t0 == pytest.approx(3 / 30, abs=1e-9)  # the loop's pacing on the robot clock
    _, target, asynchronous, holds = sdk.moves[-1]
    np.testing.assert_allclose(target, goal, atol=1e-12)  # the vendor motion got the goal as commanded
    assert asynchronous and holds
    assert 0 < se3.translation_norm(se3.inv(robot.ee_pose()) @ goal) < 0.0054  # under way at 50 mm/s
    robot.advance(0.05)
    np.testing.assert_allclose(robot.ee_pose(), goal, atol=1e-9)  # 5.4 mm at 50 mm/s: there after 0.15 s
    frame = robot.capture()
    np.testing.assert_allclose(frame.T_w_e, goal, atol=1e-9)
    assert frame.timestamp <= robot.time()


def test_a_reflex_in_mid_motion_is_a_reflex_and_reset_recovers(fake_franky, hw_registry):
    robot = _robot(hw_registry)
    sdk = fake_franky.last
    robot.command(HOME @ se3.make(t=np.array([0.0, 0.0, 0.01])))
    sdk.fail_next = franky.ControlException(
        'libfranka: Move command aborted: motion aborted by reflex! ["cartesian_reflex"]')
    with pytest.raises(RobotError) as err:
        robot.advance(1 / 30)
    assert err.value.reason == "reflex" and "cartesian_reflex" in str(err.value)
    with pytest.raises(RobotError, match="reflex"):  # the robot stays in error until recovered
        robot.command(HOME)
    robot.reset(HOME)
    assert sdk.recoveries == 1 and not sdk.has_errors
    np.testing.assert_allclose(robot.ee_pose(), HOME, atol=1e-9)
    assert not sdk.moves[-1][3]  # the reset move ends when it arrives (it does not hold)


@pytest.mark.parametrize("exc, reason", [
    ("NetworkException", "connection_lost"),
    ("ControlException", "joint_limit"),
    ("CommandException", "robot_error"),
])
def test_vendor_errors_map_to_reasons(fake_franky, hw_registry, exc, reason):
    robot = _robot(hw_registry)
    message = "libfranka: joint_position_limits_violation" if reason == "joint_limit" else "libfranka: boom"
    fake_franky.last.fail_next = getattr(franky, exc)(message)
    with pytest.raises(RobotError) as err:
        robot.command(HOME)
    assert err.value.reason == reason


def test_reset_without_recover_keeps_the_error(fake_franky, hw_registry):
    robot = _robot(hw_registry, recover=False)
    fake_franky.last.has_errors = True
    with pytest.raises(RobotError, match="recover is false"):
        robot.reset(HOME)


def test_stop_stops_the_vendor_motion(fake_franky, hw_registry):
    robot = _robot(hw_registry)
    robot.command(HOME @ se3.make(t=np.array([0.0, 0.0, 0.05])))
    robot.advance(1 / 30)
    robot.stop()
    T = robot.ee_pose()
    robot.advance(0.5)
    np.testing.assert_allclose(robot.ee_pose(), T, atol=1e-12)  # no further motion after stop
