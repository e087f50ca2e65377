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
    # a 500 mm clamp lets it diverge; the safety layer refuses a clamp above its step limit (a ConfigError) and
    # its distance limit would stop the divergence first, so both are lifted here
    result = run(registry, estimator={"scale": 2.5}, loop={"timeout_s": 2.0, "max_step_t_mm": 500.0},
                 safety={"max_step_t_mm": 500.0, "max_distance_m": 10.0, "workspace_margin_m": 10.0})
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


# ---------------------------------------------------------------- premature-convergence guard (docs/loop.md)
class _Stalling:
    """Wraps the oracle: on the ticks in ``stall`` it reports "already there" (identity), like a model that
    predicts a tiny increment far from the goal; ``info(k, stalled)`` gives each estimate's info dict."""

    def __init__(self, inner, stall=(), info=None):
        self.inner, self.stall, self.info, self.k = inner, set(stall), info, -1

    def set_reference(self, frame):
        self.inner.set_reference(frame)

    def estimate(self, frame):
        from vgmvs.types import RelativePose

        self.k += 1
        est = self.inner.estimate(frame)
        stalled = self.k in self.stall
        T = np.eye(4) if stalled else est.T_c_c0
        return RelativePose(T, metric=True, info={} if self.info is None else self.info(self.k, stalled))

    def close(self):
        self.inner.close()


def run_stalling(registry, stall=(), info=None, **sections):
    sections.setdefault("trial", {"perturbation": "large", "seed": 2})
    cfg = make_cfg(**sections)
    parts = build_components(cfg, registry)
    parts.estimator = _Stalling(parts.estimator, stall, info)
    try:
        return run_trial(cfg, parts)
    finally:
        parts.close()


def test_guard_defaults_are_the_paper_rule(registry):
    """Defaults: one tick below tau converges, no gate; spelling the defaults out changes nothing."""
    from vgmvs.config import LoopConfig

    d = LoopConfig()
    assert (d.converge_ticks, d.max_disagreement_mm, d.max_disagreement_deg, d.min_confidence) == (1, None, None, None)
    plain = run(registry, trial={"seed": 2})
    explicit = run(registry, trial={"seed": 2}, loop={"converge_ticks": 1})
    assert plain.converged and explicit.converged
    assert plain.iterations == explicit.iterations
    np.testing.assert_array_equal(plain.T_w_e_final, explicit.T_w_e_final)


def test_paper_rule_stops_at_a_stalled_tick_and_converge_ticks_does_not(registry):
    """A single tiny increment far from the goal ends the paper's loop there ("converged" 10+ mm away);
    converge_ticks: 3 servos on to the real goal. Two stalls in a row fool converge_ticks: 2, not 3."""
    paper = run_stalling(registry, stall=[2])
    assert paper.converged and paper.iterations == 3
    assert paper.e_t_mm > 10.0  # premature: far from the target
    guarded = run_stalling(registry, stall=[2], loop={"converge_ticks": 3})
    assert guarded.converged, guarded.reason
    assert guarded.e_t_mm < 0.3 and guarded.e_R_deg < 0.3
    assert guarded.iterations > paper.iterations + 2
    assert run_stalling(registry, stall=[2, 3], loop={"converge_ticks": 2}).e_t_mm > 10.0
    assert run_stalling(registry, stall=[2, 3], loop={"converge_ticks": 3}).e_t_mm < 0.3


def test_converge_ticks_costs_k_minus_1_ticks_at_the_goal(registry):
    """With an exact estimator the guard only adds the K-1 confirming ticks."""
    base = run(registry, trial={"seed": 7})
    k3 = run(registry, trial={"seed": 7}, loop={"converge_ticks": 3})
    assert base.converged and k3.converged
    assert k3.iterations == base.iterations + 2
    assert k3.e_t_mm <= base.e_t_mm + 1e-9


def _sym_info(bad):
    """Symmetric-inference info: the stalled tick's two frame orders disagree (2 mm, 3 deg, confidence 0.1)."""
    def info(k, stalled):
        if stalled:
            return {"sym_dt": 0.002, "sym_dR_deg": 3.0, "confidence": 0.1, **bad}
        return {"sym_dt": 0.0001, "sym_dR_deg": 0.05, "confidence": 0.9}
    return info


@pytest.mark.parametrize("gate", [{"max_disagreement_mm": 1.0}, {"max_disagreement_deg": 1.0},
                                  {"min_confidence": 0.5}])
