"""Reference sets: references drawn over the workspace, moved-target views, pair labels, and training on them."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("pybullet")
torch = pytest.importorskip("torch")

from vgmvs_pretrain.config import ReferenceSpread, load_stand_in_config  # noqa: E402
from vgmvs_pretrain.references import sample_reference  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.resources import folder  # noqa: E402

SMALL_CAMERA = ["robot.camera.height=60", "robot.camera.width=80"]


def _project(T_w_c, K, point_w):
    p = se3.inv(T_w_c) @ np.append(point_w, 1.0)
    return np.array([K[0, 0] * p[0] / p[2] + K[0, 2], K[1, 1] * p[1] / p[2] + K[1, 2]]), p[2]


def test_references_move_the_target_within_the_spread_and_keep_it_in_sight():
    # a downward camera 0.15 m above a look-at point, mount 5 cm along the TCP's y
    look_at = np.array([0.5, 0.0, 0.0])
    T_w_c0 = se3.look_at(look_at + [0.0, 0.0, 0.15], look_at, up=np.array([1.0, 0.0, 0.0]))
    T_e_c = se3.make(t=np.array([0.0, 0.05, 0.0]))
    K = np.array([[100.0, 0, 80], [0, 100.0, 64], [0, 0, 1]])
    axis = np.array([0.0, 0.0, -1.0])
    uv0, _ = _project(T_w_c0, K, look_at)
    spread = ReferenceSpread(p_other_part=0.0, tilt_deg=10.0)
    rng = np.random.default_rng(0)
    factors, yaws = [], []
    for _ in range(200):
        ref = sample_reference(T_w_c0, T_e_c, look_at, axis, [], spread, rng)
        shift = ref.look_at - look_at
        assert abs(shift[2]) < 1e-12  # across the approach axis only
        shift_e = T_w_c0[:3, :3].T @ shift  # in the TCP frame (the mount is a pure translation here)
        assert np.all(np.abs(shift_e[:2]) <= np.array([spread.along_mm, spread.across_mm]) / 1e3 + 1e-12)
        # the new target is where the task's reference saw its own (rotations and the standoff are about it)
        uv, depth = _project(ref.T_w_c0, K, ref.look_at)
        assert np.linalg.norm(uv - uv0) < 1e-6
        factors.append(depth / 0.15)
        yaws.append(math.degrees(se3.angle(ref.T_w_c0[:3, :3].T @ T_w_c0[:3, :3])))
    assert 0.5 - 1e-9 <= min(factors) < 0.6 and 1.8 < max(factors) <= 2.0 + 1e-9
    assert max(yaws) > 150.0  # any yaw about the approach axis


def test_other_part_references_look_at_that_part():
    look_at = np.zeros(3)
    T_w_c0 = se3.look_at(np.array([0.0, 0.0, 0.2]), look_at, up=np.array([1.0, 0.0, 0.0]))
    part = np.array([0.08, -0.03, 0.01])
    spread = ReferenceSpread(p_other_part=1.0, standoff=(1.0, 1.0), yaw_deg=0.0, tilt_deg=0.0)
    ref = sample_reference(T_w_c0, np.eye(4), look_at, np.array([0.0, 0.0, -1.0]), [("slot2", part)], spread,
                           np.random.default_rng(1))
    assert ref.kind == "other_part:slot2"
    np.testing.assert_allclose(ref.look_at, [0.08, -0.03, 0.0], atol=1e-12)  # height kept: standoff unchanged
    np.testing.assert_allclose(ref.T_w_c0[:3, 3], [0.08, -0.03, 0.2], atol=1e-12)


def test_pair_labels_are_relative_to_the_object_and_compose(tmp_path):
    from vgmvs_pretrain.reference_views import ReferenceShard

    rng = np.random.default_rng(2)
    h, w = 16, 20
    T_w_c0 = se3.make(se3.rotvec_to_matrix(rng.normal(size=3) * 0.3), rng.normal(size=3))
    views = [T_w_c0 @ se3.make(se3.rotvec_to_matrix(rng.normal(size=3) * 0.05), rng.normal(size=3) * 0.02)
             for _ in range(3)]
    D = [np.eye(4), se3.make(se3.rotvec_to_matrix([0, 0, 0.1]), [0.03, 0.01, 0.0]), np.eye(4)]
    depth = np.full((h, w), 0.2, np.float16)
    np.savez(tmp_path / "ref_000000.npz", reference=np.zeros((h, w, 3), np.uint8), reference_depth=depth,
             T_w_c0=T_w_c0, look_at=np.zeros(3), scale=0.2, kind="moved",
             images=np.zeros((3, h, w, 3), np.uint8), depths=np.stack([depth] * 3),
             T_w_c=np.stack([d @ v for d, v in zip(D, views)]), D=np.stack(D), tool_mask=np.zeros((h, w), bool),
             K=np.array([[20.0, 0, 10], [0, 20.0, 8], [0, 0, 1]]))
    shard = ReferenceShard(tmp_path / "ref_000000.npz", "task", n_points=8)
    for j in range(3):  # the rendered camera moved with the object: the label is the sampled offset's
        expected = se3.inv(views[j]) @ T_w_c0
        np.testing.assert_allclose(shard.R[j], expected[:3, :3], atol=1e-6)
        np.testing.assert_allclose(shard.t[j] * 0.2, expected[:3, 3], atol=1e-6)
    pair = shard._view_pair(0, 1, rng, 8)
    # view 0 as the reference: T_c1_c0view composed with T_c0view_c0 is T_c1_c0
    T_10 = se3.make(pair.R.astype(np.float64), pair.t.astype(np.float64) * pair.scale)
    T_0r = se3.make(shard.R[0].astype(np.float64), shard.t[0].astype(np.float64) * 0.2)
    T_1r = se3.make(shard.R[1].astype(np.float64), shard.t[1].astype(np.float64) * 0.2)
    np.testing.assert_allclose(T_10 @ T_0r, T_1r, atol=1e-5)


def test_a_moved_target_view_at_the_reference_shows_the_object_where_the_reference_does():
    from vgmvs_pretrain.scene_rig import TaskSceneRig

    rig = TaskSceneRig(str(folder("configs") / "cable_insertion_oracle.yaml"), SMALL_CAMERA)
    try:
        scene = rig.scene
        _, _, seg = rig.camera.render_raw(rig.T_w_c0, segmentation=True)
        on_object = np.isin(seg & ((1 << 24) - 1), scene.target_object_ids()) & ~rig.tool.mask
        ref, _ = rig.render(rig.T_w_c0)
        D = se3.make(t=np.array([0.04, -0.02, 0.0]))  # a shift (no yaw: the world light keeps the shading)
        scene.move_dynamic_group(D)
        moved, _ = rig.render(D @ rig.T_w_c0)
        scene.restore()
        back, _ = rig.render(rig.T_w_c0)
    finally:
        rig.close()
    diff = np.abs(moved.astype(int) - ref.astype(int)).max(axis=2)
    assert on_object.sum() > 200
    assert diff[on_object].mean() < 1.0  # the object, relative to the camera, did not move
    assert diff[~on_object].mean() > 2.0 * diff[on_object].mean() + 1.0  # the rest of the scene did
    np.testing.assert_array_equal(back, ref)  # restore() puts the object back


def test_reference_sets_render_resume_and_train(tmp_path, monkeypatch, capsys):
    from vgmvs_pretrain.cli import stand_in_data
    from vgmvs_pretrain.reference_data import reference_file
    from vgmvs_pretrain.scene_train import train

    monkeypatch.chdir(folder("configs").parent)
    overrides = [
        "data.tasks={ram_insertion: configs/ram_insertion_oracle.yaml}", "data.views_per_shard=2",
        "val_shards_per_task=1", "references.shards_per_task=2", "references.val_shards_per_task=1",
        "references.views_per_reference=3", "references.p_moved=0.5", "references.views.t_approach_m=[0.02, 0.05]",
        "train.batch_size=4", "train.time_budget_min=0.05", "train.eval_views=2", "train.warmup_steps=1",
        "train.p_view_pair=0.5"]
    cfg = load_stand_in_config("pretrain/vggt_omega_small_pairs", overrides)
    data = tmp_path / "data"
    report = stand_in_data(cfg, data, workers=1)
    assert "train" not in report  # p_canonical 0: the task's own reference is not rendered for training
    assert report["references"]["views_rendered"] == 2 * 4 and report["val_references"]["views_rendered"] == 4
    first = reference_file(data / "references" / "ram_insertion", 0)
    stamp = first.stat().st_mtime_ns
    assert stand_in_data(cfg, data, workers=1)["references"]["views_rendered"] == 0  # resumed: nothing new
    assert first.stat().st_mtime_ns == stamp
    with np.load(first) as z:
        assert z["images"].shape == (3, 128, 160, 3) and z["depths"].shape == (3, 128, 160)
    summary = train(cfg, data, tmp_path / "run", progress=False)
    assert summary["steps"] >= 1 and (tmp_path / "run" / "model.safetensors").exists()
    assert summary["train_views"] == 2 * 3
    held_out = summary["held_out"]
    assert held_out["views"] == 3 and "canonical" in held_out  # the curve is the held-out references'
    from vgmvs.cli import main

    args = ["pretrain", "scene-eval", "pretrain/vggt_omega_small_pairs", "--weights",
            str(tmp_path / "run" / "model.safetensors"), "--out", str(tmp_path), "--workers", "1"]
    capsys.readouterr()
    assert main(args + [a for o in overrides for a in ("--set", o)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["held_out_references"]["plain"]["views"] == 3 and "symmetric" in report["canonical"]


def test_stand_in_configs_load_by_name_from_any_folder(tmp_path, monkeypatch):
    from pathlib import Path

    from vgmvs.config import ConfigError

    monkeypatch.chdir(tmp_path)  # not the checkout: the run configs and weights must come from the bundled data
    cfg = load_stand_in_config("pretrain/vggt_omega_small_pairs")
    assert cfg.references is not None
    assert all(Path(p).is_file() for p in cfg.data.tasks.values())
    assert Path(cfg.train.init).is_file()
    with pytest.raises(ConfigError, match="no_such_config"):
        load_stand_in_config("pretrain/no_such_config")


def test_a_reference_folder_refuses_shards_of_another_recipe(tmp_path):
    from vgmvs_pretrain.reference_data import check_recipe

    check_recipe(tmp_path / "ram_insertion", {"references": {"spread": {"yaw_deg": 40.0}}, "seed": 10})
    check_recipe(tmp_path / "ram_insertion", {"references": {"spread": {"yaw_deg": 40.0}}, "seed": 10})  # same: ok
    with pytest.raises(ValueError, match="rendered with another references"):
        check_recipe(tmp_path / "ram_insertion", {"references": {"spread": {"yaw_deg": 180.0}}, "seed": 10})


def test_on_loop_views_to_training_references_train_beside_the_clusters(tmp_path, monkeypatch, capsys):
    from vgmvs_pretrain import reference_dagger
    from vgmvs_pretrain.cli import stand_in_data
    from vgmvs_pretrain.reference_data import reference_file
    from vgmvs_pretrain.scene_train import train

    monkeypatch.chdir(folder("configs").parent)
    overrides = [
        "data.tasks={ram_insertion: configs/ram_insertion_oracle.yaml}", "data.views_per_shard=2",
        "val_shards_per_task=1", "references.shards_per_task=2", "references.val_shards_per_task=1",
        "references.views_per_reference=2", "references.p_moved=0", "train.batch_size=4",
        "train.time_budget_min=0.05", "train.eval_views=2", "train.warmup_steps=1", "extra_references=[onloop]",
        "train.p_extra_references=0.5"]
    cfg = load_stand_in_config("pretrain/vggt_omega_small_pairs", overrides)
    data = tmp_path / "data"
    stand_in_data(cfg, data, workers=1)
    with pytest.raises(FileNotFoundError, match="no on-loop reference shards"):
        train(cfg, data, tmp_path / "run", progress=False)
    weights = str(folder("models") / "vggt_omega_small_scenes" / "model.safetensors")
    refs, onloop = data / "references" / "ram_insertion", data / "onloop" / "ram_insertion"
    report = reference_dagger.collect("configs/ram_insertion_oracle.yaml", weights, refs, onloop, shards=2,
                                      starts_per_shard=1, workers=1, max_ticks=3, progress=False)
    assert report["starts"] == 2
    for k in range(2):
        with np.load(reference_file(refs, k)) as ref, np.load(reference_file(onloop, k)) as views:
            np.testing.assert_array_equal(views["reference"], ref["reference"])  # the same training reference
            assert float(views["scale"]) == float(ref["scale"])
            n = len(views["T_w_c"])
            assert n >= 1 and views["images"].shape == (n, 128, 160, 3) and views["depths"].shape == (n, 128, 160)
            assert not reference_dagger.is_moved_target(views)
    again = reference_dagger.collect("configs/ram_insertion_oracle.yaml", weights, refs, onloop, shards=2,
                                     workers=1, progress=False)
    assert again["starts"] == 0  # resumed: every shard is on disk
    capsys.readouterr()
    summary = train(cfg, data, tmp_path / "run", progress=False)
    assert summary["steps"] >= 1
    assert "onloop: 2 on-loop reference shards" in capsys.readouterr().out


def test_a_moved_target_shard_is_recognised_by_its_motions():
    from vgmvs_pretrain.reference_dagger import is_moved_target

    still = {"D": np.stack([np.eye(4)] * 3)}
    moved = {"D": np.stack([np.eye(4), se3.make(t=np.array([0.01, 0.0, 0.0])), np.eye(4)])}
    assert not is_moved_target(still) and is_moved_target(moved)
