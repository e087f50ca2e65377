"""Data collection (paper Sec. III-E): timestamp pairing, spiral geometry, resumable end-to-end collection."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.collect import (
    CollectConfig,
    CollectObserver,
    ConicalSpiral,
    SpiralConfig,
    StateBuffer,
    approach_axis,
    collect,
    interpolate_pose,
    load_collect_config,
    parse_collect_config,
)
from vgmvs.config import ConfigError
from vgmvs.dataset import SceneDataset

# ------------------------------------------------------------------------------------------- pairing


def _analytic(t: float) -> np.ndarray:
    """A screw-like motion at ~0.1 m/s and ~1 rad/s: fast enough that nearest-state labels are wrong."""
    a, w, v = 0.1, 1.0, 0.02
    R = se3.rotvec_to_matrix([0.0, 0.0, w * t]) @ se3.rotvec_to_matrix([0.3 * t, 0.0, 0.0])
    return se3.make(R, [a * math.cos(w * t), a * math.sin(w * t), v * t])


def test_interpolation_matches_analytic_motion():
    """Pose at a stamped time between 240 Hz states is within 0.05 mm (and 0.001 deg) of the true motion."""
    times = [i / 240.0 for i in range(241)]
    poses = [_analytic(t) for t in times]
    rng = np.random.default_rng(1)
    queries = np.concatenate([(np.arange(240) + 0.5) / 240.0, rng.uniform(0.0, 1.0, 200)])
    worst_t, worst_R, worst_nearest = 0.0, 0.0, 0.0
    for t in queries:
        d = se3.inv(_analytic(t)) @ interpolate_pose(times, poses, float(t))
        worst_t = max(worst_t, se3.translation_norm(d) * 1000.0)
        worst_R = max(worst_R, math.degrees(se3.angle(d)))
        nearest = poses[int(round(t * 240.0))]
        worst_nearest = max(worst_nearest, se3.translation_norm(se3.inv(_analytic(t)) @ nearest) * 1000.0)
    assert worst_t < 0.05
    assert worst_R < 1e-3
    assert worst_nearest > 0.05  # the check has teeth: pairing with the closest state alone fails it


def test_interpolation_exact_on_states_and_refuses_outside():
    times = [0.0, 0.5, 1.0]
    poses = [_analytic(t) for t in times]
    np.testing.assert_allclose(interpolate_pose(times, poses, 0.5), poses[1], atol=1e-15)
    with pytest.raises(ValueError, match="after the last robot state"):
        interpolate_pose(times, poses, 1.01)
    with pytest.raises(ValueError, match="before the first robot state"):
        interpolate_pose(times, poses, -0.1)
    np.testing.assert_allclose(interpolate_pose(times, poses, -0.1, hold_before=True), poses[0])


def test_state_buffer_replaces_same_time_and_refuses_backwards():
    buf = StateBuffer()
    buf.append(0.0, np.eye(4))
    buf.append(0.0, se3.make(t=[1, 0, 0]))
    assert len(buf) == 1 and buf.poses[0][0, 3] == 1.0
    buf.append(1.0, se3.make(t=[3, 0, 0]))
    assert buf.pose_at(0.5)[0, 3] == pytest.approx(2.0)
    with pytest.raises(ValueError, match="backwards"):
        buf.append(0.5, np.eye(4))


# ------------------------------------------------------------------------------------------- spiral


def _spiral(jitter_deg: float = 0.0, seed: int = 0, **kw) -> ConicalSpiral:
    """A spiral in a generic setup: tilted target, rotated mount, look-at point off the optical axis."""
    T_w_e0 = se3.make(se3.rotvec_to_matrix([2.8, 0.4, -0.3]), [0.4, -0.1, 0.25])
    T_e_c = se3.make(se3.rotvec_to_matrix([0.05, -0.1, 0.2]), [0.01, 0.06, 0.02])
    T_w_c0 = T_w_e0 @ T_e_c
    look_at = T_w_c0[:3, 3] + 0.2 * T_w_c0[:3, 2] + 0.02 * T_w_c0[:3, 0]
    axis = -T_w_c0[:3, 2] + 0.3 * T_w_c0[:3, 1]
    cfg = SpiralConfig(r_max_mm=100, length_mm=300, turns=8, rotation_jitter_deg=jitter_deg, seed=seed, **kw)
    return ConicalSpiral(T_w_e0, T_e_c, look_at, axis / np.linalg.norm(axis), cfg)


def test_spiral_apex_radius_length_turns():
    """Apex at the target pose; axial length and radius grow linearly to the configured values; n turns."""
    sp = _spiral()
    np.testing.assert_allclose(sp.T_w_e(0.0), sp.T_w_e0, atol=1e-12)
    np.testing.assert_allclose(sp.T_w_e(-1.0), sp.T_w_e0, atol=1e-12)  # at rest there before the sweep
    s = np.linspace(0.0, 1.0, 4001)
    rel = np.stack([sp.T_w_c(si * sp.duration)[:3, 3] for si in s]) - sp.apex
    axial = rel @ sp.axis
    radial = rel - axial[:, None] * sp.axis
    np.testing.assert_allclose(axial, 0.3 * s, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(radial, axis=1), 0.1 * s, atol=1e-12)
    assert axial[-1] == pytest.approx(0.3, abs=1e-12)
    assert np.linalg.norm(radial[-1]) == pytest.approx(0.1, abs=1e-12)
    phase = np.unwrap(np.arctan2(radial[1:] @ sp.v, radial[1:] @ sp.u))
    np.testing.assert_allclose(phase - phase[0], 2 * math.pi * 8 * (s[1:] - s[1]), atol=1e-9)  # uniform winding
    assert (phase[-1] - phase[0]) / (2 * math.pi) + 8 * s[1] == pytest.approx(8.0, abs=1e-9)  # 8 turns in all
    np.testing.assert_allclose(sp.T_w_e(2 * sp.duration), sp.T_w_e(sp.duration))  # holds the end pose
    # the TCP is the camera through the mount, everywhere
    np.testing.assert_allclose(sp.T_w_e(37.0) @ sp.T_e_c, sp.T_w_c(37.0), atol=1e-12)


def test_geometric_pace_gives_each_decade_of_distance_alike_frames():
    """pace: geometric starts at the apex and ends at the far end like the linear pace, on the same path, but
    the frames taken at a uniform rate fall evenly over log-distance beyond near_mm (linear: 1 % of them
    within 3 mm of the target; geometric: about a third)."""
    lin, geo = _spiral(), _spiral(pace="geometric", near_mm=0.5)
    np.testing.assert_allclose(geo.T_w_e(0.0), geo.T_w_e0, atol=1e-12)
    np.testing.assert_allclose(geo.T_w_c(geo.duration), lin.T_w_c(lin.duration), atol=1e-12)
    ts = np.linspace(0.0, geo.duration, 2001)[1:]
    s_geo = np.array([geo.progress(t) for t in ts])
    assert np.all(np.diff(s_geo) > 0)
    # the same path: geometric pose at time t = linear pose at the time linear reaches the same s
    np.testing.assert_allclose(geo.T_w_c(ts[500]), lin.T_w_c(s_geo[500] * lin.duration), atol=1e-12)
    dist = {name: np.array([np.linalg.norm(sp.T_w_c(t)[:3, 3] - sp.apex) * 1000 for t in ts])
            for name, sp in (("lin", lin), ("geo", geo))}
    assert np.mean(dist["lin"] < 3.0) < 0.02
    assert 0.25 < np.mean(dist["geo"] < 3.0) < 0.45
    decades = [np.mean((dist["geo"] >= lo) & (dist["geo"] < 10 * lo)) for lo in (1.0, 10.0)]
    assert decades[0] == pytest.approx(decades[1], rel=0.25)


def test_spiral_keeps_looking_at_the_target():
    """Without jitter the look-at point stays on the reference's sight line (same angle to the optical axis)."""
    sp = _spiral()
    z0 = sp.T_w_c0[:3, 2]
    angle0 = math.acos(np.clip(np.dot(z0, sp.d0), -1, 1))
    assert angle0 > 0.05  # the setup is generic: the look-at point is off the optical axis
    for t in np.linspace(0.0, sp.duration, 97):
        T = sp.T_w_c(t)
        d = sp.look_at_w - T[:3, 3]
        d /= np.linalg.norm(d)
        d_cam = T[:3, :3].T @ d  # the sight line in camera coordinates never changes
        np.testing.assert_allclose(d_cam, sp.T_w_c0[:3, :3].T @ sp.d0, atol=1e-9)


