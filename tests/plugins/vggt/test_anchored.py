"""Anchored readings (``estimator.anchored``): T_C_R = T_C_A inv(T_R_A), the anchor's file, its errors."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from vgmvs_adapters.finetune import FinetuneAdapter  # noqa: E402
from vgmvs_adapters.sim3 import Sim3Adapter  # noqa: E402
from vgmvs_vggt.anchor import Anchor, compose, load_anchor, read_anchor, write_anchor  # noqa: E402
from vgmvs_vggt.estimator import VggtOmegaEstimator  # noqa: E402
from vgmvs_vggt.estimator_config import VggtOmegaConfig  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.config import ConfigError  # noqa: E402
from vgmvs.types import Frame, RelativePose  # noqa: E402


def _frame(seed: int, hw=(48, 64), f=50.0) -> Frame:
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 255, size=(-(-hw[0] // 8), -(-hw[1] // 8), 3)).astype(np.float64)
    img = np.kron(base, np.ones((8, 8, 1)))[: hw[0], : hw[1]] + rng.normal(0, 8, size=(*hw, 3))
    K = np.array([[f, 0, hw[1] / 2], [0, f, hw[0] / 2], [0, 0, 1]])
    return Frame(rgb=np.clip(img, 0, 255).astype(np.uint8), K=K, timestamp=0.0)


def _random_pose(rng) -> np.ndarray:
    return se3.make(se3.rotvec_to_matrix(rng.normal(scale=0.3, size=3)), rng.normal(scale=0.1, size=3))


@pytest.fixture
def anchor_file(tmp_path):
    A = _frame(100)
    return write_anchor(tmp_path / "anchors", Anchor(name="scene", rgb=A.rgb, K=A.K, input_hw=(48, 64),
                                                     meta={"scene": "test"})), A


def _estimators(data_dir, anchor_path, **kw):
    ckpt = str(data_dir / "vggt_omega_tiny" / "model.safetensors")
    plain = VggtOmegaEstimator(VggtOmegaConfig(checkpoint=ckpt, **kw))
    anchored = VggtOmegaEstimator(VggtOmegaConfig(checkpoint=ckpt, anchored=True, anchor=str(anchor_path), **kw))
    return plain, anchored


@pytest.mark.parametrize("fused", [True, False])
def test_anchored_reading_is_the_composition_of_two_plain_readings(data_dir, anchor_file, fused):
    """Anchored estimate(C) = plain(A -> C) inv(plain(A -> R)) to float rounding, through the fused step and
    the modules; C = R reads as the identity exactly; the uncached pair path composes the same way."""
    path, A = anchor_file
    plain, anchored = _estimators(data_dir, path, fused_step=fused)
    R, C = _frame(1), _frame(2)
    plain.set_reference(A)
    T_C_A, T_R_A = plain.estimate(C).T_c_c0, plain.estimate(R).T_c_c0
    anchored.set_reference(R)
    got = anchored.estimate(C)
    assert got.info["anchored"] is True and got.metric is False
    np.testing.assert_allclose(got.T_c_c0, T_C_A @ se3.inv(T_R_A), atol=1e-9, rtol=0)
    assert not np.allclose(got.T_c_c0, T_C_A, atol=1e-3)  # the composition did something
    np.testing.assert_allclose(anchored.estimate(R).T_c_c0, np.eye(4), atol=1e-9)
    np.testing.assert_allclose(anchored.estimate_pair(R.rgb, C.rgb).T_c_c0, got.T_c_c0, atol=1e-5)


def test_anchored_equals_plain_when_the_reference_is_the_anchor(data_dir, anchor_file):
    """With R = A the anchored reading is the plain one, up to the model's reading of A against itself."""
    path, A = anchor_file
    plain, anchored = _estimators(data_dir, path)
    plain.set_reference(A)
    anchored.set_reference(A)
    T_A_A = plain.estimate(A).T_c_c0
    for seed in (3, 4):
        C = _frame(seed)
        np.testing.assert_allclose(anchored.estimate(C).T_c_c0, plain.estimate(C).T_c_c0 @ se3.inv(T_A_A),
                                   atol=1e-9)


def test_anchored_symmetric_inference_composes_the_two_symmetric_readings(data_dir, anchor_file):
    path, A = anchor_file
    plain, anchored = _estimators(data_dir, path, symmetric=True)
    R, C = _frame(5), _frame(6)
    plain.set_reference(A)
    anchored.set_reference(R)
    got = anchored.estimate(C)
    np.testing.assert_allclose(got.T_c_c0, plain.estimate(C).T_c_c0 @ se3.inv(plain.estimate(R).T_c_c0), atol=1e-6)
    assert 0.0 <= got.info["confidence"] <= 1.0 and "sym_dt" in got.info