def test_confidence_gates_reject_a_disagreeing_stall(registry, gate):
    """A stalled tick whose two frame orders disagree does not count; agreeing ticks near the goal do."""
    # each gate sees only its own field fail: the other two values of the stalled tick pass
    fail_only = {"max_disagreement_mm": {"sym_dR_deg": 0.05, "confidence": 0.9},
                 "max_disagreement_deg": {"sym_dt": 0.0001, "confidence": 0.9},
                 "min_confidence": {"sym_dt": 0.0001, "sym_dR_deg": 0.05}}[next(iter(gate))]
    info = _sym_info(fail_only)
    assert run_stalling(registry, stall=[2], info=info).e_t_mm > 10.0  # gate off: the paper rule stops
    gated = run_stalling(registry, stall=[2], info=info, loop=gate)
    assert gated.converged and gated.e_t_mm < 0.3
    stalled = gated.steps[2]  # the records carry each tick's values (steps.csv columns)
    assert (stalled.sym_dt, stalled.sym_dR_deg, stalled.confidence) == tuple(
        info(2, True)[k] for k in ("sym_dt", "sym_dR_deg", "confidence"))
    assert stalled.as_row()["confidence"] == info(2, True)["confidence"]
    assert run(registry).steps[0].as_row()["sym_dt"] is None  # no symmetric estimator: empty column


def test_gate_in_metres_after_the_adapter(registry):
    """max_disagreement_mm reads info["sym_dt"] as metres: 0.5 mm passes a 1 mm gate, 2 mm does not."""
    ok = run_stalling(registry, info=lambda k, s: {"sym_dt": 0.0005}, loop={"max_disagreement_mm": 1.0})
    assert ok.converged
    never = run_stalling(registry, info=lambda k, s: {"sym_dt": 0.002},
                         loop={"max_disagreement_mm": 1.0, "timeout_s": 2.0})
    assert never.reason == "timeout" and never.e_t_mm < 0.3  # at the goal, but never confident enough


def test_gate_without_the_info_key_is_a_config_error(registry):
    from vgmvs.config import ConfigError

    with pytest.raises(ConfigError, match="min_confidence.*symmetric"):
        run(registry, loop={"min_confidence": 0.5})


# ---------------------------------------------------------------- late frames: loop.command_from (docs/loop.md)
def run_late_frames(registry, command_from, drop_pose=False):
    """The kinematic robot with every frame one tick old (robot.realism's frame_delay_frames: 1), the oracle."""
    cfg = make_cfg(loop={"command_from": command_from, "timeout_s": 4.0}, trial={"perturbation": "small", "seed": 3})
    parts = build_components(cfg, registry)
    capture, kept = parts.robot.capture, []

    def late_capture():
        kept.append(capture())
        frame = kept.pop(0) if len(kept) > 1 else kept[0]
        if drop_pose:
            frame.T_w_e = None
        return frame

    def reset(T_w_e):  # a reset starts a new stream, as robot.realism's does (no frame of the reference pose)
        kept.clear()
        return robot_reset(T_w_e)

    robot_reset = parts.robot.reset
    parts.robot.capture, parts.robot.reset = late_capture, reset
    try:
        return run_trial(cfg, parts)
    finally:
        parts.close()


def test_a_late_frame_applied_at_its_capture_pose_converges_where_the_paper_rule_oscillates(registry):
    """One frame of delay: the paper's rule applies an old error to the moved TCP, a full-gain loop without
    damping, and stops where an increment happens to dip below τ; applied at the pose where it was measured,
    the increment is the way to the goal."""
    paper = run_late_frames(registry, "current")
    at_capture = run_late_frames(registry, "capture")
    assert at_capture.converged and at_capture.e_t_mm < 0.05, (at_capture.reason, at_capture.e_t_mm)
    assert at_capture.iterations < 25  # 119 mm at the kinematic robot's 8.3 mm a tick, then exact
    # undamped: after the approach the paper rule's error keeps swinging (2.9 / 5.5 / 8.3 mm here) to the timeout
    assert paper.reason == "timeout"
    assert min(s.e_t_mm for s in paper.steps[-30:]) > 1.0 and max(s.e_t_mm for s in paper.steps[-30:]) > 5.0


def test_capture_without_the_capture_pose_is_a_config_error_not_a_silent_fallback(registry):
    from vgmvs.config import ConfigError

    with pytest.raises(ConfigError, match=r"command_from: capture needs .*Frame.T_w_e"):
        run_late_frames(registry, "capture", drop_pose=True)
