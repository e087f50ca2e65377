"""The VGGT-Ω and VGGT models (upstream state-dict names) and ``build_model``.

Both classes share one interface, used by the estimator and by the camera-head fine-tuning adapter:

* ``model.aggregator`` — the frozen part (patch embedding + alternating attention);
* ``model.camera_head`` — the trainable part;
* ``model.encode_reference(image)`` -> :class:`ReferenceTokens`, the reference's cacheable work;
* ``model.aggregate(images, reference_tokens=None, pose_only=True)`` -> aggregated token list;
* ``model.aggregate_both_orders(image, reference_tokens)`` -> the token list of both frame orders (batch of 2);
* ``model.predict_pose_enc(tokens)`` -> pose encoding [B, S, 9] (camera head only);
* ``model.correspondence_head`` — a :class:`correspondence.CorrespondenceHead` when the checkpoint has one
  (``correspondence_head.*`` keys), else None;
* ``model(images)`` -> dict like upstream ``forward`` (``pose_enc``, plus ``depth``/``depth_conf`` when the
  depth head is built).
"""

from __future__ import annotations

from contextlib import nullcontext

import torch
from torch import Tensor, nn

from .aggregator import OmegaAggregator, ReferenceTokens, VggtAggregator
from .camera_head_omega import OmegaCameraHead
from .camera_head_vggt import VggtCameraHead
from .config import OmegaModelConfig, VggtModelConfig, preset
from .dense_head import OmegaDenseHead, VggtDptWeights, VggtTrackWeights


class _PoseModel(nn.Module):
    aggregator: OmegaAggregator | VggtAggregator
    camera_head: nn.Module
    config: OmegaModelConfig | VggtModelConfig
    enable_depth: bool
    # where the anchor's patches are in the current view (correspondence.py); set by load_checkpoint when the
    # checkpoint has ``correspondence_head.*`` keys. A module attribute: state_dict() carries its keys then
    correspondence_head: nn.Module | None

    @property
    def variant(self) -> str:
        return self.config.variant

    @property
    def patch_size(self) -> int:
        return self.config.patch_size

    def encode_reference(self, image: Tensor, both_slots: bool = False) -> ReferenceTokens:
        """Reference image [1, 3, H, W] in [0, 1] -> its tokens after the patch embedding and frame block 0
        (``both_slots``: also as a non-first frame, for ``aggregate_both_orders``)."""
        return self.aggregator.encode_reference(image, both_slots=both_slots)

    def aggregate_both_orders(self, image: Tensor, reference_tokens: ReferenceTokens, pose_only: bool = True
                              ) -> list[Tensor | None]:
        """One current image [1, 3, H, W] -> the token list of the batch [(reference, current), (current,
        reference)]; the per-frame work both orders share is done once (``aggregator.forward_both_orders``)."""
        return self.aggregator.forward_both_orders(image, reference_tokens, pose_only=pose_only)

    def aggregate(
        self, images: Tensor, reference_tokens: ReferenceTokens | None = None, pose_only: bool = True
    ) -> list[Tensor | None]:
        """Aggregator token list for images [B, S, 3, H, W] in [0, 1] (frame 0 = reference).

        With ``reference_tokens`` (from ``encode_reference``) ``images`` holds only the non-reference frames,
        and the reference becomes frame 0. With ``pose_only`` (the default) only the last entry is set and holds
        the camera+register tokens [B, S, 1+R, 2C] — exactly what ``predict_pose_enc`` reads.
        """
        return self.aggregator(images, reference=reference_tokens, pose_only=pose_only)

    def predict_pose_enc(self, tokens: list[Tensor | None]) -> Tensor:
        """Camera head only: aggregated token list -> pose encoding [B, S, 9] in float32."""
        with _no_autocast(tokens):
            return self.camera_head(tokens)


def _no_autocast(tokens: list[Tensor | None]):
    t = next((x for x in tokens if x is not None), None)
    if t is not None and t.device.type == "cuda":
        return torch.autocast(device_type="cuda", enabled=False)
    return nullcontext()


