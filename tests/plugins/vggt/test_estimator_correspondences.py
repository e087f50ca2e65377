"""``estimator.reading: correspondences``: the correspondence head in checkpoints, anchors with depth, and the
estimator's metric reading (the head says where the anchor's patches are, PnP on the anchor's depth)."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("cv2")

from vgmvs_pretrain.checkpoint import write_weights  # noqa: E402
from vgmvs_vggt.anchor import Anchor, read_anchor, write_anchor  # noqa: E402
from vgmvs_vggt.anchor_record import anchor_depth  # noqa: E402
from vgmvs_vggt.checkpoint import CheckpointError, load_checkpoint  # noqa: E402
from vgmvs_vggt.correspondence import PREFIX, CorrespondenceHead  # noqa: E402
from vgmvs_vggt.estimator import VggtOmegaEstimator  # noqa: E402
from vgmvs_vggt.estimator_config import VggtOmegaConfig  # noqa: E402
from vgmvs_vggt.model import build_model, init_random_weights  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.config import ConfigError  # noqa: E402
from vgmvs.types import EstimationError, Frame  # noqa: E402

HW = (96, 128)  # 6 x 8 patches of 16 px
F = 100.0


def _image(seed: int, hw=HW) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 255, size=(hw[0] // 8, hw[1] // 8, 3)).astype(np.float64)
    img = np.kron(base, np.ones((8, 8, 1))) + rng.normal(0, 8, size=(*hw, 3))
    return np.clip(img, 0, 255).astype(np.uint8)


def _K(hw=HW) -> np.ndarray:
    return np.array([[F, 0, (hw[1] - 1) / 2], [0, F, (hw[0] - 1) / 2], [0, 0, 1.0]])


def _bumpy_depth(hw=HW) -> np.ndarray:
    v, u = np.mgrid[: hw[0], : hw[1]]
    return (0.3 + 0.03 * np.sin(u / 9.0) * np.cos(v / 7.0) + 0.0005 * u).astype(np.float32)


def _tiny_model(with_head: bool, seed: int = 1):
    model = init_random_weights(build_model("vggt_omega_tiny"), seed=seed)
    if with_head:
        head = init_random_weights(CorrespondenceHead(2 * model.config.embed_dim, patch=model.patch_size,
                                                      input_hw=HW), seed=seed + 10)
        with torch.no_grad():  # a sharp match and no offset: each patch reads where its twin is
            head.log_temp.fill_(math.log(1e-3))
            head.refine[-1].weight.zero_()
        model.correspondence_head = head
    return model


@pytest.fixture
def files(tmp_path):
    """(checkpoint with a head, checkpoint without, anchor JSON with depth, anchor JSON without depth)."""
    with_head = tmp_path / "with_head.safetensors"
    without = tmp_path / "without.safetensors"
    write_weights(_tiny_model(True).state_dict(), with_head, "vggt_omega_tiny", 0)
    write_weights(_tiny_model(False).state_dict(), without, "vggt_omega_tiny", 0)
    rgb = _image(100)
    depth = _bumpy_depth()
    tool = np.zeros(HW, bool)
    tool[-16:, 40:88] = True  # the fingers at the bottom of the image
    anchor = write_anchor(tmp_path / "anchors", Anchor(name="scene", rgb=rgb, K=_K(), input_hw=HW,
                                                       depth=depth, tool_mask=tool))
    flat = write_anchor(tmp_path / "flat", Anchor(name="scene", rgb=rgb, K=_K(), input_hw=HW))
    return with_head, without, anchor, flat


def _estimator(checkpoint, anchor, **kw) -> VggtOmegaEstimator:
    cfg = dict(checkpoint=str(checkpoint), anchored=True, anchor=str(anchor), reading="correspondences")
    return VggtOmegaEstimator(VggtOmegaConfig(**{**cfg, **kw}))


def _frame(rgb: np.ndarray) -> Frame:
    return Frame(rgb=rgb, K=_K(), timestamp=0.0)


# ------------------------------------------------------------------------------------------- checkpoints


def test_a_checkpoint_with_a_correspondence_head_loads_it(files):
    with_head, _, _, _ = files
    src = _tiny_model(True)
    model = load_checkpoint(with_head)
    head = model.correspondence_head
    assert isinstance(head, CorrespondenceHead) and model.checkpoint_info["correspondence_head"] is True
    assert model.checkpoint_info["preset"] == "vggt_omega_tiny"
    for k, v in src.correspondence_head.state_dict().items():
        torch.testing.assert_close(head.state_dict()[k], v, rtol=0, atol=0)
    # the model's own state dict carries the head's keys again (so write_weights saves it), the rest unchanged
    sd = model.state_dict()
    assert {k for k in sd if k.startswith(PREFIX)} == {PREFIX + k for k in head.state_dict()}
    assert set(sd) == set(src.state_dict())
    torch.testing.assert_close(sd["aggregator.camera_token"], src.state_dict()["aggregator.camera_token"])


def test_a_checkpoint_without_one_has_none(files):
    _, without, _, _ = files
    model = load_checkpoint(without)
    assert model.correspondence_head is None and model.checkpoint_info["correspondence_head"] is False
    assert not any(k.startswith(PREFIX) for k in model.state_dict())
    assert build_model("vggt_omega_tiny").correspondence_head is None
    assert build_model("vggt_tiny").correspondence_head is None


def test_a_mis_shaped_head_is_refused_by_name(tmp_path):
    sd = _tiny_model(True).state_dict()
    sd[PREFIX + "refine.4.bias"] = torch.zeros(3)
    path = tmp_path / "bad.safetensors"
    write_weights(sd, path, "vggt_omega_tiny", 0)
    with pytest.raises(CheckpointError, match=r"correspondence head.*\n.*\n.*\n.*refine\.4\.bias expected \[2\]"):
        load_checkpoint(path)


# ------------------------------------------------------------------------------------------- anchors


def test_an_anchor_with_depth_and_tool_mask_round_trips(files):
    _, _, path, flat = files
    doc = path.read_text()
    assert '"depth": "scene.depth.npy"' in doc and '"tool_mask": "scene.tool.png"' in doc
    anchor = read_anchor(path)
    np.testing.assert_array_equal(anchor.depth, _bumpy_depth())
    assert anchor.depth.dtype == np.float32
    assert anchor.tool_mask.dtype == bool and anchor.tool_mask.sum() == 16 * 48 and anchor.tool_mask[-1, 50]
    assert "depth" not in anchor.meta and "tool_mask" not in anchor.meta
    np.testing.assert_array_equal(anchor.frame().depth, anchor.depth)
    old = read_anchor(flat)  # an anchor without depth still loads
    assert old.depth is None and old.tool_mask is None and "depth" not in flat.read_text()


def test_a_named_but_missing_depth_file_is_a_one_line_error(files):
    _, _, path, _ = files
    (path.parent / "scene.depth.npy").unlink()
    with pytest.raises(ConfigError, match="depth.*missing") as exc:
        read_anchor(path)
    assert "\n" not in str(exc.value)


def test_the_recorded_depth_has_no_surface_at_the_far_plane():
    d = np.array([[0.2, 5.0, np.nan], [-1.0, 4.99, 0.3]])
    np.testing.assert_array_equal(anchor_depth(d, far=5.0), np.array([[0.2, 0, 0], [0, 0, 0.3]], np.float32))
    assert anchor_depth(None, 5.0) is None


# ------------------------------------------------------------------------------------------- the estimator


def test_the_cached_anchor_gives_the_uncached_pairs_tokens():
    """The estimator caches the anchor's per-frame work (encode_reference) in this mode too: the full last
    layer must equal the uncached pair's."""
    model = _tiny_model(True)
    a = torch.from_numpy(_image(1)).permute(2, 0, 1)[None].float() / 255
    c = torch.from_numpy(_image(2)).permute(2, 0, 1)[None].float() / 255
    with torch.inference_mode():
        cached = model.aggregate(c[:, None], reference_tokens=model.encode_reference(a), pose_only=False)[-1]
        pair = model.aggregate(torch.stack([a[0], c[0]])[None], pose_only=False)[-1]
    assert cached.shape == pair.shape == (1, 2, model.aggregator.patch_token_start + 48, 128)
    torch.testing.assert_close(cached, pair, rtol=0, atol=1e-6)