def test_spiral_jitter_bounded_smooth_and_seeded():
    """Jitter is at most the configured angle, reaches near it, is zero at the apex and follows the seed."""
    sp = _spiral(jitter_deg=1.0, seed=3)
    ts = np.linspace(0.0, sp.duration, 2001)
    ang = np.array([math.degrees(se3.angle_between(sp.look_at_T_w_c(sp.progress(t)), sp.T_w_c(t))) for t in ts])
    assert ang.max() <= 1.0 + 1e-9
    assert ang.max() > 0.7
    assert ang[0] < 1e-9  # zero at the apex, to float64 rounding (degrees)
    # smooth: between neighbouring samples (60 ms apart) the jitter changes by far less than its range
    assert np.max(np.abs(np.diff(ang))) < 0.2
    same = _spiral(jitter_deg=1.0, seed=3)
    other = _spiral(jitter_deg=1.0, seed=4)
    np.testing.assert_array_equal(same.T_w_e(50.0), sp.T_w_e(50.0))
    assert se3.angle_between(other.T_w_e(50.0), sp.T_w_e(50.0)) > 1e-4


class _Task:
    axis_e = (0.0, 0.0, 1.0)


class _SceneWithTask:
    def __init__(self):
        self.config = type("Cfg", (), {"task": _Task()})()


