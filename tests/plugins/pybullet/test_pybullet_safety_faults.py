"""Injected faults in PyBullet (RAM insertion, the oracle, no rendering): each ends the trial with its reason, the
arm is stopped, and no goal outside the safety limits reaches the robot (a spy between the guard and the arm)."""

import numpy as np
import pytest
from fault_injection import CrashingEstimator, FaultyRobot, assert_sent_within

from vgmvs.config import load_run_config
from vgmvs.runner import build_components, run_trial

pytest.importorskip("pybullet")

FAST = ["robot.camera.render=false", "trial.perturbation=small", "trial.seed=1"]


@pytest.fixture(scope="module")
def parts():
    """One RAM-insertion world for every fault (a trial resets the arm, as the bench's reused worlds do)."""
    from vgmvs.plugins import build_registry

    cfg = load_run_config("configs/ram_insertion_oracle.yaml", FAST)
    built = build_components(cfg, build_registry())
    yield built
    built.close()


def trial(parts, overrides=(), robot_faults=None, crash=None):
    cfg = load_run_config("configs/ram_insertion_oracle.yaml", [*FAST, *overrides])
    raw, estimator = parts.robot, parts.estimator
    spy = parts.robot = FaultyRobot(raw, **(robot_faults or {}))
    if crash is not None:
        parts.estimator = CrashingEstimator(estimator, *crash)
    try:
        return run_trial(cfg, parts), spy, cfg
    finally:
        parts.robot, parts.estimator = raw, estimator


def test_dropped_frames_stop_the_trial(parts):
    result, spy, cfg = trial(parts, robot_faults={"missing_at": {4, 5, 6}})
    assert result.reason.startswith("safety: 3 camera frames in a row missing or stale (last: missing"), result.reason
    assert [s.failure for s in result.steps][-2:] == ["frame_missing", "frame_missing"]
    assert len(spy.sent) == 2 and spy.stops >= 1
    assert_sent_within(spy.sent, cfg.safety, result.T_w_e0)


def test_a_stale_frame_is_skipped_and_a_run_of_them_stops(parts):
    result, spy, cfg = trial(parts, robot_faults={"stale_from": 4})
    assert result.reason.startswith("safety: 3 camera frames in a row missing or stale (last: stale"), result.reason
    assert result.info["safety"]["stale_frames"] == 3 and spy.stops >= 1
    assert_sent_within(spy.sent, cfg.safety, result.T_w_e0)


def test_estimator_exception_stops_the_arm(parts):
    result, spy, cfg = trial(parts, crash=(4, RuntimeError("injected: CUDA out of memory")))
    assert result.reason == "error" and result.info["error"] == "RuntimeError: injected: CUDA out of memory"
    assert len(spy.sent) == 3 and spy.stops >= 1
    assert_sent_within(spy.sent, cfg.safety, result.T_w_e0)


def test_command_outside_the_box_never_reaches_the_arm(parts):
    """The oracle leads 20 cm back from the target; the box is the target +- 10 cm."""
    oracle = parts.estimator
    saved = oracle.config
    oracle.config = saved.model_copy(update={"translation_bias_mm": (0.0, 0.0, -200.0)})
    try:
        result, spy, cfg = trial(parts, ["trial.perturbation=none", "safety.workspace_margin_m=0.1"])
    finally:
        oracle.config = saved
    assert result.reason.startswith("safety: command leaves the workspace box ("), result.reason
    assert len(spy.sent) >= 3 and spy.stops >= 1
    assert_sent_within(spy.sent, cfg.safety, result.T_w_e0)
    lo, hi = cfg.safety.box(result.T_w_e0)
    p = parts.robot.ee_pose()[:3, 3]
    assert np.all(p >= lo) and np.all(p <= hi)  # the arm itself stayed inside


def test_robot_error_in_mid_motion(parts):
    result, spy, cfg = trial(parts, robot_faults={"error_at": 5, "error_reason": "reflex"})
    assert result.reason == "reflex" and result.iterations == 5
    assert len(spy.sent) == 5 and spy.stops >= 1 and result.success is False
    assert_sent_within(spy.sent, cfg.safety, result.T_w_e0)


def test_dry_run_keeps_the_arm_still(parts):
    result, spy, _ = trial(parts, ["safety.dry_run=true", "loop.timeout_s=0.3"])
    assert spy.sent == [] and result.reason == "timeout" and result.info["safety"]["commands"] == result.iterations
    moved = max(np.linalg.norm(s.T_w_e[:3, 3] - result.steps[0].T_w_e[:3, 3]) for s in result.steps)
    assert moved < 1e-4, moved  # metres: the arm holds its start pose
