"""Growing a trained small model into the deeper pair preset keeps its predictions and its weights."""

import pytest

torch = pytest.importorskip("torch")


def test_a_grown_model_predicts_what_its_source_did_and_keeps_its_layers(tmp_path):
    from vgmvs_pretrain.checkpoint import write_weights
    from vgmvs_pretrain.grow import grow
    from vgmvs_vggt import build_model, init_random_weights, load_checkpoint, preset

    torch.set_num_threads(1)
    source = init_random_weights(build_model(preset("vggt_omega_small")), seed=3)
    write_weights(source.state_dict(), tmp_path / "small.safetensors", "vggt_omega_small", 0)
    info = grow(str(tmp_path / "small.safetensors"), "vggt_omega_small_pair", tmp_path / "pair.safetensors")
    assert info["source_preset"] == "vggt_omega_small" and info["new"] > 0
    grown = load_checkpoint(tmp_path / "pair.safetensors").eval()
    assert grown.checkpoint_info["preset"] == "vggt_omega_small_pair"
    sd_src, sd_new = source.state_dict(), grown.state_dict()
    for old, new in ((0, 0), (1, 2), (2, 4)):  # the source's layers moved, unchanged
        for part in ("frame_blocks", "inter_frame_blocks"):
            key = f"aggregator.{part}.{old}.attn.qkv.weight"
            assert torch.equal(sd_src[key], sd_new[key.replace(f".{old}.", f".{new}.")])
    x = torch.rand(2, 2, 3, 64, 80, generator=torch.Generator().manual_seed(0))
    with torch.inference_mode():
        a = source.eval().predict_pose_enc(source.aggregate(x, pose_only=True))
        b = grown.predict_pose_enc(grown.aggregate(x, pose_only=True))
    assert (a - b).abs().max() < 1e-2 * a.abs().max()  # the new blocks start near the identity
    assert (a - b).abs().max() > 0  # but they are there


def test_growing_into_an_unknown_pair_of_presets_is_refused(tmp_path):
    from vgmvs_pretrain.checkpoint import write_weights
    from vgmvs_pretrain.grow import grow
    from vgmvs_vggt import build_model, init_random_weights, preset

    tiny = init_random_weights(build_model(preset("vggt_omega_tiny")), seed=0)
    write_weights(tiny.state_dict(), tmp_path / "tiny.safetensors", "vggt_omega_tiny", 0)
    with pytest.raises(ValueError, match="cannot grow vggt_omega_tiny into vggt_omega_small_pair"):
        grow(str(tmp_path / "tiny.safetensors"), "vggt_omega_small_pair", tmp_path / "out.safetensors")