def test_approach_axis_sources():
    """Opposite to the task motion when the scene has one; else the camera's -z; an explicit axis wins."""
    T_w_e0 = se3.make(se3.rotvec_to_matrix([0.3, -0.2, 1.0]), [0.1, 0.2, 0.3])
    T_e_c = se3.make(se3.rotvec_to_matrix([0.0, 0.2, 0.0]), [0.0, 0.05, 0.0])
    axis, source = approach_axis(_SceneWithTask(), T_w_e0, T_e_c)
    assert source == "task"
    np.testing.assert_allclose(axis, -T_w_e0[:3, 2], atol=1e-12)
    axis, source = approach_axis(object(), T_w_e0, T_e_c)
    assert source == "camera"
    np.testing.assert_allclose(axis, -(T_w_e0 @ T_e_c)[:3, 2], atol=1e-12)
    axis, source = approach_axis(_SceneWithTask(), T_w_e0, T_e_c, (0.0, 0.0, 2.0))
    assert source == "spiral.axis_w"
    np.testing.assert_allclose(axis, [0, 0, 1])
    with pytest.raises(ValueError, match="non-zero"):
        approach_axis(object(), T_w_e0, T_e_c, (0.0, 0.0, 0.0))


# ------------------------------------------------------------------------------------- collection

SMALL = {
    "scene": {"type": "kinematic_scene"},
    # fast limits so the free-flying robot tracks the short sweep exactly
    "robot": {"type": "kinematic", "max_linear_speed": 2.0, "max_angular_speed": 5.0, "image_hw": [12, 16]},
    "spiral": {"r_max_mm": 20, "length_mm": 60, "turns": 2, "duration_s": 1.0, "camera_fps": 45, "seed": 7},
    "capture": {"control_hz": 240, "progress": False},
}


def _cfg(**changes) -> CollectConfig:
    data = json.loads(json.dumps(SMALL))
    for dotted, value in changes.items():
        section, key = dotted.split("__")
        data[section][key] = value
    return parse_collect_config(data)


def _content(path):
    """Everything a dataset holds that must not depend on interruptions."""
    ds = SceneDataset(path)
    images = [ds.image(i) for i in range(len(ds))]
    return ds.rows, images