def test_the_reading_is_metric_and_the_reference_reads_as_the_identity(files):
    """The real pipeline (tokens -> head -> PnP on the anchor's depth): at the anchor itself every patch is read
    at its own centre, so T_A_A is the identity; a reference R is a noisy anchor, and C = R composes to the
    identity exactly. The uncached pair path reads the same."""
    with_head, _, path, _ = files
    est = _estimator(with_head, path)
    A = est.anchor.rgb
    rng = np.random.default_rng(5)
    R = np.clip(A + rng.normal(0, 3, A.shape), 0, 255).astype(np.uint8)
    est.set_reference(_frame(R))
    ref = est.reference_reading
    assert ref.metric is True
    n = ref.info["points"]
    assert n == 48 - 3  # 48 patches, the 3 bottom-row ones under the tool mask left out
    assert ref.info["inliers"] == n and ref.info["ms"] > 0
    np.testing.assert_allclose(ref.T_c_c0, np.eye(4), atol=1e-6)  # every patch matched to its twin
    got = est.estimate(_frame(R))
    assert got.metric is True and got.info["anchored"] is True
    np.testing.assert_allclose(got.T_c_c0, np.eye(4), atol=1e-9, rtol=0)
    pair = est.estimate_pair(R, R)
    assert pair.metric is True
    np.testing.assert_allclose(pair.T_c_c0, np.eye(4), atol=1e-6, rtol=0)
    at_anchor = est.estimate_pair(A, A)  # (A, A) read uncached: identity to PnP's precision
    np.testing.assert_allclose(at_anchor.T_c_c0, np.eye(4), atol=1e-6)


