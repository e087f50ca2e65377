"""The IBVS law: interaction matrix, gains, saturation, and closed-loop convergence with the kinematic robot."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from vgmvs_ibvs.config import AdaptiveGain, IbvsConfig
from vgmvs_ibvs.controller import IbvsController, adaptive_gain, saturate_twist
from vgmvs_ibvs.interaction import check_point_set, point_interaction, project, sample_depth
from vgmvs_reference import KinematicRobot, KinematicRobotConfig

from vgmvs import se3
from vgmvs.config import LoopConfig
from vgmvs.loop import servo
from vgmvs.types import EstimationError, PointFeatures

sys.path.insert(0, str(Path(__file__).parent))
from ibvs_helpers import SyntheticPoints, target_grid  # noqa: E402


def test_interaction_matrix_matches_finite_differences():
    """ds/dt of projected points under a camera twist equals L(s, Z) v (central differences, h = 1e-6)."""
    rng = np.random.default_rng(0)
    P_c = np.c_[rng.uniform(-0.1, 0.1, (6, 2)), rng.uniform(0.1, 0.5, 6)]
    s, Z = project(P_c), P_c[:, 2]
    L = point_interaction(s, Z)
    for _ in range(5):
        v = rng.normal(size=6)
        h = 1e-6

        def s_after(t: float, v: np.ndarray = v) -> np.ndarray:
            T_c_c1 = se3.integrate_twist(v, t)  # the camera moves by exp(v t); points stay in the world
            P_c1 = (se3.inv(T_c_c1) @ np.c_[P_c, np.ones(6)].T).T[:, :3]
            return project(P_c1).reshape(-1)

        fd = (s_after(h) - s_after(-h)) / (2 * h)
        np.testing.assert_allclose(L @ v, fd, rtol=1e-6, atol=1e-7)


def test_interaction_rejects_bad_depth():
    """Zero or NaN depth is refused with the value in the message."""
    with pytest.raises(ValueError, match="positive"):
        point_interaction(np.zeros((2, 2)), np.array([0.2, 0.0]))


def test_adaptive_gain_endpoints():
    """lambda(0) = l0, lambda(inf) -> linf, slope at 0 = -dl0... (ViSP form, decreasing in x)."""
    g = AdaptiveGain(l0=4.0, linf=0.4, dl0=30.0)
    assert adaptive_gain(0.0, g) == pytest.approx(4.0)
    assert adaptive_gain(1e3, g) == pytest.approx(0.4)
    h = 1e-7
    assert (adaptive_gain(h, g) - adaptive_gain(0.0, g)) / h == pytest.approx(-30.0, rel=1e-4)
    with pytest.raises(ValueError, match="l0 > linf"):
        AdaptiveGain(l0=0.1, linf=0.4, dl0=1.0)


def test_saturation_keeps_direction():
    """A twist over the linear limit is scaled as a whole: its direction is unchanged."""
    v = np.array([0.3, 0.0, 0.4, 0.1, 0.0, 0.0])
    out = saturate_twist(v, max_linear=0.1, max_angular=1.0)
    assert np.linalg.norm(out[:3]) == pytest.approx(0.1)
    np.testing.assert_allclose(out / np.linalg.norm(out), v / np.linalg.norm(v))
    np.testing.assert_allclose(saturate_twist(v * 0.01, 0.1, 1.0), v * 0.01)


def test_increment_is_conjugated_twist_and_smoothed():
    """increment = T_e_c exp(v dt) T_e_c^-1; with ema_alpha the twist is v_k = a v + (1 - a) v_{k-1}."""
    T_e_c = se3.make(se3.rotvec_to_matrix([0.1, -0.2, 0.3]), [0.01, 0.05, 0.02])
    s = np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]])
    f = PointFeatures(s=s + 0.01, s_star=s, Z=np.full(4, 0.2), Z_star=np.full(4, 0.2))
    ctrl = IbvsController(IbvsConfig(gain=2.0, ema_alpha=0.5, max_linear_speed=10, max_angular_speed=10),
                          T_e_c=T_e_c, dt=0.1)
    T_e_e0 = ctrl.increment(f)
    v1 = ctrl.last_twist
    expected = -2.0 * np.linalg.pinv(point_interaction(f.s, f.Z)) @ (f.s - f.s_star).reshape(-1)
    np.testing.assert_allclose(v1, expected, atol=1e-12)
    np.testing.assert_allclose(T_e_e0, T_e_c @ se3.exp(v1 * 0.1) @ se3.inv(T_e_c), atol=1e-12)
    assert v1[0] > 0 and v1[1] > 0  # points right/down of their target -> camera moves right/down (+x, +y)
    ctrl.increment(PointFeatures(s=s, s_star=s, Z=f.Z, Z_star=f.Z_star))  # zero error now
    np.testing.assert_allclose(ctrl.last_twist, 0.5 * v1, atol=1e-12)


def test_few_points_and_collinear_points_fail_as_data():
    """< 4 points -> few_features; 5 collinear pixels -> collinear_features (EstimationError, not a crash)."""
    ctrl = IbvsController(IbvsConfig(), T_e_c=np.eye(4), dt=1 / 30)
    with pytest.raises(EstimationError) as exc:
        ctrl.increment(PointFeatures(s=np.zeros((3, 2)), s_star=np.zeros((3, 2))))
    assert exc.value.reason == "few_features"
    with pytest.raises(EstimationError) as exc:
        check_point_set(np.c_[np.arange(5.0) * 10, np.arange(5.0) * 5 + 1])
    assert exc.value.reason == "collinear_features"
    check_point_set(np.array([[0, 0], [10, 0], [0, 10], [10, 10.0]]))


def test_sample_depth_ignores_invalid_pixels():
    """Median of valid depths in the window; NaN where none is valid; None without a depth image."""
    depth = np.full((5, 5), 0.3)
    depth[2, 2] = 0.0
    depth[0, :] = np.nan
    out = sample_depth(depth, np.array([[2.0, 2.0], [4.0, 0.0]]), window=0)
    assert np.isnan(out[0]) and np.isnan(out[1])
    out = sample_depth(depth, np.array([[2.0, 2.0]]), window=1)
    assert out[0] == pytest.approx(0.3)
    assert sample_depth(None, np.zeros((1, 2))) is None


def _servo_case(T_c0_c: np.ndarray, interaction: str = "current", give_depth: bool = True):
    robot = KinematicRobot(KinematicRobotConfig())
    T_w_e0 = se3.make(se3.rotvec_to_matrix([math.pi, 0, 0]), [0.0, 0.0, 0.3])  # looking down
    T_e_c = robot.T_e_c
    T_w_c0 = T_w_e0 @ T_e_c
    est = SyntheticPoints(target_grid(T_w_c0), give_depth=give_depth)
    robot.reset(T_w_e0)
    est.set_reference(robot.capture())
    robot.reset(T_w_c0 @ T_c0_c @ se3.inv(T_e_c))  # start: camera displaced by T_c0_c
    ctrl = IbvsController(IbvsConfig(gain=15.0, interaction=interaction, max_linear_speed=0.2,
                                     max_angular_speed=1.0), T_e_c=T_e_c, dt=1 / 30)
    loop = LoopConfig(tau_t_mm=0.005, tau_R_deg=0.005, timeout_s=20.0)
    reason, records = servo(robot, est, ctrl, loop, T_w_e0_true=T_w_e0)
    T_c0_c_final = se3.inv(T_w_c0) @ robot.true_T_w_c()
    return reason, records, T_c0_c_final


@pytest.mark.parametrize("interaction", ["current", "desired", "mean"])
def test_pure_translation_converges(interaction):
    """A 4 cm lateral + 3 cm axial camera offset servoes to the target (ground truth < 0.05 mm, 0.02 deg)."""
    reason, records, T_err = _servo_case(se3.make(t=[0.03, -0.02, -0.03]), interaction)
    assert reason == "converged", (reason, len(records))
    assert se3.translation_norm(T_err) * 1000 < 0.05
    assert math.degrees(se3.angle(T_err)) < 0.02
    assert records[0].e_t_mm > 40  # it really started far away


def test_pure_optical_axis_rotation_converges():
    """A 40 deg roll about the optical axis is undone; the camera retreats a bit but returns (< 0.05 mm)."""
    reason, records, T_err = _servo_case(se3.make(se3.rotvec_to_matrix([0, 0, math.radians(40)])))
    assert reason == "converged", (reason, len(records))
    assert se3.translation_norm(T_err) * 1000 < 0.05
    assert math.degrees(se3.angle(T_err)) < 0.02
    assert records[0].e_R_deg == pytest.approx(40, abs=0.01)


def test_convergence_without_depth_uses_constant():
    """With no depth at all (constant Z) IBVS still converges on pure translation: the error only rescales L."""
    reason, _, T_err = _servo_case(se3.make(t=[0.02, 0.01, 0.0]), give_depth=False)
    assert reason == "converged"
    assert se3.translation_norm(T_err) * 1000 < 0.1