def test_collect_kinematic_end_to_end(tmp_path, registry):
    """A small sweep writes a dataset that SceneDataset reads back with correct labels and metadata."""
    cfg = _cfg()
    summary = collect(cfg, tmp_path / "ds", registry=registry)
    assert summary.complete and summary.status == "complete"
    assert summary.n_frames == cfg.n_planned() == 46  # reference + 45 Hz for 1 s
    ds = SceneDataset(tmp_path / "ds")
    assert len(ds) == 46 and ds.reference_index == 0
    np.testing.assert_allclose(ds.T_w_e[0], ds.T_w_e0, atol=1e-15)
    np.testing.assert_allclose(ds.T_w_e0, se3.make(se3.rotvec_to_matrix([math.pi, 0, 0]), [0, 0, 0.3]), atol=1e-12)
    np.testing.assert_allclose(np.diff(ds.timestamps), 1.0 / 45.0, atol=1e-9)  # camera at its own rate
    assert ds.image(5).shape == (12, 16, 3)
    assert ds.meta["image_hw"] == [12, 16] and ds.meta["axis_source"] == "task"
    np.testing.assert_allclose(ds.K, [[60, 0, 7.5], [0, 60, 5.5], [0, 0, 1]])
    np.testing.assert_allclose(ds.T_e_c, se3.make(t=[0, 0.05, 0]))
    # labels: the robot's true pose at exposure (the kinematic robot reports it) within 0.05 mm
    assert max(r["pair_error_mm"] for r in ds.rows) < 0.05
    assert max(r["path_error_mm"] for r in ds.rows) < 0.05 and ds.meta["path_error_max_mm"] < 0.05
    # ... and they follow the planned spiral (this robot tracks exactly), 20 mm wide and 60 mm long at the end
    spiral = ConicalSpiral(ds.T_w_e0, ds.T_e_c, ds.meta["spiral"]["look_at_w"], ds.meta["spiral"]["axis_w"],
                           cfg.spiral)
    for i in (1, 17, 45):
        d = se3.inv(spiral.T_w_e(ds.timestamps[i])) @ ds.T_w_e[i]
        assert se3.translation_norm(d) < 1e-5  # 10 um: chord of the 240 Hz state stream on this fast sweep
    rel = (ds.T_w_e[-1] @ ds.T_e_c)[:3, 3] - spiral.apex
    assert float(rel @ spiral.axis) == pytest.approx(0.06, abs=1e-6)
    # camera ground truth rides along and matches the label through the (error-free) mount
    np.testing.assert_allclose(np.reshape(ds.rows[9]["T_w_c"], (4, 4)), ds.T_w_e[9] @ ds.T_e_c, atol=1e-6)
    # eq:gt_delta label, and the robot state stream is saved
    np.testing.assert_allclose(ds.label_T_ei_e0(0), np.eye(4), atol=1e-12)
    states = np.load(tmp_path / "ds" / "robot_states.npz")
    assert states["t"].shape == (241,) and states["T_w_e"].shape == (241, 4, 4)


def test_collect_resume_after_stop_equals_uninterrupted(tmp_path, registry):
    """Stopping at max_frames, then rerunning, gives exactly the content of one uninterrupted collection."""
    collect(_cfg(capture__thin=3), tmp_path / "full", registry=registry)
    first = collect(_cfg(capture__thin=3, capture__max_frames=6), tmp_path / "resumed", registry=registry)
    assert first.status == "partial" and first.n_frames == 6
    assert len(SceneDataset(tmp_path / "resumed")) == 6
    second = collect(_cfg(capture__thin=3), tmp_path / "resumed", registry=registry)
    assert second.complete and second.n_new == 16 - 6
    rows_a, imgs_a = _content(tmp_path / "full")
    rows_b, imgs_b = _content(tmp_path / "resumed")
    assert rows_a == rows_b
    assert all(np.array_equal(a, b) for a, b in zip(imgs_a, imgs_b))
    # once complete, a rerun writes nothing
    assert collect(_cfg(capture__thin=3), tmp_path / "resumed", registry=registry).n_new == 0


