"""A hardware frame's pose is the TCP pose at its exposure, interpolated in the arm's history of measured poses,
not the pose read when the frame arrived (the fake camera delivers each frame a known latency after exposure)."""

from __future__ import annotations

import numpy as np
import pytest
from vgmvs_hardware.pose_history import PoseHistory

from vgmvs import se3

LATENCY_S = 0.030  # exposure to arrival, of the D405's order at 30 Hz (a frame period and transport)
SPEED = 0.05  # m/s: the arm's servoing limit (franky's translation velocity limit in the fake)


def _arm(monkeypatch, hw_registry, pose_at_exposure: bool):
    from vgmvs_hardware.config import FrankaConfig
    from vgmvs_hardware.franka import FrankaRobot

    from vgmvs import plugins

    monkeypatch.setattr(plugins, "_DEFAULT", hw_registry)
    return FrankaRobot(FrankaConfig(host="127.0.0.1", mount={"position": [0, 0.05, 0]}, max_linear_speed=SPEED,
                                    pose_at_exposure=pose_at_exposure,
                                    camera={"type": "fake_camera", "fps": 30, "latency_s": LATENCY_S}))


@pytest.mark.parametrize("pose_at_exposure", [True, False])
def test_a_frame_is_posed_at_its_exposure_on_a_moving_arm(fake_franky, hw_registry, monkeypatch, pose_at_exposure):
    from vgmvs_hardware import arm as arm_module

    robot = _arm(monkeypatch, hw_registry, pose_at_exposure)
    try:
        T0 = robot.ee_pose()
        t_cmd = arm_module.CLOCK.now()
        robot.command(T0 @ se3.make(t=[0.2, 0.0, 0.0]))  # 20 cm away: the arm moves at SPEED all along
        errors = []
        for _ in range(5):
            robot.advance(1 / 30)
            frame = robot.capture()
            # the fake arm goes in a straight line at SPEED from t_cmd: where it was at the exposure
            truth = T0 @ se3.make(t=[SPEED * (frame.timestamp - t_cmd), 0.0, 0.0])
            errors.append(se3.translation_norm(se3.inv(truth) @ frame.T_w_e) * 1000.0)
            assert arm_module.CLOCK.now() - frame.timestamp == pytest.approx(LATENCY_S, abs=1e-9)
    finally:
        robot.close()
    if pose_at_exposure:
        assert max(errors) < 1e-6  # mm: the motion is linear between the samples around the exposure
    else:  # read on arrival: the arm had moved on by SPEED * latency = 1.5 mm
        np.testing.assert_allclose(errors, SPEED * LATENCY_S * 1000.0, rtol=1e-6)


def test_history_interpolates_rotation_and_translation_and_holds_at_the_ends():
    h = PoseHistory(span_s=1.0)
    T_a = se3.make(np.eye(3), [0.0, 0.0, 0.0])
    T_b = se3.make(se3.rotvec_to_matrix([0.0, 0.0, 0.2]), [0.1, 0.0, 0.0])
    h.add(10.0, T_a)
    h.add(10.1, T_b)
    T = h.pose_at(10.025)
    np.testing.assert_allclose(T[:3, 3], [0.025, 0, 0], atol=1e-12)
    assert se3.angle(T) == pytest.approx(0.05, abs=1e-12)
    np.testing.assert_allclose(h.pose_at(9.0), T_a)  # no extrapolation
    np.testing.assert_allclose(h.pose_at(11.0), T_b)
    for k in range(30):
        h.add(10.2 + 0.1 * k, T_b)
    assert len(h) <= 12  # a second of samples and one before it
    with pytest.raises(ValueError):
        PoseHistory().pose_at(0.0)
