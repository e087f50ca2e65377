"""The ART-VS DINOv2 backbone loads official-layout state dicts strictly (ViT-S/14, ViT-B/14) and describes images."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from vgmvs_ibvs.config import ArtVsConfig, Dinov2Config  # noqa: E402
from vgmvs_ibvs.descriptors import Dinov2Dense  # noqa: E402
from vgmvs_ibvs.dinov2_backbone import ARCHS, build_dinov2, load_dinov2, official_key_shapes  # noqa: E402

TINY = {"embed_dim": 24, "depth": 2, "num_heads": 2}


def _random_state_dict(shapes, device="cpu", seed=0):
    g = torch.Generator().manual_seed(seed)
    if device == "meta":
        return {k: torch.empty(s, device="meta") for k, s in shapes.items()}
    return {k: torch.randn(s, generator=g) * 0.02 for k, s in shapes.items()}


def test_official_key_list_matches_release_layout():
    """The list has the release's names and counts: 5 stem keys, 14 per block, 2 final-norm keys."""
    for arch, spec in ARCHS.items():
        keys = official_key_shapes(arch)
        assert len(keys) == 5 + 14 * spec["depth"] + 2
        C = spec["embed_dim"]
        assert keys["pos_embed"] == (1, 1370, C) and keys["mask_token"] == (1, C)
        assert keys["blocks.11.attn.qkv.weight"] == (3 * C, C) and keys["blocks.11.ls2.gamma"] == (C,)
        assert not any("register" in k for k in keys)
    n_params = {a: sum(int(np.prod(s)) for s in official_key_shapes(a).values()) for a in ARCHS}
    assert 21e6 < n_params["vits14"] < 23e6  # DINOv2 paper: ViT-S/14 21 M, ViT-B/14 86 M
    assert 86e6 < n_params["vitb14"] < 87.5e6


def test_vitb14_loads_official_keys_strict_on_meta():
    """ViT-B/14: a meta state dict with the official keys and shapes loads with strict=True."""
    with torch.device("meta"):
        model = build_dinov2("vitb14")
    result = model.load_state_dict(_random_state_dict(official_key_shapes("vitb14"), "meta"), strict=True,
                                   assign=True)
    assert not result.missing_keys and not result.unexpected_keys
    assert {k: tuple(v.shape) for k, v in model.state_dict().items()} == official_key_shapes("vitb14")


def test_vits14_loads_random_official_state_dict_and_runs():
    """ViT-S/14 with random values under the official keys: strict load, values copied, (1, 64, 384) at 112 px."""
    sd = _random_state_dict(official_key_shapes("vits14"))
    with torch.device("meta"):  # skip the random init; assign=True takes the given tensors
        model = build_dinov2("vits14")
    model.load_state_dict(sd, strict=True, assign=True)
    assert torch.equal(model.state_dict()["blocks.7.mlp.fc1.weight"], sd["blocks.7.mlp.fc1.weight"])
    with torch.inference_mode():
        out = model.eval()(torch.randn(1, 3, 112, 112))
    assert out.shape == (1, 64, 384) and torch.isfinite(out).all()


def test_strict_load_refuses_wrong_keys():
    """A missing key or a register-token checkpoint (the -reg release) fails strict loading, naming the key."""
    shapes = official_key_shapes(TINY)
    sd = _random_state_dict(shapes)
    model = build_dinov2(TINY)
    bad = dict(sd)
    del bad["blocks.1.ls2.gamma"]
    with pytest.raises(RuntimeError, match="blocks.1.ls2.gamma"):
        model.load_state_dict(bad, strict=True)
    reg = dict(sd, register_tokens=torch.zeros(1, 4, TINY["embed_dim"]))
    with pytest.raises(RuntimeError, match="register_tokens"):
        model.load_state_dict(reg, strict=True)


@pytest.mark.parametrize("suffix", [".pth", ".safetensors"])
def test_checkpoint_file_loads_and_dense_descriptors_are_unit_norm(tmp_path, suffix):
    """A local file (torch.save or safetensors) loads strictly; the backend gives (B, h/14, w/14, C) unit vectors."""
    sd = _random_state_dict(official_key_shapes(TINY), seed=3)
    path = tmp_path / f"dinov2_tiny{suffix}"
    if suffix == ".pth":
        torch.save(sd, path)
    else:
        from safetensors.torch import save_file

        save_file(sd, str(path))
    model = load_dinov2(path, TINY)
    assert torch.equal(model.state_dict()["norm.weight"], sd["norm.weight"])
    backend = Dinov2Dense(Dinov2Config(checkpoint=str(path)), model=model)
    rgb = np.random.default_rng(0).integers(0, 256, (2, 56, 84, 3), dtype=np.uint8)
    d = backend.describe(rgb)
    assert d.shape == (2, 4, 6, TINY["embed_dim"])
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-5)
    assert backend.label == "dinov2_vits14"


def test_missing_checkpoint_is_a_clear_error(tmp_path):
    """A config pointing at no file fails with the path and the fix."""
    with pytest.raises(FileNotFoundError, match="point estimator.descriptor.checkpoint"):
        load_dinov2(tmp_path / "nope.pth")
    with pytest.raises(ValueError):
        ArtVsConfig(descriptor={"type": "dinov2"})  # checkpoint is required
