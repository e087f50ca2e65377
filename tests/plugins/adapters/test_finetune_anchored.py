"""Fine-tuning the anchored reading (estimator.anchored): the trainer scores T_C_A inv(T_R_A) as the loop uses it."""

import numpy as np
import pytest
import yaml

torch = pytest.importorskip("torch")

from adapters_helpers import adapt_cli, finetune_config, held_out_t_error_mm, read_head, write_dataset  # noqa: E402
from vgmvs_adapters.finetune import FinetuneAdapter, read_artifact_meta  # noqa: E402
from vgmvs_adapters.finetune_config import FinetuneConfig  # noqa: E402
from vgmvs_vggt.anchor import Anchor, write_anchor  # noqa: E402
from vgmvs_vggt.estimator import VggtOmegaEstimator  # noqa: E402
from vgmvs_vggt.estimator_config import VggtOmegaConfig  # noqa: E402

from vgmvs.dataset import SceneDataset  # noqa: E402


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("ft_anchored")
    data = write_dataset(root / "data", n=24, hw=(32, 32))
    ds = SceneDataset(data)
    rgb = np.random.default_rng(9).integers(0, 256, (32, 32, 3), dtype=np.uint8)
    anchor = write_anchor(root / "anchors", Anchor(name="scene_a", rgb=rgb, K=np.asarray(ds.meta["K"]),
                                                  input_hw=None))
    return data, anchor


def _config(tmp_path, name, anchor, **train):
    path = finetune_config(tmp_path / f"{name}.yaml", **train)
    cfg = yaml.safe_load(path.read_text())
    cfg["estimator"].update(anchored=True, anchor=str(anchor))
    path.write_text(yaml.safe_dump(cfg))
    return path


def _train(tmp_path, data, anchor, name="anchored", **train):
    out = tmp_path / f"{name}.safetensors"
    assert adapt_cli(["adapt", str(_config(tmp_path, name, anchor, **train)), "--dataset", str(data),
                      "--out", str(out)]) == 0
    return out


def _estimator(anchor=None):
    return VggtOmegaEstimator(VggtOmegaConfig(preset="vggt_omega_tiny", allow_random_weights=True, device="cpu",
                                              anchored=anchor is not None, anchor=None if anchor is None
                                              else str(anchor)))


@pytest.mark.parametrize(("trainable", "augment"), [("head", True), ("model", True), ("attention", True),
                                                     ("attention", False)])
def test_the_anchored_estimator_reproduces_the_trainers_held_out_error(tmp_path, setup, trainable, augment):
    """The artifact records its anchor; an anchored estimator with it attached gives the trainer's held-out
    error on the held-out images (so training scored the composed reading the loop uses), with the head
    trained alone and with the aggregator (each image of a batch read once against the anchor)."""
    data, anchor = setup
    out = _train(tmp_path, data, anchor, epochs=2, trainable=trainable, augment={"enabled": augment},
                 **({} if trainable == "head" else {"lr_model": 1e-3}))
    if trainable == "attention":  # the aggregator trained, its patch embedding left as it was
        start = _estimator(anchor).model.state_dict()
        trained = read_head(out)
        assert any(not torch.equal(v, start[k]) for k, v in trained.items() if k.startswith("aggregator.frame"))
        for k, v in trained.items():
            if k.startswith("aggregator.patch_embed."):
                torch.testing.assert_close(v, start[k], atol=0, rtol=0, msg=k)
    meta = read_artifact_meta(out)
    assert meta["anchored"] == "scene_a" and meta["estimator"]["anchored"] is True
    ad = FinetuneAdapter(FinetuneConfig(path=str(out)))
    est = _estimator(anchor)
    ad.attach(est)
    assert held_out_t_error_mm(est, ad, data) == pytest.approx(meta["val"]["val_t_mm_mean"], abs=1e-3)
    with pytest.raises(ValueError, match="anchored"):  # a head trained on composed readings, a plain estimator
        FinetuneAdapter(FinetuneConfig(path=str(out))).attach(_estimator())


def test_anchored_token_cache_gives_the_uncached_result(tmp_path, setup):
    data, anchor = setup
    a = _train(tmp_path, data, anchor, name="cached", augment={"enabled": False}, cache_tokens=True, epochs=2)
    b = _train(tmp_path, data, anchor, name="uncached", augment={"enabled": False}, cache_tokens=False, epochs=2)
    ha, hb = read_head(a), read_head(b)
    for k in ha:
        torch.testing.assert_close(ha[k], hb[k], atol=1e-5, rtol=0, msg=k)
    plain = tmp_path / "plain.safetensors"
    cfg = finetune_config(tmp_path / "plain.yaml", augment={"enabled": False}, epochs=2)
    assert adapt_cli(["adapt", str(cfg), "--dataset", str(data), "--out", str(plain)]) == 0
    assert any(not torch.equal(ha[k], v) for k, v in read_head(plain).items())  # anchoring changed the training


def test_a_batch_reads_each_image_once_against_the_anchor():
    """dedupe: every reading of [C..., R...] maps to the sequence (A, that image); with augmentation each
    pair keeps its own sequences."""
    from types import SimpleNamespace

    from vgmvs_adapters.train import Trainer

    me = SimpleNamespace(anchor_index=9)
    ref, cur = np.array([0, 0, 0, 4]), np.array([3, 5, 3, 0])
    first, second, aug, rows = Trainer._against_anchor(me, ref, cur, None, dedupe=True)
    assert len(second) == 4 and set(first) == {9}  # images 0, 3, 4, 5
    np.testing.assert_array_equal(second[rows], np.concatenate([cur, ref]))
    params = np.random.default_rng(0).uniform(size=(4, 2, 5))
    first, second, aug, rows = Trainer._against_anchor(me, ref, cur, params, dedupe=True)
    np.testing.assert_array_equal(second[rows], np.concatenate([cur, ref]))
    assert len(second) == 8 and aug.shape == (8, 2, 5)
    np.testing.assert_array_equal(aug[:4, 1], params[:, 1])  # the current image's own parameters
    np.testing.assert_array_equal(aug[4:, 1], params[:, 0])  # the reference's
    np.testing.assert_array_equal(aug[:, 0], np.tile([1.0, 1.0, 1.0, 1.0, 0.0], (8, 1)))  # A: none
