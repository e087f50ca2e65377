"""Grow a trained model into a deeper preset: its layers keep their weights, the new ones start near identity.

``vggt_omega_small`` → ``vggt_omega_small_pair``: aggregator layers 0, 1, 2 of the source become layers 0, 2, 4;
layers 1 and 3 (global inter-frame blocks, and their frame blocks) are new. Every new block is a pre-norm
residual block whose branches are scaled by LayerScale, so with its gammas at ``NEW_GAMMA`` it passes its input
through almost unchanged: the grown model predicts what the source predicted, and training decides what the new
cross-frame attention adds. Every other key (patch embedding, tokens, camera and dense heads) is copied.
"""

from __future__ import annotations

import re
from pathlib import Path

NEW_GAMMA = 1e-4  # LayerScale of the new blocks: near the identity, yet every weight gets a gradient
LAYER_MAPS = {("vggt_omega_small", "vggt_omega_small_pair"): {0: 0, 1: 2, 2: 4}}
_LAYER_KEY = re.compile(r"^(aggregator\.(?:frame_blocks|inter_frame_blocks))\.(\d+)\.(.*)$")


def grow_state_dict(source: dict, target_model, layer_map: dict[int, int]) -> tuple[dict, list[str]]:
    """The target model's state dict with the source's tensors moved to their new layer indices; returns it and
    the target keys that kept their fresh initialisation (the new layers)."""
    import torch

    state = {k: v.clone() for k, v in target_model.state_dict().items()}
    filled = set()
    for key, value in source.items():
        m = _LAYER_KEY.match(key)
        new_key = f"{m[1]}.{layer_map[int(m[2])]}.{m[3]}" if m else key
        if new_key not in state:
            if key.startswith("dense_head."):
                continue  # a pose-only target keeps no dense head
            raise KeyError(f"{key}: no key {new_key} in the grown model")
        if state[new_key].shape != value.shape:
            raise ValueError(f"{key}: shape {tuple(value.shape)} differs from {new_key}'s "
                             f"{tuple(state[new_key].shape)}")
        state[new_key] = value.clone()
        filled.add(new_key)
    fresh = sorted(set(state) - filled)
    for key in fresh:
        if key.endswith(".gamma"):
            state[key] = torch.full_like(state[key], NEW_GAMMA)
    return state, fresh


def grow(source_path: str, target_preset: str, out: Path, seed: int = 0) -> dict:
    """Write the grown weights of ``source_path`` (a .safetensors of a smaller preset) to ``out``."""
    from vgmvs_vggt import build_model, init_random_weights, preset
    from vgmvs_vggt.checkpoint import detect_preset, read_state_dict
    from vgmvs_vggt.hub import local_checkpoint

    from vgmvs_pretrain.checkpoint import write_weights

    source = read_state_dict(local_checkpoint(source_path))
    source_preset = detect_preset(source)
    layer_map = LAYER_MAPS.get((source_preset, target_preset))
    if layer_map is None:
        known = ", ".join(f"{a} -> {b}" for a, b in LAYER_MAPS)
        raise ValueError(f"cannot grow {source_preset} into {target_preset}; known: {known}")
    model = init_random_weights(build_model(preset(target_preset)), seed=seed)
    state, fresh = grow_state_dict(source, model, layer_map)
    model.load_state_dict(state, strict=True)
    write_weights(state, out, target_preset, 0)
    return {"source_preset": source_preset, "preset": target_preset, "copied": len(state) - len(fresh),
            "new": len(fresh), "out": str(out)}
