"""Pre-training on random scenes: labels, resumable data generation and resumable training."""

import json

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("torch")

from vgmvs_pretrain.config import load_pretrain_config  # noqa: E402
from vgmvs_pretrain.datagen import generate, shard_path  # noqa: E402
from vgmvs_pretrain.train import PairData, train  # noqa: E402

from vgmvs import se3  # noqa: E402

TINY = ["data.train_scenes=2", "data.val_scenes=1", "data.views_per_scene=3", "data.model_hw=[48, 64]",
        "data.camera.height=60", "data.camera.width=80", "train.preset=vggt_omega_tiny", "train.batch_size=2",
        "train.max_steps=3", "train.checkpoint_every=1", "train.eval_every=2", "train.warmup_steps=1",
        "train.threads=1"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("pretrain")
    cfg = load_pretrain_config(None, TINY)
    generate(cfg.data, root / "data" / "train", 0, 2, progress=False)
    val = cfg.data.model_copy(update={"seed": cfg.data.seed + 1_000_003})
    generate(val, root / "data" / "val", 0, 1, progress=False)
    return cfg, root


def test_shards_hold_views_at_model_size(tiny):
    cfg, root = tiny
    with np.load(shard_path(root / "data" / "train", 0)) as z:
        assert z["images"].shape == (3, 48, 64, 3) and z["images"].dtype == np.uint8
        assert z["T_w_c"].shape == (3, 4, 4)
        assert np.all(z["scale"] > 0.02) and np.all(z["scale"] < 2.0)  # metres: servoing distances


def test_generation_is_deterministic_and_skips_existing(tiny, tmp_path):
    cfg, root = tiny
    again = generate(cfg.data, tmp_path, 1, 1, progress=False)[0]
    with np.load(again) as a, np.load(shard_path(root / "data" / "train", 1)) as b:
        np.testing.assert_array_equal(a["T_w_c"], b["T_w_c"])
    mtime = again.stat().st_mtime_ns
    generate(cfg.data, tmp_path, 1, 1, progress=False)
    assert again.stat().st_mtime_ns == mtime  # an existing shard is not rendered again


def test_label_decodes_to_the_scale_normalised_relative_pose(tiny):
    from vgmvs_vggt import pose_encoding_to_T_c_c0

    _, root = tiny
    data = PairData([shard_path(root / "data" / "train", i) for i in range(2)])
    lab = data.label(1, 0, 2)
    T = pose_encoding_to_T_c_c0(lab[1])
    T_true = se3.inv(data.T_w_c[1, 2]) @ data.T_w_c[1, 0]  # reference camera in the current camera
    np.testing.assert_allclose(T[:3, :3], T_true[:3, :3], atol=1e-6)
    np.testing.assert_allclose(T[:3, 3] * data.scale[1, 0], T_true[:3, 3], atol=1e-6)
    np.testing.assert_allclose(lab[0, :7], [0, 0, 0, 0, 0, 0, 1])


def test_training_resumes_where_it_stopped(tiny):
    cfg, root = tiny
    out = root / "run"
    first = train(cfg.model_copy(update={"train": cfg.train.model_copy(update={"max_steps": 2})}),
                  root / "data", out, progress=False)
    assert first["steps"] == 2
    summary = train(cfg, root / "data", out, progress=False)  # max_steps 3: one more step
    assert summary["steps"] == 3
    rows = (out / "train_log.csv").read_text().strip().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == [1, 2, 3]
    assert (out / "model.safetensors").exists()
    assert json.loads((out / "summary.json").read_text())["held_out"]["pairs"] == 2

    from vgmvs_vggt import load_checkpoint

    model = load_checkpoint(out / "model.safetensors")  # strict: the export is a complete state dict
    assert model.config.variant == "vggt_omega"
