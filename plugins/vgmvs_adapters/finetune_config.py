"""Config of the ``finetune`` adapter and of its training (pydantic only: no torch import here).

The defaults are the paper's (Sec. IV-B): 200 epochs, batch 64, linear warm-up over 20 epochs then cosine
decay, ``p_id = 0.01``, ``p_rand = 0.5``, AdamW. The paper does not give learning rates, ``d_max``,
``theta_max``, ``lambda_t``, ``lambda_R`` or the augmentation ranges; the values below are ours.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AugmentConfig(_Strict):
    """Photometric augmentation of the training images, in this order (paper Sec. III-D): brightness,
    contrast, saturation, gamma, then Gaussian blur. Each factor is drawn uniformly from [1 - x, 1 + x]."""

    enabled: bool = True
    brightness: float = Field(0.3, ge=0, lt=1)  # multiplies the image
    contrast: float = Field(0.3, ge=0, lt=1)  # scales the deviation from the image's mean grey
    saturation: float = Field(0.3, ge=0, lt=1)  # scales the deviation from the pixel's grey
    gamma: float = Field(0.3, ge=0, lt=1)  # exponent applied to [0, 1] intensities
    blur_prob: float = Field(0.5, ge=0, le=1)  # probability that an image is blurred
    blur_sigma: tuple[float, float] = (0.2, 1.5)  # Gaussian sigma range, pixels at the model's input size
    reference: bool = True  # augment the reference image of a pair too (independently of the current one)


class TrainConfig(_Strict):
    """Fine-tuning of the camera head and the hand–eye (paper Sec. III-D)."""

    epochs: int = Field(200, ge=1)
    batch_size: int = Field(64, ge=1)  # global batch (all processes together); divisible by the process count
    steps_per_epoch: int | None = Field(None, ge=1)  # default: training images // batch_size (at least 1)
    warmup_epochs: float = Field(20, ge=0)  # linear warm-up from 0, then cosine decay to lr_min
    lr: float = Field(1e-4, gt=0)  # camera-head learning rate (AdamW)
    lr_min: float = Field(0.0, ge=0)  # learning rate at the end of the cosine
    lr_hand_eye: float = Field(1e-3, gt=0)  # learning rate of the hand–eye parameters (rad, m)
    weight_decay: float = Field(0.01, ge=0)  # AdamW decoupled weight decay (camera head only)
    grad_clip: float | None = Field(1.0, gt=0)  # max global gradient norm; None: no clipping
    p_id: float = Field(0.01, ge=0, le=1)  # pair an image with itself (identity label)
    p_rand: float = Field(0.5, ge=0, le=1)  # else, with this probability: another random training image as reference
    p_ref_id: float = Field(0.0, ge=0, le=1)  # beyond the paper: the reference paired with itself (the fixed point)
    lambda_t: float = Field(1.0, ge=0)  # weight of L_t (eq:loss_total)
    lambda_R: float = Field(1.0, ge=0)  # weight of L_R
    d_max_m: float = Field(0.3, gt=0)  # d_max of eq:loss_translation (metres)
    theta_max_deg: float = Field(30.0, gt=0)  # theta_max of eq:loss_rotation (degrees)
    # "paper": eqs. loss_translation / loss_rotation; "relative": each error over its own motion + eps (beyond
    # the paper: millimetre pairs weigh as much as decimetre ones)
    loss: Literal["paper", "relative"] = "paper"
    relative_eps_mm: float = Field(1.0, gt=0)
    relative_eps_deg: float = Field(0.3, gt=0)
    # hand–eye start (paper: identity): "identity", "nominal" (the calibrated one adapt is given), a 4x4 matrix,
    # or a file written by `vgmvs calibrate hand-eye` (its T_e_c)
    T_e_c_init: Literal["identity", "nominal"] | str | list[list[float]] = "identity"
    learn_hand_eye: bool = True  # False: keep T_e_c at its initial value
    # beyond the paper (which trains the camera head alone): "model" trains the aggregator too, so the robot's
    # own recording at a new target adapts what the head reads (a head on frozen tokens cannot learn what the
    # aggregator does not carry, docs/adaptation.md). No token cache then; the artifact holds the aggregator too.
    # "attention": the aggregator's alternating-attention layers and tokens with the head, the patch embedding
    # frozen (its tokens computed once per image: ~1.5x faster steps than "model" at the small preset)
    trainable: Literal["head", "model", "attention"] = "head"
    lr_model: float = Field(1e-5, gt=0)  # aggregator learning rate (trainable: model)
    # beyond the paper: "fit" puts a learned scalar on the head's translation, started at the scale-only fit of
    # the initial head's training predictions (the Sim(3) adapter's s), so training refines a metric model
    # instead of first rescaling a scale-normalised head ("none": the paper, the head alone learns the scale)
    translation_scale: Literal["none", "fit"] = "none"
    val_fraction: float = Field(0.1, ge=0, lt=1)  # held-out share of images (same split as sim3)
    val_block: int = Field(50, ge=1)  # held-out images come in contiguous blocks of this many frames
    seed: int = 0  # split, pair sampling, augmentation
    cache_tokens: bool = True  # cache frozen-aggregator outputs where the pairs/augmentation allow (see docs)
    cache_max_pairs: int = Field(200_000, ge=0)  # at most this many cached training pairs
    stop_after: int | None = Field(None, ge=1)  # stop this invocation after that many epochs (resume later)
    backend: Literal["auto", "nccl", "gloo"] = "auto"  # DDP backend under torchrun (auto: nccl on GPU)
    progress: bool = True  # tqdm bar per epoch (rank 0)
    rerun: str | None = None  # also log losses and validation errors to this .rrd file (rank 0)
    threads: int | None = Field(None, ge=1)  # torch CPU threads per process

    @model_validator(mode="after")
    def _check(self) -> TrainConfig:
        if isinstance(self.T_e_c_init, list) and (len(self.T_e_c_init) != 4 or any(len(r) != 4 for r in
                                                                                      self.T_e_c_init)):
            raise ValueError(f"T_e_c_init must be 'identity', 'nominal' or a 4x4 matrix, got {self.T_e_c_init}")
        if isinstance(self.T_e_c_init, str) and self.T_e_c_init not in ("identity", "nominal") \
                and not self.T_e_c_init.lower().endswith((".yaml", ".yml")):
            raise ValueError(f"T_e_c_init must be 'identity', 'nominal', a 4x4 matrix or a hand-eye file (.yaml, "
                             f"from vgmvs calibrate hand-eye), got {self.T_e_c_init!r}")
        return self


class FinetuneConfig(_Strict):
    """``adapter: {type: finetune, path: ...}`` for runs; ``train``/``augment`` for ``vgmvs adapt``."""

    path: str | None = None  # artifact (.safetensors) written by `vgmvs adapt`: camera head + learned T_e_c
    use_learned_T_e_c: bool = True  # give the controller the learned hand–eye (else the robot's calibrated one)
    train: TrainConfig = TrainConfig()
    augment: AugmentConfig = AugmentConfig()
