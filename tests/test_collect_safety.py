"""`vgmvs collect` runs its sweep behind the safety layer: each limit stops it (the frames so far kept), the goal
that broke a limit never reaches the robot, and the default limits, fitted to the spiral, let a sweep that follows
its plan through."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from vgmvs_reference.kinematic_robot import KinematicRobot

from vgmvs import se3
from vgmvs.collect import collect, parse_collect_config
from vgmvs.dataset import SceneDataset
from vgmvs.types import FrameError

SMALL = {  # the fast sweep of tests/test_collect.py, unchanged: 2 turns in 1 s, peaking near 0.3 m/s
    "scene": {"type": "kinematic_scene"},
    "robot": {"type": "kinematic", "max_linear_speed": 2.0, "max_angular_speed": 5.0, "image_hw": [12, 16]},
    "spiral": {"r_max_mm": 20, "length_mm": 60, "turns": 2, "duration_s": 1.0, "camera_fps": 45, "seed": 7},
    "capture": {"control_hz": 240, "progress": False},
}
T_W_E0 = se3.make(se3.rotvec_to_matrix([math.pi, 0, 0]), [0, 0, 0.3])  # the kinematic scene's target


def _cfg(**safety):
    data = json.loads(json.dumps(SMALL))
    data["safety"] = safety
    return parse_collect_config(data)


@pytest.fixture
def sent(monkeypatch):
    """Every goal that reached the robot."""
    goals: list[np.ndarray] = []
    command = KinematicRobot.command

    def spy(self, T_w_e_goal):
        goals.append(np.array(T_w_e_goal))
        return command(self, T_w_e_goal)

    monkeypatch.setattr(KinematicRobot, "command", spy)
    return goals


def _stopped(tmp_path, registry, cfg, message: str):
    summary = collect(cfg, tmp_path / "ds", registry=registry)
    assert summary.status.startswith(f"robot_error: safety: {message}"), summary.status
    ds = SceneDataset(tmp_path / "ds")
    assert 1 <= len(ds) < cfg.n_planned() and ds.meta["status"] == summary.status  # what was written stays
    return summary


@pytest.mark.parametrize("limit, message, within", [
    ({"workspace_min": [-1, -1, 0.0], "workspace_max": [1, 1, 0.32]}, "command leaves the workspace box",
     lambda T: T[2, 3] <= 0.32),
    ({"max_distance_m": 0.03}, "command is 0.0", lambda T: se3.translation_norm(se3.inv(T_W_E0) @ T) <= 0.03),
    ({"max_angle_deg": 3.0}, "command is turned", lambda T: math.degrees(se3.angle(se3.inv(T_W_E0) @ T)) <= 3.0),
])
def test_each_pose_limit_stops_the_sweep_before_the_goal_is_sent(tmp_path, registry, sent, limit, message, within):
    _stopped(tmp_path, registry, _cfg(**limit), message)
    assert len(sent) > 10 and all(within(T) for T in sent)


def test_the_step_limits_stop_the_sweep(tmp_path, registry, sent):
    _stopped(tmp_path, registry, _cfg(max_step_t_mm=0.5), "command steps")
    _stopped(tmp_path / "R", registry, _cfg(max_step_R_deg=0.02), "command turns")


def test_the_speed_limits_stop_the_sweep(tmp_path, registry):
    summary = _stopped(tmp_path, registry, _cfg(max_linear_speed=0.1), "the TCP moved at")
    assert summary.sim_s < 1.0
    _stopped(tmp_path / "w", registry, _cfg(max_angular_speed_deg=3.0), "the TCP turned at")


@pytest.mark.parametrize("kind", ["missing", "stale"])
def test_a_missing_or_stale_frame_stops_the_sweep(tmp_path, registry, monkeypatch, kind):
    capture = KinematicRobot.capture
    calls = [0]

    def flaky(self):
        calls[0] += 1
        frame = capture(self)
        if calls[0] == 10:
            if kind == "missing":
                raise FrameError("no frame within 100 ms")
            frame.timestamp -= 1.0
        return frame

    monkeypatch.setattr(KinematicRobot, "capture", flaky)
    _stopped(tmp_path, registry, _cfg(), f"1 camera frames in a row missing or stale (last: {kind}")


def test_the_default_limits_fit_the_spiral_and_are_kept_where_set(tmp_path, registry):
    summary = collect(_cfg(), tmp_path / "ds", registry=registry)
    assert summary.complete, summary.status  # the plan itself passes its fitted limits
    from vgmvs.collect import ConicalSpiral
    from vgmvs.collect_safety import planned_maxima

    cfg = _cfg(max_linear_speed=0.9)
    ds = SceneDataset(tmp_path / "ds")
    spiral = ConicalSpiral(ds.T_w_e0, ds.T_e_c, np.array(summary.info["look_at_w"]),
                           np.array(summary.info["axis_w"]), cfg.spiral)
    plan = planned_maxima(spiral, cfg.capture.control_hz)
    limits = cfg.safety.fit(spiral, cfg.capture)
    assert 0.2 < plan["linear_speed"] < 0.5 and 0.06 < plan["distance_m"] < 0.07  # 60 mm long, r 20 mm
    assert limits.max_linear_speed == 0.9  # set in YAML: kept
    assert limits.max_angular_speed_deg == pytest.approx(1.5 * plan["angular_speed_deg"] + 5.0)
    assert limits.max_distance_m == pytest.approx(plan["distance_m"] + 0.03)
    assert limits.max_missing_frames == 1 and not limits.dry_run


def test_a_dry_run_collection_is_refused():
    from vgmvs.config import ConfigError

    with pytest.raises(ConfigError, match="dry_run: a collection must move the arm"):
        _cfg(dry_run=True)
