"""VGGT-Ω and VGGT for vgmvs: checkpoint-exact models, checkpoint loading, the relative-pose estimator.

Importing this package does not import torch; the names below are loaded on first use.

Model and checkpoints
    ``build_model(preset_or_config, *, enable_depth=False, device=None) -> model``  (random weights)
    ``load_checkpoint(path, *, preset_name=None, config=None, enable_depth=False, device="cpu",
    dtype=torch.float32) -> model``  (.safetensors / .pt / .pth, variant and preset detected)
    ``preset(name)``, ``PRESETS``: ``vggt_omega_1b``, ``vggt_1b`` (official), ``vggt_omega_small``,
    ``vggt_small`` (simulator), ``vggt_omega_tiny``, ``vggt_tiny`` (golden fixtures)

Adaptation hooks (camera-head fine-tuning, paper Sec. III-D)
    ``model.aggregator``        frozen part (patch embedding + alternating attention)
    ``model.camera_head``       trainable part
    ``model.encode_reference(image[1,3,H,W]) -> ReferenceTokens``   reference work, computed once
    ``model.aggregate(images[B,S,3,H,W], reference_tokens=None, pose_only=True) -> list``
        images in [0, 1], frame 0 = reference (or, with ``reference_tokens``, only the other frames);
        with ``pose_only`` the last list entry holds the camera+register tokens [B, S, 1+R, 2C] and the
        others are None. Run it under ``torch.no_grad()`` once, then the head with grad:
    ``model.predict_pose_enc(tokens) -> [B, S, 9]``   camera head only, float32
        (t, quaternion XYZW, fov_h, fov_w); ``pose_encoding_to_T_c_c0(enc[b, 1])`` gives T_c_c0
    ``save_camera_head(model, path, extra: dict) -> Path`` / ``load_camera_head(model, path) -> extra``
        a ``.safetensors`` file with the ``camera_head.*`` tensors and JSON metadata (``extra`` must be
        JSON-serialisable, e.g. ``{"T_e_c": T.tolist()}``)
    Estimator: ``VggtOmegaEstimator.model``; ``estimator.load_camera_head(path) -> extra`` or
    ``estimator.set_camera_head(module)`` swap in a fine-tuned head (the reference cache stays valid: it
    does not depend on the head).

Pose convention
    The encoding of frame i is the camera-from-world extrinsic [R | t] with frame 0 (the reference) as the
    world, i.e. ``T_c_c0`` (pose of the reference camera in the current camera) — see ``pose_encoding``.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "build_model": "model",
    "init_random_weights": "model",
    "VggtOmegaModel": "model",
    "VggtModel": "model",
    "ReferenceTokens": "aggregator",
    "load_checkpoint": "checkpoint",
    "read_state_dict": "checkpoint",
    "detect_variant": "checkpoint",
    "detect_preset": "checkpoint",
    "save_camera_head": "checkpoint",
    "load_camera_head": "checkpoint",
    "CheckpointError": "checkpoint",
    "pose_encoding_to_T_c_c0": "pose_encoding",
    "T_c_c0_to_pose_encoding": "pose_encoding",
    "extri_intri_to_pose_encoding": "pose_encoding",
    "pose_encoding_to_extri_intri": "pose_encoding",
    "preset": "config",
    "PRESETS": "config",
    "OmegaModelConfig": "config",
    "VggtModelConfig": "config",
    "VggtOmegaEstimator": "estimator",
    "VggtEstimator": "estimator",
    "VggtOmegaConfig": "estimator_config",
    "VggtConfig": "estimator_config",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'vgmvs_vggt' has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{mod}"), name)
