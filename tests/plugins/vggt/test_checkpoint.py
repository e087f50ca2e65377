"""Checkpoint reading, variant/preset detection, readable mismatch errors, camera-head checkpoints."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")
from safetensors.torch import load_file, save_file  # noqa: E402
from vgmvs_vggt.checkpoint import (  # noqa: E402
    CheckpointError,
    detect_preset,
    detect_variant,
    load_camera_head,
    load_checkpoint,
    save_camera_head,
)
from vgmvs_vggt.model import build_model, init_random_weights  # noqa: E402


@pytest.fixture(scope="module")
def omega_sd(data_dir):
    return load_file(data_dir / "vggt_omega_tiny" / "model.safetensors")


def test_detects_variant_and_preset(data_dir, omega_sd):
    """Both fixtures are recognised as their variant and tiny preset (dense keys ignored for the pose model)."""
    assert detect_variant(omega_sd) == "vggt_omega"
    assert detect_preset(omega_sd) == "vggt_omega_tiny"
    assert detect_preset(omega_sd, enable_depth=True) == "vggt_omega_tiny"
    sd = load_file(data_dir / "vggt_tiny" / "model.safetensors")
    assert (detect_variant(sd), detect_preset(sd)) == ("vggt", "vggt_tiny")


@pytest.mark.parametrize("fmt", ["safetensors", "pt_plain", "pt_wrapped"])
def test_loads_every_format(tmp_path, omega_sd, fmt):
    """.safetensors, a .pt state dict and a .pth {"model": sd} all load strictly to the same weights."""
    if fmt == "safetensors":
        path = tmp_path / "m.safetensors"
        save_file(omega_sd, str(path))
    elif fmt == "pt_plain":
        path = tmp_path / "m.pt"
        torch.save(omega_sd, path)
    else:
        path = tmp_path / "m.pth"
        torch.save({"model": omega_sd, "epoch": 3}, path)
    model = load_checkpoint(path, enable_depth=True)
    assert model.checkpoint_info["preset"] == "vggt_omega_tiny"
    key = "aggregator.frame_blocks.0.attn.qkv.weight"
    torch.testing.assert_close(model.state_dict()[key], omega_sd[key].float())
    pose_model = load_checkpoint(path)
    assert not hasattr(pose_model, "dense_head") and pose_model.checkpoint_info["dropped_keys"] > 0


def test_mismatch_names_renamed_and_misshaped_keys(tmp_path, omega_sd):
    """One renamed key and one wrong shape: the error names both (and the resulting missing key)."""
    sd = dict(omega_sd)
    sd["aggregator.frame_blocks.0.attn.qkv.weightx"] = sd.pop("aggregator.frame_blocks.0.attn.qkv.weight")
    sd["camera_head.trunk_norm.weight"] = torch.zeros(7)
    path = tmp_path / "bad.safetensors"
    save_file(sd, str(path))
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(path, preset_name="vggt_omega_tiny")
    msg = str(err.value)
    assert "missing keys (1): aggregator.frame_blocks.0.attn.qkv.weight" in msg
    assert "unexpected keys (1): aggregator.frame_blocks.0.attn.qkv.weightx" in msg
    assert "camera_head.trunk_norm.weight expected [128] got [7]" in msg
    with pytest.raises(CheckpointError, match="closest: 'vggt_omega_tiny'"):
        load_checkpoint(path)


def test_missing_file_says_what_to_do(tmp_path):
    with pytest.raises(FileNotFoundError, match="point estimator.checkpoint at a local file"):
        load_checkpoint(tmp_path / "nope.safetensors")


def test_camera_head_round_trip(tmp_path):
    """save_camera_head / load_camera_head restore the head exactly and return the extra dict."""
    src = init_random_weights(build_model("vggt_omega_tiny"), seed=1)
    dst = init_random_weights(build_model("vggt_omega_tiny"), seed=2)
    extra = {"T_e_c": [[1.0, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "epochs": 2}
    path = save_camera_head(src, tmp_path / "head.safetensors", extra)
    assert load_camera_head(dst, path) == extra
    for k, v in src.camera_head.state_dict().items():
        torch.testing.assert_close(dst.camera_head.state_dict()[k], v)
    with pytest.raises(CheckpointError, match="vggt_omega model"):
        load_camera_head(build_model("vggt_tiny"), path)
