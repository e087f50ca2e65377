"""The safety layer (vgmvs/safety.py) with the kinematic robot: every limit ends the trial with its reason, stops
the arm, and no goal outside the limits reaches the robot's command (a spy robot keeps what reached it)."""

import json

import numpy as np
import pytest
from fault_injection import CrashingEstimator, FaultyRobot, assert_sent_within

from vgmvs import se3
from vgmvs.config import ConfigError, parse_run_config
from vgmvs.runner import build_components, run_trial
from vgmvs.safety import SafeRobot, SafetyConfig, SafetyViolation

UP_200MM = {"translation_bias_mm": [0.0, 0.0, -200.0]}  # the oracle leads 20 cm up, away from the scene


def make_cfg(**sections):
    data = {"scene": {"type": "kinematic_scene"}, "robot": {"type": "kinematic"}, "estimator": {"type": "oracle"}}
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value}
    return parse_run_config(data)


def run(registry, *, robot_faults=None, crash=None, echo=None, **sections):
    """One trial; the robot is wrapped in a FaultyRobot (returned) and the estimator optionally crashes."""
    cfg = make_cfg(**sections)
    parts = build_components(cfg, registry)
    parts.robot = spy = FaultyRobot(parts.robot, **(robot_faults or {}))
    if crash is not None:
        parts.estimator = CrashingEstimator(parts.estimator, *crash)
    try:
        return run_trial(cfg, parts, echo=echo), spy, cfg
    finally:
        parts.close()


def test_command_outside_the_box_stops_before_it_is_sent(registry):
    """A biased estimate leads out of the box: the trial ends with the box reason, nothing outside was sent."""
    result, spy, cfg = run(registry, estimator=UP_200MM, trial={"perturbation": "none"},
                           safety={"workspace_margin_m": 0.1})
    assert result.reason.startswith("safety: command leaves the workspace box (z="), result.reason
    assert "> 0.400)" in result.reason
    assert spy.stops >= 1 and len(spy.sent) >= 3  # it moved a while, then stopped
    assert_sent_within(spy.sent, cfg.safety, result.T_w_e0)
    assert result.e_t_mm < 100.0 + 1e-6  # never went past the box's face, 10 cm above the target


def test_distance_from_the_target_is_a_limit(registry):
    result, spy, cfg = run(registry, estimator=UP_200MM, trial={"perturbation": "none"},
                           safety={"max_distance_m": 0.05})
    assert result.reason.startswith("safety: command is 0.0") and "safety.max_distance_m = 0.05" in result.reason
    assert_sent_within(spy.sent, cfg.safety, result.T_w_e0)
    assert spy.stops >= 1


def test_a_start_outside_the_limits_ends_the_trial_before_the_loop(registry):
    result, spy, _ = run(registry, safety={"max_distance_m": 0.1})  # large starts are 15-30 cm away
    assert result.reason.startswith("safety: reset goal is 0.") and result.iterations == 0, result.reason
    assert spy.sent == [] and spy.stops == 1
    assert np.allclose(spy.ee_pose(), result.T_w_e0)  # not moved to the start either: still at the target


def test_step_limit_refuses_a_goal_before_the_robot_sees_it(registry):
    cfg = make_cfg()
    parts = build_components(cfg, registry)
    spy = FaultyRobot(parts.robot)
    T0 = parts.scene.target_ee_pose()
    guarded = SafeRobot(spy, SafetyConfig(max_step_t_mm=10.0), T0)
    guarded.reset(T0)
    guarded.command(T0 @ se3.make(t=[0.0, 0.0, 0.009]))  # 9 mm: passes
    with pytest.raises(SafetyViolation) as err:
        guarded.command(T0 @ se3.make(t=[0.0, 0.0, 0.030]))
    assert err.value.describe() == ("safety: command steps 30.0 mm from the current TCP pose "
                                    "(limit safety.max_step_t_mm = 10.0)")
    assert len(spy.sent) == 1 and spy.stops == 1
    with pytest.raises(SafetyViolation, match="not a finite"):
        guarded.command(np.full((4, 4), np.nan))
    assert len(spy.sent) == 1


def test_a_clamp_above_the_step_limit_is_a_config_error(registry):
    cfg = make_cfg(loop={"max_step_t_mm": 30.0})
    parts = build_components(cfg, registry)
    with pytest.raises(ConfigError, match=r"loop.max_step_t_mm: the per-tick clamp \(30.0 mm\) is above safety"):
        run_trial(cfg, parts)


def test_measured_speed_above_the_limit_stops(registry):
    """The kinematic robot moves at its 0.25 m/s; a 0.1 m/s limit stops the first tick."""
    result, spy, _ = run(registry, safety={"max_linear_speed": 0.1})
    assert result.reason.startswith("safety: the TCP moved at 0.250 m/s"), result.reason
    assert result.iterations == 1 and spy.stops >= 1


