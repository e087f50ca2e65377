"""Closed loop in the three PyBullet scenes with the oracle: terminal error against the simulator's truth."""

import numpy as np
import pytest

from vgmvs.config import load_run_config
from vgmvs.runner import build_components, run_trial

pytest.importorskip("pybullet")

FAST = ["robot.camera.render=false"]  # the oracle does not look at images


def _run(registry, scene, overrides=()):
    cfg = load_run_config(f"configs/{scene}_oracle.yaml", [*FAST, *overrides])
    parts = build_components(cfg, registry)
    try:
        return run_trial(cfg, parts), parts
    finally:
        parts.close()


@pytest.mark.parametrize("scene", ["cable_insertion", "cable_picking", "ram_insertion"])
def test_oracle_converges_from_a_large_perturbation(registry, scene):
    """Large start perturbation: converged, e_t < 0.1 mm, e_R < 0.1 deg (ground truth), task succeeds."""
    result, _ = _run(registry, scene, ["trial.seed=3"])
    assert result.converged, result.reason
    assert result.info["start_e_t_mm"] > 100.0  # it really started far away
    assert result.e_t_mm < 0.1 and result.e_R_deg < 0.1, (result.e_t_mm, result.e_R_deg)
    assert result.success is True


@pytest.mark.parametrize("scene", ["cable_insertion", "ram_insertion"])
def test_hand_eye_error_is_compensated_by_the_loop(registry, scene):
    """A 2 mm (and 0.5 deg) error in the true camera mount: the loop still converges to the target."""
    result, _ = _run(registry, scene, ["robot.mount_error_mm=[2.0, -1.0, 1.0]", "robot.mount_error_deg=[0.3, 0, 0.4]",
                                       "trial.seed=5"])
    assert result.converged, result.reason
    assert result.e_t_mm < 0.1 and result.e_R_deg < 0.1, (result.e_t_mm, result.e_R_deg)
    assert result.success is True


def test_dynamic_setting_servos_to_the_moved_target(registry):
    """The object moves several cm after the reference: the oracle (anchored on the object) follows it."""
    result, parts = _run(registry, "cable_picking", ["trial.setting=dynamic", "trial.perturbation=small"])
    moved = result.T_w_e0
    assert moved is not None
    shift = np.linalg.norm(moved[:3, 3] - parts.scene.target_ee_pose()[:3, 3])
    assert 0.025 < shift < 0.06, shift  # the target really moved by 3-5 cm (+ yaw about the body origin)
    assert result.converged and result.e_t_mm < 0.1 and result.success is True


def test_start_poses_are_feasible_and_reproducible(registry):
    """Start poses are reachable, collision-free, show the target, and the same seed gives the same one."""
    from vgmvs.perturbation import sample_start_ee

    cfg = load_run_config("configs/cable_insertion_oracle.yaml", FAST)
    parts = build_components(cfg, registry)
    try:
        robot, scene = parts.robot, parts.scene
        look = scene.look_at_point()
        T0 = scene.target_ee_pose()
        robot.reset(T0)
        starts = []
        for seed in (0, 0, 1):
            rng = np.random.default_rng(seed)
            starts.append(sample_start_ee(T0, robot.T_e_c, look, "large", rng,
                                          feasible=lambda T: robot.check_start(T, look)))
        assert np.allclose(starts[0], starts[1]) and not np.allclose(starts[0], starts[2])
        for T in starts:
            assert robot.check_start(T, look) is None
            d = np.linalg.norm((T @ robot.T_e_c)[:3, 3] - (T0 @ robot.T_e_c)[:3, 3])
            assert 0.15 <= d <= 0.30 + 1e-9
        # a pose inside the laptop is refused with a reason
        assert robot.check_start(T0 @ np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.08], [0, 0, 0, 1.0]]),
                                 look) is not None
    finally:
        parts.close()