class _Interrupt(CollectObserver):
    def __init__(self, after: int):
        self.after = after

    def on_pair(self, index, frame, T_w_e):
        if index == self.after:
            raise KeyboardInterrupt


def test_collect_resume_after_hard_interruption(tmp_path, registry):
    """Ctrl-C mid-sweep and a torn last line lose nothing written; the rerun completes the same dataset."""
    cfg = _cfg(capture__thin=3)
    collect(cfg, tmp_path / "full", registry=registry)
    with pytest.raises(KeyboardInterrupt):
        collect(cfg, tmp_path / "cut", registry=registry, observers=[_Interrupt(after=9)])
    ds = SceneDataset(tmp_path / "cut")
    assert len(ds) == 10 and ds.meta["status"] == "interrupted"
    with open(tmp_path / "cut" / "frames.jsonl", "a") as f:  # a write cut in the middle of a line
        f.write('{"index": 10, "image": "images/0000')
    collect(cfg, tmp_path / "cut", registry=registry)
    assert _content(tmp_path / "full")[0] == _content(tmp_path / "cut")[0]


def test_collect_refuses_to_resume_with_another_config(tmp_path, registry):
    collect(_cfg(capture__thin=3, capture__max_frames=4), tmp_path / "ds", registry=registry)
    with pytest.raises(ConfigError, match=r"spiral.seed: 7 -> 8"):
        collect(_cfg(capture__thin=3, spiral__seed=8), tmp_path / "ds", registry=registry)


def test_collect_robot_refusal_is_data(tmp_path, registry):
    """A workspace violation mid-sweep ends with a reason; the frames written so far stay readable."""
    cfg = _cfg(robot__workspace_max=[2.0, 2.0, 0.32])  # the sweep rises 60 mm above z = 0.3 m
    summary = collect(cfg, tmp_path / "ds", registry=registry)
    assert summary.status.startswith("robot_error: workspace") and "workspace: workspace" not in summary.status
    ds = SceneDataset(tmp_path / "ds")
    assert 1 < len(ds) < cfg.n_planned() and ds.meta["status"] == summary.status


def test_collect_stops_when_the_robot_does_not_follow(tmp_path, registry):
    """A robot too slow for the sweep strays from the planned path: 'tracking_error', frames so far kept."""
    cfg = _cfg(robot__max_linear_speed=0.02)  # the sweep needs ~0.25 m/s
    summary = collect(cfg, tmp_path / "ds", registry=registry)
    import re

    found = re.match(r"tracking_error: the TCP is ([0-9.]+) mm", summary.status)
    assert found and 10.0 < float(found.group(1)) < 11.0  # stopped as soon as it crossed the 10 mm limit
    ds = SceneDataset(tmp_path / "ds")
    assert 1 < len(ds) < cfg.n_planned() and ds.meta["path_error_max_mm"] > 10.0
    assert max(r["path_error_mm"] for r in ds.rows) <= 10.0
    relaxed = collect(_cfg(robot__max_linear_speed=0.02, capture__max_path_error_mm=None,
                           capture__max_path_error_deg=None), tmp_path / "ds", registry=registry)
    assert relaxed.complete  # the limit does not change the content, so the same folder resumes


def test_collect_config_errors_name_the_field(tmp_path):
    with pytest.raises(ConfigError, match=r"spiral.r_max: unknown field"):
        parse_collect_config({**SMALL, "spiral": {"r_max": 3}})
    with pytest.raises(ConfigError, match=r"capture.thin"):
        parse_collect_config({**SMALL, "capture": {"thin": 0}})
    assert CollectConfig.model_validate({"scene": {"type": "s"}, "robot": {"type": "r"}}).n_planned() == 10801


def test_collect_configs_in_repo_validate(registry):
    from pathlib import Path

    from vgmvs.config import resolve_component

    files = sorted(Path(__file__).resolve().parents[1].glob("configs/collect/*.yaml"))
    assert files
    for path in files:
        cfg = load_collect_config(path)
        if cfg.robot.type in registry.entries["robot"] and cfg.scene.type in registry.entries["scene"]:
            resolve_component("robot", cfg.robot, registry, str(path))
            resolve_component("scene", cfg.scene, registry, str(path))


