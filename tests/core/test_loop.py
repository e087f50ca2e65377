"""The servo loop with the kinematic robot and the oracle: convergence, clamps, failures as data."""

import math

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.config import parse_run_config
from vgmvs.loop import clamp_increment
from vgmvs.runner import build_components, run_trial


def make_cfg(**sections):
    data = {"scene": {"type": "kinematic_scene"}, "robot": {"type": "kinematic"}, "estimator": {"type": "oracle"}}
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value}
    return parse_run_config(data)


def run(registry, **sections):
    cfg = make_cfg(**sections)
    parts = build_components(cfg, registry)
    try:
        return run_trial(cfg, parts)
    finally:
        parts.close()


@pytest.mark.parametrize("perturbation,seed", [("small", 1), ("large", 2), ("large", 3)])
def test_oracle_converges_to_ground_truth(registry, perturbation, seed):
    """An exact estimator ends well inside the stop thresholds, and the task check passes."""
    result = run(registry, trial={"perturbation": perturbation, "seed": seed})
    assert result.converged, result.reason
    assert result.e_t_mm < 0.3 and result.e_R_deg < 0.3
    assert result.success is True
    assert result.info["start_e_t_mm"] > 20.0  # it really started away from the target


def test_terminal_error_is_computed_from_final_pose(registry):
    result = run(registry)
    T_e0_e = se3.inv(result.T_w_e0) @ result.T_w_e_final
    assert math.isclose(result.e_t_mm, np.linalg.norm(T_e0_e[:3, 3]) * 1000, abs_tol=1e-9)
    assert result.iterations == len(result.steps)
    assert result.steps[-1].increment_t_mm < 0.3


def test_per_tick_clamp_limits_every_command(registry):
    """No commanded increment exceeds the loop's per-tick translation and rotation limits."""
    result = run(registry, loop={"max_step_t_mm": 5.0, "max_step_R_deg": 2.0})
    assert result.converged
    cmds = [s.T_e_e0_cmd for s in result.steps if s.T_e_e0_cmd is not None]
    assert max(se3.translation_norm(T) for T in cmds) <= 5e-3 + 1e-12
    assert max(math.degrees(se3.angle(T)) for T in cmds) <= 2.0 + 1e-9
    assert any(se3.translation_norm(s.T_e_e0) > 5e-3 for s in result.steps if s.T_e_e0 is not None)


def test_clamp_keeps_direction():
    T = se3.make(se3.rotvec_to_matrix([0, 0, 0.5]), [0.3, 0.4, 0.0])
    C = clamp_increment(T, 0.05, math.radians(90))
    np.testing.assert_allclose(C[:3, 3] / np.linalg.norm(C[:3, 3]), [0.6, 0.8, 0.0])
    assert math.isclose(np.linalg.norm(C[:3, 3]), 0.05)


def test_noisy_oracle_converges_or_times_out_with_reason(registry):
    """Noise larger than the threshold prevents the stop rule from firing: the trial ends by timeout."""
    result = run(registry, estimator={"translation_noise_mm": 2.0, "seed": 4}, loop={"timeout_s": 3.0})
    assert not result.converged
    assert result.reason == "timeout"
    assert result.success is False  # the scene has a task check: not converged means task failed
    # but the loop still brought the TCP close to the target on average
    assert np.median([s.e_t_mm for s in result.steps[-20:]]) < 10.0


def test_small_noise_still_converges(registry):
    result = run(registry, estimator={"translation_noise_mm": 0.05, "rotation_noise_deg": 0.02, "seed": 5})
    assert result.converged, result.reason
    assert result.e_t_mm < 0.5


def test_wrong_scale_converges_slower_but_converges(registry):
    """A scale below 1 is a gain below 1: PBVS still converges, in more iterations."""
    exact = run(registry, trial={"seed": 7})
    scaled = run(registry, estimator={"scale": 0.5}, trial={"seed": 7})
    assert scaled.converged and exact.converged
    assert scaled.iterations > exact.iterations


def test_large_scale_error_diverges_or_fails_with_reason(registry):
    """A translation scale above 2 overshoots: the loop cannot converge and says why."""
    result = run(registry, estimator={"scale": 2.5}, loop={"timeout_s": 2.0, "max_step_t_mm": 500.0})
    assert not result.converged
    assert result.reason in {"timeout", "workspace"}


def test_estimator_failures_end_the_trial(registry):
    result = run(registry, estimator={"failure_rate": 1.0}, loop={"max_consecutive_failures": 5})
    assert result.reason == "estimator_failed"
    assert result.iterations == 5
    assert all(not s.ok and s.failure == "simulated_failure" for s in result.steps)


def test_occasional_failures_are_tolerated(registry):
    result = run(registry, estimator={"failure_rate": 0.3, "seed": 1}, loop={"max_consecutive_failures": 10})
    assert result.converged, result.reason
    assert any(not s.ok for s in result.steps)


def test_leaving_the_workspace_is_a_reason(registry):
    result = run(registry, robot={"workspace_max": [2.0, 2.0, 0.31]}, trial={"perturbation": "none"},
                 estimator={"translation_bias_mm": [0.0, 0.0, -50.0]})
    assert result.reason == "workspace"


def test_timeout_uses_simulated_time(registry):
    result = run(registry, estimator={"translation_noise_mm": 5.0}, loop={"timeout_s": 1.0, "rate_hz": 10.0})
    assert result.reason == "timeout"
    assert result.iterations == 10


def test_hand_eye_mount_error_is_compensated(registry):
    """With a 2 mm / 0.5 deg wrong mount the camera returns to the reference view, so the TCP does too."""
    result = run(registry, robot={"mount_error_mm": [2.0, 0.0, 0.0], "mount_error_deg": [0.0, 0.5, 0.0]},
                 trial={"seed": 11})
    assert result.converged, result.reason
    assert result.e_t_mm < 0.3 and result.e_R_deg < 0.3
