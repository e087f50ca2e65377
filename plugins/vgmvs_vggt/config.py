"""Architecture configs and presets for VGGT-Ω and VGGT (pydantic only: no torch import here).

Every number the upstream code hard-codes is a field, so the tiny golden fixtures, the official 1B models and
the small simulator presets are all the same classes with different numbers. ``preset(name)`` returns a
config; ``PRESETS`` lists them. ``config_from_fixture(cfg_json)`` maps a golden fixture's ``config.json``
(``tests/data/vggt/*/config.json``) onto these classes.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --------------------------------------------------------------------------------------------- VGGT-Ω


class DinoV3Config(_Strict):
    """DINOv3 ViT patch embedding of VGGT-Ω (upstream ``_build_patch_embed``: ViT-L/16 with 4 storage tokens)."""

    depth: int = 24
    num_heads: int = 16
    ffn_ratio: float = 4.0
    n_storage_tokens: int = 4
    rope_base: float = 100.0
    rope_normalize_coords: Literal["max", "min", "separate"] = "max"
    norm_eps: float = 1e-5  # "layernormbf16" = LayerNorm(eps=1e-5)
    qkv_bias: bool = True
    proj_bias: bool = True
    ffn_bias: bool = True
    mask_k_bias: bool = True  # qkv bias multiplied by a persistent 1|0|1 ``bias_mask`` buffer
    layerscale: bool = True


class OmegaAggregatorConfig(_Strict):
    """Alternating frame / inter-frame attention of VGGT-Ω."""

    depth: int = 24
    num_heads: int = 16
    mlp_ratio: float = 4.0
    num_register_tokens: int = 16
    register_attention_block_indices: tuple[int, ...] = (2, 6, 9, 14, 20)  # inter-frame blocks on 1+R tokens only
    cached_layer_indices: tuple[int, ...] = (4, 11, 17, 23)  # layers whose output the heads may read
    rope_base: float = 100.0
    rope_normalize_coords: Literal["max", "min", "separate"] = "max"
    norm_eps: float = 1e-5
    qk_norm: bool = True
    mask_k_bias: bool = True


class OmegaCameraHeadConfig(_Strict):
    """VGGT-Ω single-pass camera head: a trunk over camera+register tokens of all frames."""

    trunk_depth: int = 4
    num_heads: int = 16
    ffn_ratio: float = 4.0
    norm_eps: float = 1e-5
    mask_k_bias: bool = True
    fov_min: float = 0.01  # fov = relu(x) + fov_min


class OmegaDenseHeadConfig(_Strict):
    """VGGT-Ω DPT depth head (only built with ``enable_depth``; the estimator never builds it)."""

    features: int = 256
    out_channels: tuple[int, int, int, int] = (256, 512, 1024, 1024)
    intermediate_layer_idx: tuple[int, int, int, int] = (4, 11, 17, 23)
    norm_eps: float = 1e-5
    pos_embed_ratio: float = 0.1
    pos_embed_omega_0: float = 100.0
    frames_chunk_size: int = 8


class OmegaModelConfig(_Strict):
    variant: Literal["vggt_omega"] = "vggt_omega"
    patch_size: int = 16
    embed_dim: int = 1024
    patch_embed: DinoV3Config = DinoV3Config()
    aggregator: OmegaAggregatorConfig = OmegaAggregatorConfig()
    camera_head: OmegaCameraHeadConfig = OmegaCameraHeadConfig()
    dense_head: OmegaDenseHeadConfig = OmegaDenseHeadConfig()


# --------------------------------------------------------------------------------------------- VGGT


class DinoV2Config(_Strict):
    """DINOv2-with-registers ViT patch embedding of VGGT (upstream ``dinov2_vitl14_reg``)."""

    depth: int = 24
    num_heads: int = 16
    mlp_ratio: float = 4.0
    img_size: int = 518  # sets the learned pos-embed grid: (img_size // patch)^2 + 1 cls entry
    norm_eps: float = 1e-6
    interpolate_antialias: bool = True
    interpolate_offset: float = 0.0
    qkv_bias: bool = True
    proj_bias: bool = True
    ffn_bias: bool = True
    layerscale: bool = True


class VggtAggregatorConfig(_Strict):
    depth: int = 24  # frame+global pairs (aa_block_size 1)
    num_heads: int = 16
    mlp_ratio: float = 4.0
    num_register_tokens: int = 4  # also the DINOv2 register count
    rope_base: float = 100.0
    norm_eps: float = 1e-5
    qk_norm: bool = True


class VggtCameraHeadConfig(_Strict):
    """VGGT iterative AdaLN camera head."""

    trunk_depth: int = 4
    num_heads: int = 16
    mlp_ratio: float = 4.0
    num_iterations: int = 4
    norm_eps: float = 1e-5
    adaln_eps: float = 1e-6
    fov_min: float = 0.0  # fov = relu(x) (+ 0)


class VggtDenseHeadsConfig(_Strict):
    """Shapes of VGGT's point/depth/track heads. They are built (weights only, never run) with
    ``enable_depth`` so that the full official state dict loads with ``strict=True``."""

    features: int = 256
    out_channels: tuple[int, int, int, int] = (256, 512, 1024, 1024)
    point_output_dim: int = 4
    depth_output_dim: int = 2
    track_features: int = 128
    track_latent_dim: int = 384
    track_depth: int = 6
    track_num_virtual: int = 64
    track_corr_levels: int = 7
    track_corr_radius: int = 4
    track_mlp_ratio: float = 4.0


class VggtModelConfig(_Strict):
    variant: Literal["vggt"] = "vggt"
    patch_size: int = 14
    embed_dim: int = 1024
    patch_embed: DinoV2Config = DinoV2Config()
    aggregator: VggtAggregatorConfig = VggtAggregatorConfig()
    camera_head: VggtCameraHeadConfig = VggtCameraHeadConfig()
    dense_head: VggtDenseHeadsConfig = VggtDenseHeadsConfig()


ModelConfig = Annotated[OmegaModelConfig | VggtModelConfig, Field(discriminator="variant")]


# --------------------------------------------------------------------------------------------- presets


def _omega_small() -> OmegaModelConfig:
    # Simulator preset (target: servo step < 33 ms at 240x320 on 2 CPU cores): dim 128 = 2 heads of 64 (the
    # official head dim), 2 DINOv3 blocks, 3 alternating layers whose inter-frame blocks are global / register /
    # global (a register block attends over the 1+R special tokens only, so it is nearly free; the last global
    # block only updates the special tokens in the pose-only pass).
    return OmegaModelConfig(
        patch_size=16,
        embed_dim=128,
        patch_embed=DinoV3Config(depth=2, num_heads=2, ffn_ratio=4.0, n_storage_tokens=4),
        aggregator=OmegaAggregatorConfig(
            depth=3,
            num_heads=2,
            num_register_tokens=4,
            register_attention_block_indices=(1,),
            cached_layer_indices=(0, 1, 2),
        ),
        camera_head=OmegaCameraHeadConfig(trunk_depth=2, num_heads=4, ffn_ratio=2.0),
        dense_head=OmegaDenseHeadConfig(
            features=32, out_channels=(32, 64, 128, 128), intermediate_layer_idx=(0, 1, 2, 2)
        ),
    )


def _omega_small_pair() -> OmegaModelConfig:
    # vggt_omega_small with two more global inter-frame layers (5: global, global, register, global, global).
    # In vggt_omega_small the patch tokens of the two frames meet in one global block only (layer 0; the last
    # block updates the special tokens alone in the pose-only pass); reading the relative pose of two images
    # needs more patch-to-patch attention across frames. The pair-reading runs grew it from a vggt_omega_small
    # checkpoint (its layers 0, 1, 2 became 0, 2, 4; layers 1 and 3 started near the identity) with
    # ``vgmvs pretrain grow``, since removed (docs/bench/pair_reading/); no shipped model uses this preset.
    small = _omega_small()
    return small.model_copy(update={
        "aggregator": small.aggregator.model_copy(update={
            "depth": 5, "register_attention_block_indices": (2,), "cached_layer_indices": (0, 2, 4)}),
        "dense_head": small.dense_head.model_copy(update={"intermediate_layer_idx": (0, 2, 4, 4)}),
    })


def _omega_base() -> OmegaModelConfig:
    # A larger simulator preset (dim 192 = 3 heads of 64, 4 DINOv3 blocks, 4 layers, one register block);
    # about 3x the compute of vggt_omega_small.
    return OmegaModelConfig(
        patch_size=16,
        embed_dim=192,
        patch_embed=DinoV3Config(depth=4, num_heads=3, ffn_ratio=4.0, n_storage_tokens=4),
        aggregator=OmegaAggregatorConfig(
            depth=4,
            num_heads=3,
            num_register_tokens=4,
            register_attention_block_indices=(1,),
            cached_layer_indices=(1, 2, 3),
        ),
        camera_head=OmegaCameraHeadConfig(trunk_depth=2, num_heads=6, ffn_ratio=2.0),
        dense_head=OmegaDenseHeadConfig(
            features=32, out_channels=(32, 64, 96, 96), intermediate_layer_idx=(1, 2, 3, 3)
        ),
    )


def _omega_tiny() -> OmegaModelConfig:
    # The golden fixture's numbers (tests/data/vggt/vggt_omega_tiny/config.json).
    return OmegaModelConfig(
        patch_size=16,
        embed_dim=64,
        patch_embed=DinoV3Config(depth=2, num_heads=4, n_storage_tokens=4),
        aggregator=OmegaAggregatorConfig(
            depth=2,
            num_heads=4,
            num_register_tokens=4,
            register_attention_block_indices=(1,),
            cached_layer_indices=(0, 1),
        ),
        camera_head=OmegaCameraHeadConfig(trunk_depth=2, num_heads=4, ffn_ratio=1.0),
        dense_head=OmegaDenseHeadConfig(features=8, out_channels=(4, 8, 16, 16), intermediate_layer_idx=(0, 0, 1, 1)),
    )


def _vggt_small() -> VggtModelConfig:
    # VGGT counterpart of vggt_omega_small: dim 128 = 2 heads of 64, 2 DINOv2 blocks, 3 frame+global layers.
    return VggtModelConfig(
        patch_size=14,
        embed_dim=128,
        patch_embed=DinoV2Config(depth=2, num_heads=2, img_size=224),
        aggregator=VggtAggregatorConfig(depth=3, num_heads=2, num_register_tokens=4),
        camera_head=VggtCameraHeadConfig(trunk_depth=2, num_heads=4, mlp_ratio=2.0, num_iterations=4),
        dense_head=VggtDenseHeadsConfig(
            features=32, out_channels=(32, 64, 128, 128), track_features=32, track_latent_dim=64, track_depth=2,
            track_num_virtual=16,
        ),
    )


def _vggt_tiny() -> VggtModelConfig:
    return VggtModelConfig(
        patch_size=14,
        embed_dim=64,
        patch_embed=DinoV2Config(depth=2, num_heads=4, img_size=70),
        aggregator=VggtAggregatorConfig(depth=2, num_heads=4, num_register_tokens=4),
        camera_head=VggtCameraHeadConfig(trunk_depth=2, num_heads=4, mlp_ratio=1.0, num_iterations=4),
    )


PRESETS: dict[str, object] = {
    "vggt_omega_1b": OmegaModelConfig,
    "vggt_1b": VggtModelConfig,
    "vggt_omega_small": _omega_small,
    "vggt_omega_small_pair": _omega_small_pair,
    "vggt_omega_base": _omega_base,
    "vggt_omega_tiny": _omega_tiny,
    "vggt_small": _vggt_small,
    "vggt_tiny": _vggt_tiny,
}


def preset(name: str) -> OmegaModelConfig | VggtModelConfig:
    """The config of a named preset (``vggt_omega_1b`` and ``vggt_1b`` are the official architectures)."""
    try:
        return PRESETS[name]()  # type: ignore[operator]
    except KeyError:
        raise KeyError(f"unknown VGGT preset {name!r}; available: {', '.join(sorted(PRESETS))}") from None


def config_from_fixture(cfg: dict) -> OmegaModelConfig | VggtModelConfig:
    """Map a golden fixture's ``config.json`` (upstream numbers, upstream names) onto a model config."""
    m = cfg["model"]
    ag, pe, ch = m["aggregator"], m["patch_embed"], m["camera_head"]
    if cfg["upstream"]["repo"].endswith("vggt-omega"):
        dh = m.get("dense_head") or {}
        return OmegaModelConfig(
            patch_size=m["patch_size"],
            embed_dim=m["embed_dim"],
            patch_embed=DinoV3Config(
                depth=pe["depth"],
                num_heads=pe["num_heads"],
                ffn_ratio=pe["ffn_ratio"],
                n_storage_tokens=pe["n_storage_tokens"],
                rope_base=pe["rope_base"],
                rope_normalize_coords=pe["rope_normalize_coords"],
                norm_eps=pe["layernorm_eps"],
                mask_k_bias=pe["mask_k_bias"],
            ),
            aggregator=OmegaAggregatorConfig(
                depth=ag["depth"],
                num_heads=ag["num_heads"],
                mlp_ratio=ag["mlp_ratio"],
                num_register_tokens=ag["num_register_tokens"],
                register_attention_block_indices=tuple(ag["register_attention_block_indices"]),
                cached_layer_indices=tuple(ag["cached_layer_indices"]),
                rope_base=ag["rope"]["base"],
                rope_normalize_coords=ag["rope"]["normalize_coords"],
                norm_eps=ag["norm_eps"],
                qk_norm=ag["use_qk_norm"],
                mask_k_bias=ag["mask_k_bias"],
            ),
            camera_head=OmegaCameraHeadConfig(
                trunk_depth=ch["trunk_depth"],
                num_heads=ch["trunk_num_heads"],
                ffn_ratio=ch["trunk_ffn_ratio"],
                norm_eps=ch["block_norm_eps"],
                mask_k_bias=ch["mask_k_bias"],
            ),
            dense_head=OmegaDenseHeadConfig(
                features=dh.get("features", 256),
                out_channels=tuple(dh.get("out_channels", (256, 512, 1024, 1024))),
                intermediate_layer_idx=tuple(dh.get("intermediate_layer_idx", (4, 11, 17, 23))),
                norm_eps=dh.get("norm_eps", 1e-5),
                pos_embed_ratio=dh.get("pos_embed_ratio", 0.1),
                pos_embed_omega_0=dh.get("pos_embed_omega_0", 100.0),
                frames_chunk_size=dh.get("frames_chunk_size", 8),
            ),
        )
    return VggtModelConfig(
        patch_size=m["patch_size"],
        embed_dim=m["embed_dim"],
        patch_embed=DinoV2Config(
            depth=pe["depth"],
            num_heads=pe["num_heads"],
            mlp_ratio=pe["mlp_ratio"],
            img_size=pe["img_size"],
            norm_eps=pe["layernorm_eps"],
            interpolate_antialias=pe["interpolate_antialias"],
            interpolate_offset=pe["interpolate_offset"],
        ),
        aggregator=VggtAggregatorConfig(
            depth=ag["depth"],
            num_heads=ag["num_heads"],
            mlp_ratio=ag["mlp_ratio"],
            num_register_tokens=ag["num_register_tokens"],
            rope_base=float(ag["rope_freq"]),
            norm_eps=ag["norm_eps"],
            qk_norm=ag["qk_norm"],
        ),
        camera_head=VggtCameraHeadConfig(
            trunk_depth=ch["trunk_depth"],
            num_heads=ch["trunk_num_heads"],
            mlp_ratio=float(ch["trunk_mlp_ratio"]),
            num_iterations=ch["num_iterations"],
            norm_eps=ch["block_norm_eps"],
        ),
    )