def test_k_missing_frames_stop_fewer_are_skipped_ticks(registry):
    """Capture 1 is the reference; ticks 1-3 miss their frames: the third stops the trial (K = 3)."""
    result, spy, _ = run(registry, robot_faults={"missing_at": {3, 4, 5}})
    assert result.reason == ("safety: 3 camera frames in a row missing or stale (last: missing, injected: no frame "
                             "within the timeout; limit safety.max_missing_frames = 3)")
    assert [s.failure for s in result.steps] == [None, "frame_missing", "frame_missing"]
    assert len(spy.sent) == 1  # only tick 0 commanded: a tick without a frame commands nothing
    assert spy.stops >= 1

    result, _, _ = run(registry, robot_faults={"missing_at": {3, 4}})
    assert result.converged, result.reason
    assert sum(s.failure == "frame_missing" for s in result.steps) == 2


def test_stale_frames_stop(registry):
    result, spy, _ = run(registry, robot_faults={"stale_from": 4}, safety={"max_missing_frames": 2})
    assert result.reason.startswith("safety: 2 camera frames in a row missing or stale (last: stale, timestamp ")
    assert [s.failure for s in result.steps][-1] == "frame_stale"
    assert spy.stops >= 1 and result.info["safety"]["stale_frames"] == 2


def test_estimator_exception_stops_the_arm_and_is_the_reason(registry):
    result, spy, _ = run(registry, crash=(3, RuntimeError("injected crash")))
    assert result.reason == "error" and result.info["error"] == "RuntimeError: injected crash"
    assert "injected crash" in result.info["traceback"]
    assert len(spy.sent) == 2 and spy.stops >= 1


def test_robot_error_in_mid_motion_stops(registry):
    result, spy, _ = run(registry, robot_faults={"error_at": 4, "error_reason": "reflex"})
    assert result.reason == "reflex" and result.iterations == 4
    assert spy.stops >= 1 and result.success is False


def test_ctrl_c_stops_the_arm(registry):
    result, spy, _ = run(registry, crash=(3, KeyboardInterrupt()))
    assert result.reason == "interrupted" and spy.stops >= 1 and len(spy.sent) == 2


def test_dry_run_never_commands_and_prints_each_goal(registry):
    lines = []
    result, spy, _ = run(registry, echo=lines.append, safety={"dry_run": True}, loop={"timeout_s": 0.5})
    assert spy.sent == [] and result.reason == "timeout"
    poses = np.array([s.T_w_e for s in result.steps])
    assert np.allclose(poses, poses[0])  # the arm stayed put
    assert len(lines) == result.iterations == result.info["safety"]["commands"]
    assert lines[0].startswith("dry run: t=") and "would command p=[" in lines[0]


def test_dry_run_does_not_move_hardware_to_the_start(registry):
    """A robot without ground truth (hardware) is not reset in a dry run: it stays where it is."""
    cfg = make_cfg()
    parts = build_components(cfg, registry)
    spy = FaultyRobot(parts.robot)
    spy.true_T_w_c = lambda: None  # what a real arm reports
    T0 = parts.scene.target_ee_pose()
    spy.reset(T0)
    lines = []
    SafeRobot(spy, SafetyConfig(dry_run=True), T0, echo=lines.append).reset(T0 @ se3.make(t=[0.0, 0.0, -0.1]))
    assert np.allclose(spy.ee_pose(), T0) and "the arm stays where it is" in lines[0]


def test_safety_section_errors_name_the_field():
    with pytest.raises(ConfigError, match="safety: .*set both workspace_min and workspace_max"):
        make_cfg(safety={"workspace_min": [0.0, 0.0, 0.0]})
    with pytest.raises(ConfigError, match=r"safety.max_missing_framez: unknown field"):
        make_cfg(safety={"max_missing_framez": 2})
    with pytest.raises(ConfigError, match="must be below workspace_max"):
        make_cfg(safety={"workspace_min": [0.0, 0.0, 1.0], "workspace_max": [1.0, 1.0, 0.5]})


def test_cli_ctrl_c_ends_with_interrupted_and_no_traceback(tmp_path, monkeypatch, capsys):
    from vgmvs_reference.oracle import OracleEstimator

    from vgmvs.cli import main

    def interrupted(self, frame):
        raise KeyboardInterrupt

    monkeypatch.setattr(OracleEstimator, "estimate", interrupted)
    assert main(["run", "configs/kinematic_oracle.yaml", "--out", str(tmp_path)]) == 130
    assert json.loads((tmp_path / "result.json").read_text())["reason"] == "interrupted"
    assert "Traceback" not in capsys.readouterr().err


def test_cli_dry_run_prints_commands_and_a_summary(tmp_path, capsys):
    from vgmvs.cli import main

    assert main(["run", "configs/kinematic_oracle.yaml", "--out", str(tmp_path), "--dry-run",
                 "--set", "loop.timeout_s=0.2"]) == 0
    out = capsys.readouterr().out.splitlines()
    goals = [line for line in out if line.startswith("dry run: t=")]
    assert len(goals) == 6  # 0.2 s at 30 Hz
    assert out[-1].startswith("dry run: 6 commands not sent, largest step 20.00 mm")
