"""The model reproduces upstream outputs on the tiny golden fixtures and matches the official manifests."""

from __future__ import annotations

import json

import pytest

torch = pytest.importorskip("torch")
from safetensors.torch import load_file  # noqa: E402
from vgmvs_vggt.checkpoint import load_state_dict_checked  # noqa: E402
from vgmvs_vggt.config import config_from_fixture, preset  # noqa: E402
from vgmvs_vggt.model import build_model  # noqa: E402


def _load(data_dir, name, enable_depth):
    d = data_dir / name
    cfg = config_from_fixture(json.loads((d / "config.json").read_text()))
    model = build_model(cfg, enable_depth=enable_depth)
    sd = {k: v.float() for k, v in load_file(d / "model.safetensors").items()}
    dropped = load_state_dict_checked(model, sd)
    assert bool(dropped) == (not enable_depth and name == "vggt_omega_tiny")
    io = {k: v.float() for k, v in load_file(d / "io.safetensors").items()}
    return model, io


def _close(a, b, atol=1e-5, rtol=0.0):
    torch.testing.assert_close(a, b, atol=atol, rtol=rtol)


def test_omega_tiny_reproduces_every_output(data_dir):
    """VGGT-Ω fixture: patch embed, cached layers, camera+register tokens, pose_enc, depth and depth_conf."""
    model, io = _load(data_dir, "vggt_omega_tiny", enable_depth=True)
    with torch.inference_mode():
        out = model(io["images"])
        agg = model.aggregator
        x = (io["images"][0] - agg._resnet_mean[0]) / agg._resnet_std[0]
        _close(agg.patch_embed(x), io["debug_patch_embed_tokens"])
    _close(out["aggregated_tokens"][0], io["agg_layer_0"])
    _close(out["aggregated_tokens"][1], io["agg_layer_1"])
    _close(out["camera_and_register_tokens"], io["camera_and_register_tokens"])
    _close(out["pose_enc"], io["pose_enc"])
    _close(out["depth"], io["depth"], rtol=1e-5)
    _close(out["depth_conf"], io["depth_conf"], rtol=1e-5)


def test_vggt_tiny_reproduces_every_output(data_dir):
    """VGGT fixture: DINOv2 patch embed (interpolated pos-embed), every layer, every camera-head iteration."""
    model, io = _load(data_dir, "vggt_tiny", enable_depth=False)
    with torch.inference_mode():
        out = model(io["images"])
        agg = model.aggregator
        x = (io["images"][0] - agg._resnet_mean[0]) / agg._resnet_std[0]
        _close(agg.patch_embed(x), io["debug_patch_embed_tokens"])
    for i in range(2):
        _close(out["aggregated_tokens"][i], io[f"agg_layer_{i}"])
    for i in range(4):
        _close(out["pose_enc_list"][i], io[f"pose_enc_iter_{i}"])
    _close(out["pose_enc"], io["pose_enc"])


def test_pose_only_path_matches_full_forward(data_dir):
    """aggregate(pose_only=True) + predict_pose_enc gives the golden pose_enc (skipping patch-token work)."""
    for name in ("vggt_omega_tiny", "vggt_tiny"):
        model, io = _load(data_dir, name, enable_depth=False)
        with torch.inference_mode():
            tokens = model.aggregate(io["images"], pose_only=True)
            assert all(t is None for t in tokens[:-1])
            _close(model.predict_pose_enc(tokens), io["pose_enc"])


@pytest.mark.parametrize(("preset_name", "manifest"), [("vggt_omega_1b", "vggt_omega_1b_512"), ("vggt_1b", "vggt_1b")])
def test_official_presets_match_manifest(data_dir, preset_name, manifest):
    """Built on the meta device, the 1B presets have exactly the upstream keys (in order), shapes, buffer kinds
    and parameter count."""
    entries = json.loads((data_dir / "manifests" / f"{manifest}.json").read_text())
    model = build_model(preset_name, enable_depth=True, device="meta")
    sd = model.state_dict()
    expected = {e["key"]: tuple(e["shape"]) for e in entries}
    got = {k: tuple(v.shape) for k, v in sd.items()}
    assert sorted(set(expected) - set(got)) == []
    assert sorted(set(got) - set(expected)) == []
    assert {k: s for k, s in got.items() if expected[k] != s} == {}
    assert list(got) == list(expected)  # even the state_dict() order is upstream's
    buffers = {k for k, _ in model.named_buffers() if k in sd}
    assert buffers == {e["key"] for e in entries if e["persistent_buffer"]}
    counts = json.loads((data_dir / "manifests" / "param_counts.json").read_text())[manifest]
    assert sum(p.numel() for p in model.parameters()) == counts["total_parameters"]


def test_preset_names_are_listed():
    """An unknown preset names the available ones."""
    with pytest.raises(KeyError, match="vggt_omega_small"):
        preset("vggt_omega_2b")