class VggtOmegaModel(_PoseModel):
    """VGGT-Ω (upstream ``VGGTOmega``); keys ``aggregator.*``, ``camera_head.*``, ``dense_head.*``."""

    def __init__(self, config: OmegaModelConfig, enable_depth: bool = False) -> None:
        super().__init__()
        self.config = config
        self.enable_depth = enable_depth
        self.correspondence_head = None
        self.aggregator = OmegaAggregator(config)
        dim_in = 2 * config.embed_dim
        P = self.aggregator.patch_token_start
        self.camera_head = OmegaCameraHead(config.camera_head, dim_in, P)
        if enable_depth:
            self.dense_head = OmegaDenseHead(config.dense_head, dim_in, config.patch_size, P)

    def forward(self, images: Tensor) -> dict[str, Tensor | list]:
        """Upstream-equivalent forward on images [B, S, 3, H, W] in [0, 1] (no caching)."""
        if images.dim() == 4:
            images = images[None]
        tokens = self.aggregator(images)
        P = self.aggregator.patch_token_start
        out: dict[str, Tensor | list] = {
            "aggregated_tokens": tokens,
            "camera_and_register_tokens": tokens[-1][:, :, :P].contiguous(),
            "pose_enc": self.predict_pose_enc(tokens),
        }
        if self.enable_depth:
            with _no_autocast(tokens):
                out["depth"], out["depth_conf"] = self.dense_head(tokens, tuple(images.shape[-2:]))
        return out


class VggtModel(_PoseModel):
    """The original VGGT (upstream ``VGGT``); with ``enable_depth`` the point/depth/track heads' weights are
    built (not run) so the full official checkpoint loads strictly."""

    def __init__(self, config: VggtModelConfig, enable_depth: bool = False) -> None:
        super().__init__()
        self.config = config
        self.enable_depth = enable_depth
        self.correspondence_head = None
        self.aggregator = VggtAggregator(config)
        dim_in = 2 * config.embed_dim
        self.camera_head = VggtCameraHead(config.camera_head, dim_in)
        if enable_depth:
            d = config.dense_head
            self.point_head = VggtDptWeights(dim_in, d.features, d.out_channels, d.point_output_dim)
            self.depth_head = VggtDptWeights(dim_in, d.features, d.out_channels, d.depth_output_dim)
            self.track_head = VggtTrackWeights(d, dim_in)

    def forward(self, images: Tensor) -> dict[str, Tensor | list]:
        if images.dim() == 4:
            images = images[None]
        tokens = self.aggregator(images)
        with _no_autocast(tokens):
            pose_list = self.camera_head.forward_all(tokens)
        return {"aggregated_tokens": tokens, "pose_enc": pose_list[-1], "pose_enc_list": pose_list}


def build_model(
    preset_or_config: str | OmegaModelConfig | VggtModelConfig,
    *,
    enable_depth: bool = False,
    device: str | torch.device | None = None,
) -> VggtOmegaModel | VggtModel:
    """A model with random (zero/default) weights from a preset name or a config, in eval mode.

    ``enable_depth`` builds the dense heads (needed for strict loading of a full official checkpoint;
    the pose estimator never sets it). ``device="meta"`` builds without allocating.
    """
    cfg = preset(preset_or_config) if isinstance(preset_or_config, str) else preset_or_config
    cls = VggtOmegaModel if cfg.variant == "vggt_omega" else VggtModel
    with torch.device(device) if device is not None else nullcontext():
        model = cls(cfg, enable_depth=enable_depth)
    return model.eval()


def init_random_weights(model: nn.Module, seed: int = 0) -> nn.Module:
    """Fill a model with small random weights (for tests, benchmarks and ``allow_random_weights``).

    Linear/conv weights ~ N(0, 0.02), biases 0, LayerNorm 1/0, LayerScale 0.1, tokens ~ N(0, 0.02); the
    non-learned buffers (RoPE periods, bias masks) keep their constructor values.
    """
    g = torch.Generator(device="cpu").manual_seed(seed)
    with torch.no_grad():
        for name, p in model.named_parameters():
            leaf = name.rsplit(".", 1)[-1]
            if leaf == "gamma":
                p.fill_(0.1)
            elif ".norm" in name or "norm1" in name or "norm2" in name or "_norm" in name:
                p.fill_(1.0 if leaf == "weight" else 0.0)
            elif leaf == "bias":
                p.zero_()
            else:
                p.copy_(torch.randn(p.shape, generator=g) * 0.02)
    return model