class _ProjectingHead(torch.nn.Module):
    """A stand-in head that 'reads' the anchor points where a queued pose T_c_a puts them (one per call)."""

    def __init__(self, points, poses: list[np.ndarray]) -> None:
        super().__init__()
        self.points, self.poses, self.calls, self.seen = points, list(poses), 0, []

    def forward(self, anchor_tokens, current_tokens):
        from vgmvs_vggt.correspondence import correspondence_labels

        self.seen.append((anchor_tokens.clone(), current_tokens.clone()))
        uv, _ = correspondence_labels(self.points, self.poses[self.calls][None])
        self.calls += 1
        return torch.from_numpy(uv), None


def test_the_estimate_is_the_pnp_pose_of_the_current_view_composed_with_the_references(files):
    """T_C_R = T_C_A inv(T_R_A) with both readings from PnP on the anchor's points (metric, to PnP's precision)."""
    with_head, _, path, _ = files
    est = _estimator(with_head, path)
    T_R_A = se3.make(se3.rotvec_to_matrix(np.array([0.01, -0.02, 0.015])), np.array([0.004, -0.003, 0.01]))
    T_C_A = se3.make(se3.rotvec_to_matrix(np.array([-0.02, 0.01, 0.0])), np.array([-0.006, 0.002, -0.008]))
    est.model.correspondence_head = _ProjectingHead(est._points, [T_R_A, T_C_A])
    est.set_reference(_frame(_image(7)))
    got = est.estimate(_frame(_image(8)))
    head = est.model.correspondence_head
    assert head.calls == 2  # R read once, C once
    # the head got the last layer's patch tokens of (anchor, C), as the uncached pair has them
    x = [torch.from_numpy(im).permute(2, 0, 1).float() / 255 for im in (est.anchor.rgb, _image(8))]
    with torch.inference_mode():
        tok = est.model.aggregate(torch.stack(x)[None], pose_only=False)[-1]
    P = est.model.aggregator.patch_token_start
    assert head.seen[1][0].shape == (1, 48, 128)
    torch.testing.assert_close(head.seen[1][0], tok[:, 0, P:], rtol=0, atol=1e-5)
    torch.testing.assert_close(head.seen[1][1], tok[:, 1, P:], rtol=0, atol=1e-5)
    assert got.metric is True
    np.testing.assert_allclose(got.T_c_c0, T_C_A @ se3.inv(T_R_A), atol=1e-7)
    np.testing.assert_allclose(est.reference_reading.T_c_c0, T_R_A, atol=1e-7)
    assert got.info["inliers"] == got.info["points"] > 6


def test_a_reading_pnp_cannot_make_is_an_estimation_failure(files):
    with_head, _, path, _ = files
    est = _estimator(with_head, path)
    far_away = se3.make(np.eye(3), np.array([5.0, 0.0, 0.0]))  # every point leaves the image
    est.model.correspondence_head = _ProjectingHead(est._points, [np.eye(4), far_away])
    est.set_reference(_frame(_image(7)))
    with pytest.raises(EstimationError, match="anchor points are read inside the image") as exc:
        est.estimate(_frame(_image(8)))
    assert exc.value.reason == "estimator_failed"


@pytest.mark.parametrize("which, match", [
    ("no head", "needs a model trained with a correspondence head"),
    ("no depth", "needs an anchor with depth"),
    ("not anchored", "set anchored: true"),
    ("symmetric", "does not support symmetric"),
])
def test_what_the_reading_needs_is_refused_in_one_line(files, which, match):
    with_head, without, path, flat = files
    kw = {"no head": dict(checkpoint=without, anchor=path), "no depth": dict(checkpoint=with_head, anchor=flat),
          "not anchored": dict(checkpoint=with_head, anchor=path, anchored=False),
          "symmetric": dict(checkpoint=with_head, anchor=path, symmetric=True)}[which]
    with pytest.raises(ConfigError, match=match) as exc:
        _estimator(kw.pop("checkpoint"), kw.pop("anchor"), **kw)
    assert "\n" not in str(exc.value)


def test_the_camera_head_reading_is_unchanged_by_a_correspondence_head(files):
    """The same checkpoint read with the camera head: what it was without the head's keys (not metric)."""
    with_head, without, path, _ = files
    a = _estimator(with_head, path, reading="camera_head")
    b = _estimator(without, path, reading="camera_head")
    R, C = _frame(_image(3)), _frame(_image(4))
    a.set_reference(R)
    b.set_reference(R)
    ea, eb = a.estimate(C), b.estimate(C)
    assert ea.metric is False
    np.testing.assert_allclose(ea.T_c_c0, eb.T_c_c0, atol=1e-9)