def test_cli_collect(tmp_path, capsys):
    """`vgmvs collect CONFIG --out DIR --set ...` (the subcommand alone, independent of other commands)."""
    import argparse

    import yaml

    from vgmvs.commands import collect as command

    parser = argparse.ArgumentParser(prog="vgmvs")
    command.register(parser.add_subparsers(dest="command", required=True))
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(SMALL))
    args = parser.parse_args(["collect", str(cfg), "--out", str(tmp_path / "ds"), "--set", "capture.max_frames=5",
                              "--json"])
    assert args.func(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_frames"] == 5 and doc["status"] == "partial" and doc["n_planned"] == 46
    assert SceneDataset(tmp_path / "ds").meta["command"][:2] == ["vgmvs", "collect"]
    bad = parser.parse_args(["collect", str(cfg), "--out", str(tmp_path / "ds"), "--set", "spiral.seed=1"])
    with pytest.raises(ConfigError, match="another config"):
        bad.func(bad)


def test_collect_rerun_recording(tmp_path, registry):
    """record.rerun writes the planned spiral, the state stream, every pair's label and a thinned image stream."""
    pytest.importorskip("rerun")
    from vgmvs.recording import read_recording

    rrd = tmp_path / "collect.rrd"
    data = json.loads(json.dumps(SMALL))
    data["capture"]["thin"] = 3
    data["record"] = {"rerun": str(rrd), "image_every": 4}
    cfg = parse_collect_config(data)
    summary = collect(cfg, tmp_path / "ds", registry=registry)
    assert summary.complete
    rows = read_recording(rrd)
    assert all(r["static"] for r in rows["/world/spiral/tcp"])
    tcp = [r for r in rows["/world/tcp"] if not r["static"] and r.get("Transform3D:translation") is not None]
    assert len(tcp) == 240  # one per control tick after the start state
    labels = [r for r in rows["/world/label"] if r.get("Transform3D:translation") is not None]
    assert len(labels) == 16
    images = [r for r in rows["/world/camera/image"] if r.get("EncodedImage:blob") is not None]
    assert len(images) == 4  # samples 0, 4, 8, 12


def test_collect_in_pybullet_scene(tmp_path, registry):
    """A few frames in a real scene (Panda, cable_picking, 48x64): rendered images, consistent labels."""
    pytest.importorskip("pybullet")
    if "pybullet_scene" not in registry.entries["scene"]:
        pytest.skip("the PyBullet plugin is not registered")
    cfg = parse_collect_config({
        "scene": {"type": "pybullet_scene", "name": "cable_picking"},
        "robot": {"type": "pybullet_panda", "camera": {"height": 48, "width": 64, "depth": False}},
        "spiral": {"r_max_mm": 10, "length_mm": 30, "turns": 1, "duration_s": 0.5, "camera_fps": 10},
        "capture": {"progress": False},
    })
    summary = collect(cfg, tmp_path / "ds", registry=registry)
    assert summary.complete, summary.status
    ds = SceneDataset(tmp_path / "ds")
    assert len(ds) == 6 and ds.meta["axis_source"] == "task"
    images = np.stack([ds.image(i) for i in range(len(ds))]).astype(float)
    assert images.std() > 5.0  # rendered, not blank
    assert np.abs(images[-1] - images[0]).mean() > 1.0  # the view changes along the sweep
    # the reference is at the scene's target (IK at rest), and the label stream matches the robot's own poses
    d0 = se3.inv(np.asarray(ds.meta["T_w_e0_target"])) @ ds.T_w_e0
    assert se3.translation_norm(d0) * 1000.0 < 0.05
    assert max(r["pair_error_mm"] for r in ds.rows) < 0.05
    T_e_c_true = np.asarray(ds.meta["T_e_c_true"])
    for i in range(len(ds)):
        np.testing.assert_allclose(np.reshape(ds.rows[i]["T_w_c"], (4, 4)), ds.T_w_e[i] @ T_e_c_true, atol=1e-6)
    # the arm really follows the spiral: it ends near the planned end, 30 mm up the approach axis
    spiral = ConicalSpiral(ds.T_w_e0, ds.T_e_c, ds.meta["spiral"]["look_at_w"], ds.meta["spiral"]["axis_w"],
                           cfg.spiral)
    rel = (ds.T_w_e[-1] @ ds.T_e_c)[:3, 3] - spiral.apex
    assert float(rel @ spiral.axis) == pytest.approx(0.03, abs=0.01)


def test_collect_refuses_to_resume_with_another_scene_build(tmp_path, registry):
    """Same config, but the scene YAML it names changed (a body moved, a colour): the resume is refused with the
    scene fingerprint named; the unchanged scene resumes. Datasets also refuse another reference pose."""
    pytest.importorskip("pybullet")
    if "pybullet_scene" not in registry.entries["scene"]:
        pytest.skip("the PyBullet plugin is not registered")
    import yaml

    from vgmvs.resources import folder

    scene_yaml = tmp_path / "scene.yaml"
    scene = yaml.safe_load((folder("scenes") / "cable_picking.yaml").read_text())
    scene_yaml.write_text(yaml.safe_dump(scene))

    def cfg(max_frames):
        return parse_collect_config({
            "scene": {"type": "pybullet_scene", "path": str(scene_yaml)},
            "robot": {"type": "pybullet_panda", "camera": {"height": 24, "width": 32, "depth": False}},
            "spiral": {"r_max_mm": 10, "length_mm": 30, "turns": 1, "duration_s": 0.5, "camera_fps": 10},
            "capture": {"progress": False, "max_frames": max_frames},
        })

    out = tmp_path / "ds"
    assert collect(cfg(2), out, registry=registry).n_frames == 2
    meta = json.loads((out / "meta.json").read_text())
    assert len(meta["scene_fingerprint"]) == len(meta["robot_fingerprint"]) == 40
    original = yaml.safe_dump(scene)
    scene["bodies"][-1]["position"][0] += 0.01  # a mug in the background moved by 1 cm
    scene_yaml.write_text(yaml.safe_dump(scene))
    with pytest.raises(ConfigError, match="another robot or scene build .*scene fingerprint"):
        collect(cfg(3), out, registry=registry)
    scene_yaml.write_text(original)
    assert collect(cfg(3), out, registry=registry).n_frames == 3  # the same build resumes
    meta = json.loads((out / "meta.json").read_text())
    meta["T_w_e0"][0][3] += 1e-4  # as if the arm had reached the target elsewhere (another IK, another model)
    (out / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError, match="T_w_e0 differs"):
        collect(cfg(4), out, registry=registry)


def test_robot_error_reason_is_said_once():
    from vgmvs.types import RobotError

    assert RobotError("collision: link 3 with table", "collision").describe() == "collision: link 3 with table"
    assert RobotError("z above 0.32 m", "workspace").describe() == "workspace: z above 0.32 m"


def test_collect_records_the_true_mount(tmp_path, registry):
    """With a simulated hand–eye error, meta.T_e_c stays nominal, meta.T_e_c_true and each row's T_w_c are true."""
    cfg = _cfg(robot__mount_error_mm=[2.0, -1.0, 1.5], robot__mount_error_deg=[0.5, -0.3, 0.4],
               capture__thin=9)
    collect(cfg, tmp_path / "ds", registry=registry)
    ds = SceneDataset(tmp_path / "ds")
    nominal = se3.make(t=[0, 0.05, 0])
    error = se3.make(se3.rotvec_to_matrix(np.radians([0.5, -0.3, 0.4])), np.array([2.0, -1.0, 1.5]) / 1000.0)
    np.testing.assert_allclose(ds.T_e_c, nominal, atol=1e-15)
    np.testing.assert_allclose(np.asarray(ds.meta["T_e_c_true"]), nominal @ error, atol=1e-12)
    for i in range(len(ds)):
        np.testing.assert_allclose(np.reshape(ds.rows[i]["T_w_c"], (4, 4)), ds.T_w_e[i] @ nominal @ error,
                                   atol=1e-6)
