"""Configs of the ``vggt_omega`` and ``vggt`` estimator components (pydantic only, no torch import)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class VggtOmegaConfig(BaseModel):
    """YAML section ``estimator: {type: vggt_omega, ...}``."""

    model_config = ConfigDict(extra="forbid")

    checkpoint: str | None = None  # local .safetensors/.pt/.pth of the full model; never downloaded
    preset: str | None = None  # architecture preset; detected from the checkpoint when omitted
    allow_random_weights: bool = False  # without a checkpoint, build `preset` with random weights (tests, sim)
    seed: int = 0  # random-weight seed
    camera_head: str | None = None  # optional fine-tuned camera-head checkpoint (save_camera_head format)
    long_side: int | None = Field(None, gt=0)  # resize so the longer side is ~this many pixels (None: native)
    # The image is resized (bicubic, antialiased) so both sides are multiples of the patch size, aspect kept.
    device: str = "auto"  # "auto" (cuda if available), "cpu", "cuda", "cuda:1", ...
    dtype: Literal["float32", "bfloat16", "float16"] = "float32"  # weight dtype
    autocast: Literal["none", "bf16", "fp16"] = "bf16"  # aggregator autocast on CUDA (ignored on CPU)
    threads: int | None = Field(None, gt=0)  # torch intra-op threads on CPU (None: torch default)
    compose_with_reference: bool = False  # T_c_c0 = E_1 inv(E_0) instead of E_1 (paper: g_0 is discarded)
    # also run the swapped pair (current first) and average T_c_c0 with the inverse of its prediction on SE(3);
    # info gets their disagreement (sym_dt, sym_dR_deg) and a scale-free `confidence` (docs/vggt.md)
    symmetric: bool = False
    # the plain step of a float32 VGGT-Ω model on a CPU through FusedOmegaStep (fused_step.py: the same pose to
    # float rounding, fewer kernels); false: through the model's modules (the reference implementation)
    fused_step: bool = True
    # anchored readings (anchor.py): read the reference R and every current image C against the model's anchor
    # view A and return T_C_R = T_C_A inv(T_R_A); A is encoded once, R read once per set_reference. False: read
    # the pair (R, C) directly (the paper's use of VGGT-Ω)
    anchored: bool = False
    # which anchor: a name in the checkpoint's anchors/ folder, or a path to an anchor .json (None: the
    # checkpoint's only anchor)
    anchor: str | None = None
    # how a view is read against its anchor: "camera_head" regresses the pose (up to scale); "correspondences"
    # asks the model's correspondence head where the anchor's patches are in the view and solves PnP on the
    # anchor's depth: a metric pose, no adapter needed. Needs anchored: true, a checkpoint with a correspondence
    # head and an anchor with depth (correspondence.py, docs/vggt.md)
    reading: Literal["camera_head", "correspondences"] = "camera_head"


class VggtConfig(VggtOmegaConfig):
    """YAML section ``estimator: {type: vggt, ...}`` (the original VGGT; same options)."""