def test_a_new_camera_head_reads_the_reference_again(data_dir, anchor_file):
    """After a head swap (the finetune adapter's attach), R's cached reading is redone with the new head."""
    from vgmvs_vggt.model import build_model, init_random_weights

    path, A = anchor_file
    plain, anchored = _estimators(data_dir, path)
    R, C = _frame(7), _frame(8)
    anchored.set_reference(R)
    before = anchored.estimate(C).T_c_c0
    head = init_random_weights(build_model(anchored.model.config), seed=3).camera_head  # same class, new weights
    anchored.set_camera_head(head)
    plain.set_camera_head(head)
    plain.set_reference(A)
    after = anchored.estimate(C).T_c_c0
    assert not np.allclose(before, after, atol=1e-4)
    np.testing.assert_allclose(after, plain.estimate(C).T_c_c0 @ se3.inv(plain.estimate(R).T_c_c0), atol=1e-9)


@pytest.mark.parametrize("adapter", [
    Sim3Adapter(s=0.37, R=se3.rotvec_to_matrix(np.array([0.02, -0.01, 0.03]))),
    "finetune",
])
def test_the_shipped_adapters_commute_with_the_composition(adapter):
    """sim3 and finetune are homomorphisms of SE(3): adapting the composed pose (what the loop does) equals
    composing the adapted readings."""
    if adapter == "finetune":
        adapter = FinetuneAdapter()
        adapter.meta, adapter._attached = {"translation_scale": 1.7}, True
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = RelativePose(T_c_c0=_random_pose(rng), metric=False)
        b = RelativePose(T_c_c0=_random_pose(rng), metric=False)
        composed_then_adapted = adapter.apply(compose(a, b)).T_c_c0
        adapted_then_composed = compose(adapter.apply(a), adapter.apply(b)).T_c_c0
        np.testing.assert_allclose(composed_then_adapted, adapted_then_composed, atol=1e-12)


def test_anchor_file_round_trip(anchor_file):
    path, A = anchor_file
    anchor = read_anchor(path)
    assert anchor.name == "scene" and anchor.input_hw == (48, 64) and anchor.meta["scene"] == "test"
    np.testing.assert_array_equal(anchor.rgb, A.rgb)  # lossless
    np.testing.assert_allclose(anchor.K, A.K)


def test_a_checkpoint_without_an_anchor_refuses_anchored_mode(data_dir):
    ckpt = str(data_dir / "vggt_omega_tiny" / "model.safetensors")
    with pytest.raises(ConfigError, match="ships no anchor") as err:
        VggtOmegaEstimator(VggtOmegaConfig(checkpoint=ckpt, anchored=True))
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="without a checkpoint"):
        load_anchor(None, None)


def test_anchor_names_are_checked(tmp_path):
    ckpt = tmp_path / "model.safetensors"
    for name in ("a", "b"):
        write_anchor(tmp_path / "anchors", Anchor(name=name, rgb=_frame(0).rgb, K=_frame(0).K, input_hw=None))
    with pytest.raises(ConfigError, match="several anchors"):
        load_anchor(ckpt, None)
    with pytest.raises(ConfigError, match="no anchor 'c'"):
        load_anchor(ckpt, "c")
    assert load_anchor(ckpt, "b").name == "b"


def test_a_reference_from_another_camera_is_refused(data_dir, anchor_file):
    path, _ = anchor_file
    _, anchored = _estimators(data_dir, path)
    with pytest.raises(ValueError, match="focal length"):
        anchored.set_reference(_frame(1, f=60.0))
    with pytest.raises(ValueError, match="aspect"):
        anchored.set_reference(_frame(1, hw=(48, 48)))


def test_an_anchor_read_at_another_input_size_is_refused(data_dir, tmp_path):
    A = _frame(0)
    path = write_anchor(tmp_path, Anchor(name="x", rgb=A.rgb, K=A.K, input_hw=(128, 160)))
    with pytest.raises(ValueError, match="read at 128x160"):
        VggtOmegaEstimator(VggtOmegaConfig(checkpoint=str(data_dir / "vggt_omega_tiny" / "model.safetensors"),
                                           anchored=True, anchor=str(path)))


def test_the_aggregator_from_patch_tokens_equals_it_from_images(data_dir):
    """forward_from_patches (a fine-tune with the patch embedding frozen) is forward on the images."""
    est = VggtOmegaEstimator(VggtOmegaConfig(checkpoint=str(data_dir / "vggt_omega_tiny" / "model.safetensors")))
    agg = est.model.aggregator
    x = torch.stack([est.preprocess(_frame(s).rgb)[0] for s in (0, 1, 2, 3)]).view(2, 2, 3, 48, 64)
    with torch.no_grad():
        want = agg(x, pose_only=True)[-1]
        patches = agg._embed(x)
        got = agg.forward_from_patches(patches.view(2, 2, *patches.shape[1:]), (48, 64), pose_only=True)[-1]
    torch.testing.assert_close(got, want, atol=1e-6, rtol=0)
