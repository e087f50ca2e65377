"""``vgmvs learn`` on a real cell: the arm records the stand-in's views behind the safety layer (cell_views.py), on
the franka fake and its fake camera (simulated clock, 127.0.0.1 only), and scene-train trains on them unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fakes import HOME, FakeCamera

from vgmvs import se3
from vgmvs.config import parse_run_config, resolve_component
from vgmvs.safety import SafetyConfig

pytest.importorskip("franky")
torch = pytest.importorskip("torch")

MOUNT = {"position": [0.0, 0.05, 0.0], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]}
BOX_HALF_M = 0.06  # the cell's box about the target: the local views fit, most approach views (2-32 cm) do not


def _cell(hw_registry, tmp_path):
    """The franka fake at HOME with a target taught there (vgmvs teach's files), as a taught scene."""
    from vgmvs.taught import TaughtScene, TaughtSceneConfig, save_taught

    cfg = parse_run_config({"scene": {"type": "kinematic_scene"}, "estimator": {"type": "oracle"},
                            "robot": {"type": "franka", "host": "127.0.0.1", "mount": MOUNT,
                                      "camera": {"type": "fake_camera", "fps": 30}}})
    r = resolve_component("robot", cfg.robot, hw_registry, "test.yaml")
    robot = r.entry.cls(r.config)
    frame = robot.capture()
    save_taught(tmp_path / "taught", frame, robot.ee_pose(), robot.T_e_c)
    scene = TaughtScene(TaughtSceneConfig(path=str(tmp_path / "taught")))
    scene.build(robot)
    return robot, scene


def _safety():
    p = HOME[:3, 3]
    return SafetyConfig(workspace_min=tuple(p - BOX_HALF_M), workspace_max=tuple(p + BOX_HALF_M))


def test_the_arm_records_labelled_views_inside_the_box_and_scene_train_trains_on_them(fake_franky, hw_registry,
                                                                                      tmp_path):
    """Views drawn by the scene-data sampler are recorded at the arm's poses (T_w_e at exposure x the mount),
    those outside the box are refused and counted, never commanded; the shards train the stand-in."""
    from vgmvs_pretrain.cell_views import CellRecorder, record_view_sets
    from vgmvs_pretrain.config import SceneDataConfig, StandInConfig, StandInTrainConfig
    from vgmvs_pretrain.scene_data import shard_file
    from vgmvs_pretrain.scene_train import TaskViews, train

    robot, scene = _cell(hw_registry, tmp_path)
    sdk = fake_franky.last
    data = SceneDataConfig(tasks={"target": "unused.yaml"}, shards_per_task=2, views_per_shard=4, model_hw=(48, 64),
                           p_approach=0.5)
    sets = {"train": (data, data.shards_per_task), "val": (data.model_copy(update={"seed": 7}), 1)}
    try:
        report = record_view_sets(robot, scene, _safety(), sets, "target", 0, tmp_path / "data", (48, 64),
                                  settle_s=0.05, max_draws_per_view=50, progress=False)
        moves_after = len(sdk.moves)
        # a view outside the box is refused without a move and without stopping the arm
        rec = CellRecorder(robot, scene, _safety(), (48, 64), 0.05, 50)
        stops = sdk.stops
        far = HOME @ se3.make(t=np.array([0.0, 0.0, -0.15])) @ robot.T_e_c  # 15 cm back: out of the 6 cm box
        assert "workspace box" in rec.refusal(far)
        assert len(sdk.moves) == moves_after and sdk.stops == stops
    finally:
        robot.close()

    assert report.recorded == 12 and report.refused["workspace box (z)"] + report.refused["workspace box (x)"] \
        + report.refused["workspace box (y)"] == sum(report.refused.values()) > 0
    lo, hi = HOME[:3, 3] - BOX_HALF_M, HOME[:3, 3] + BOX_HALF_M
    targets = [m[1] for m in sdk.moves]
    assert all(np.all(T[:3, 3] >= lo - 1e-9) and np.all(T[:3, 3] <= hi + 1e-9) for T in targets)  # nothing outside
    # the labels: the fake arm's pose at each exposure (at rest at its move's goal) composed with the mount
    T_e_c = se3.from_pos_quat_xyzw(np.array(MOUNT["position"]), np.array(MOUNT["quat_xyzw"]))
    view_goals = targets[:-1]  # the last move takes the arm home to the target
    labels = np.concatenate([np.load(shard_file(tmp_path / "data" / s / "target", k))["T_w_c"]
                             for s, k in (("train", 0), ("train", 1), ("val", 0))])
    np.testing.assert_allclose(labels, np.stack([T @ T_e_c for T in view_goals]), atol=1e-9)
    np.testing.assert_allclose(targets[-1], HOME, atol=1e-12)
    views = TaskViews(tmp_path / "data" / "train" / "target", 2, 16)
    assert views.scale == pytest.approx(0.15 * np.mean(np.sqrt(1 + ((np.mgrid[0:48, 0:64][1] - 31.5) / 60) ** 2
                                                              + ((np.mgrid[0:48, 0:64][0] - 23.5) / 60) ** 2)),
                                        rel=1e-6)  # the standoff plane: the taught look-at 15 cm along the axis
    np.testing.assert_allclose(views.T_w_c0, HOME @ T_e_c, atol=1e-12)

    cfg = StandInConfig(data=data, val_shards_per_task=1, train=StandInTrainConfig(
        init=None, preset="vggt_omega_tiny", batch_size=2, time_budget_min=0.02, warmup_steps=1, points=16,
        eval_views=3, checkpoint_minutes=0.01, threads=1))
    summary = train(cfg, tmp_path / "data", tmp_path / "run", progress=False)
    assert summary["steps"] >= 1 and summary["train_views"] == 8 and (tmp_path / "run" / "model.safetensors").is_file()


def test_a_box_that_refuses_nearly_every_view_ends_the_shard_with_a_reason_not_a_clamp(fake_franky, hw_registry,
                                                                                      tmp_path):
    from vgmvs_pretrain.cell_views import CellRecorder, ViewsRefused
    from vgmvs_pretrain.config import SceneDataConfig

    robot, scene = _cell(hw_registry, tmp_path)
    p = HOME[:3, 3]
    try:
        rec = CellRecorder(robot, scene, SafetyConfig(workspace_min=tuple(p - 1e-4), workspace_max=tuple(p + 1e-4)),
                           (48, 64), 0.0, max_draws_per_view=3)
        moves = len(fake_franky.last.moves)
        with pytest.raises(ViewsRefused, match=r"12 views drawn, 0 of 4 recordable .*widen the safety box"):
            rec.shard(SceneDataConfig(views_per_shard=4), np.random.default_rng(0), 0.15)
        assert len(fake_franky.last.moves) == moves  # not one of them was commanded
    finally:
        robot.close()


@pytest.mark.slow
def test_vgmvs_learn_on_the_franka_fake_records_its_views_with_the_arm_and_writes_the_run(
        fake_franky, hw_registry, monkeypatch, tmp_path, capsys):
    """The whole command with a real arm in the run config (a taught target, the cell's safety box): the views
    are recorded, not rendered, the drawn views outside the box refused, the recipe's on-loop round skipped (no
    free camera on a cell); model, anchor, both adapters and their run configs."""
    import json

    import yaml
    from vgmvs_pretrain.checkpoint import write_weights
    from vgmvs_vggt import build_model, init_random_weights, preset

    from vgmvs import plugins
    from vgmvs.cli import main

    monkeypatch.setattr(plugins, "_DEFAULT", hw_registry)
    robot, _ = _cell(hw_registry, tmp_path)
    robot.close()
    plain = FakeCamera.capture

    def moving_capture(camera):  # the texture shifts with the arm (1 px/mm), so the Sim(3) fit has motion to read
        frame = plain(camera)
        d = np.rint((fake_franky.last.arm.step()[:3, 3] - HOME[:3, 3]) * 1000.0).astype(int)
        frame.rgb = np.roll(frame.rgb, (d[0], d[1]), axis=(0, 1))
        return frame

    monkeypatch.setattr(FakeCamera, "capture", moving_capture)
    init = tmp_path / "tiny.safetensors"
    write_weights(init_random_weights(build_model(preset("vggt_omega_tiny")), seed=0).state_dict(), init,
                  "vggt_omega_tiny", 0)
    lo, hi = HOME[:3, 3] - BOX_HALF_M, HOME[:3, 3] + BOX_HALF_M
    run = {"scene": {"type": "taught", "path": str(tmp_path / "taught")},
           "robot": {"type": "franka", "host": "127.0.0.1", "mount": MOUNT, "camera": {"type": "fake_camera",
                                                                                         "fps": 30}},
           "estimator": {"type": "vggt_omega", "long_side": 64, "threads": 1},
           "safety": {"workspace_min": lo.tolist(), "workspace_max": hi.tolist(), "max_distance_m": 0.1}}
    (tmp_path / "run.yaml").write_text(yaml.safe_dump(run))
    recipe = Path(__file__).resolve().parents[2] / "data" / "learn" / "tiny_recipe.yaml"  # 10 views, seconds
    out = tmp_path / "learned"
    rc = main(["learn", str(tmp_path / "run.yaml"), "--out", str(out), "--budget-min", "0.1", "--init", str(init),
               "--recipe", str(recipe), "--no-progress"])
    printed = capsys.readouterr()
    assert rc == 0, printed.err
    assert "a real cell: the arm records the views" in printed.out
    assert "on-loop rounds skipped (loop_a): a real cell has no free camera to drive" in printed.out
    assert not (out / "data" / "loop_a").exists() and not (out / "work" / "round_1").exists()
    views = json.loads((out / "views.json").read_text())[0]
    assert views["recorded"] == 10 and views["refused"] > 0
    assert all(np.all(m[1][:3, 3] >= lo - 1e-9) and np.all(m[1][:3, 3] <= hi + 1e-9)
               for m in fake_franky.last.moves)  # the spiral's connection: its moves stayed inside too
    for name in ("model.safetensors", "anchors/taught.json", "sim3.json", "finetune.safetensors", "run.yaml",
                 "run_sim3.yaml", "MODEL_CARD.md"):
        assert (out / name).is_file(), name
    assert "recorded by the arm behind the run config's safety limits: 10 views" in (out / "MODEL_CARD.md").read_text()
