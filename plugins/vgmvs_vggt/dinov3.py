"""DINOv3 ViT (the VGGT-Ω patch embedding) and its axial RoPE.

Tokens per image: [cls, storage(n), patches (row-major)]; no absolute position embedding; RoPE on the patch
tokens only; a final LayerNorm on all tokens, of which the aggregator uses the patch part
(``x_norm_patchtokens``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from .config import DinoV3Config
from .layers import Block, Rope


class RopeEmbedding(nn.Module):
    """DINOv3-style 2D RoPE tables. ``periods`` ([head_dim // 4]) is a persistent buffer, as upstream.

    coords = (arange(0.5, n) / norm) * 2 - 1; angles = 2 pi coord / period laid out [y freqs, x freqs] and
    tiled twice to the head dim; applied with ``rotate_half`` over the whole head dim.
    """

    def __init__(self, head_dim: int, base: float = 100.0, normalize_coords: str = "max") -> None:
        super().__init__()
        if head_dim % 4:
            raise ValueError(f"RoPE needs head_dim divisible by 4, got {head_dim}")
        self.head_dim = head_dim
        self.normalize_coords = normalize_coords
        periods = base ** (2 * torch.arange(head_dim // 4, dtype=torch.float32) / (head_dim // 2))
        self.register_buffer("periods", periods, persistent=True)

    def forward(self, H: int, W: int) -> Rope:
        """Tables for an H x W patch grid (computed in float32 from the loaded ``periods``)."""
        dd = {"device": self.periods.device, "dtype": torch.float32}
        if self.normalize_coords == "max":
            nh = nw = max(H, W)
        elif self.normalize_coords == "min":
            nh = nw = min(H, W)
        else:
            nh, nw = H, W
        coords_h = torch.arange(0.5, H, **dd) / nh
        coords_w = torch.arange(0.5, W, **dd) / nw
        coords = torch.stack(torch.meshgrid(coords_h, coords_w, indexing="ij"), dim=-1).flatten(0, 1)
        coords = 2.0 * coords - 1.0
        angles = 2 * math.pi * coords[:, :, None] / self.periods.float()[None, None, :]
        angles = angles.flatten(1, 2).tile(2)
        return Rope(torch.sin(angles), torch.cos(angles), split=False)


class _PatchEmbed(nn.Module):
    def __init__(self, patch_size: int, dim: int) -> None:
        super().__init__()
        self.proj = nn.Conv2d(3, dim, kernel_size=patch_size, stride=patch_size)

    def forward(self, x: Tensor) -> Tensor:
        return self.proj(x).flatten(2).transpose(1, 2)


class DinoV3(nn.Module):
    """DINOv3 ViT with storage tokens, masked k-bias and RoPE; ``forward`` returns the normalised patch tokens."""

    def __init__(self, cfg: DinoV3Config, patch_size: int, embed_dim: int) -> None:
        super().__init__()
        self.patch_size = patch_size
        self.n_storage_tokens = cfg.n_storage_tokens
        self.cls_token = nn.Parameter(torch.zeros(1, 1, embed_dim))
        if cfg.n_storage_tokens > 0:
            self.storage_tokens = nn.Parameter(torch.zeros(1, cfg.n_storage_tokens, embed_dim))
        self.mask_token = nn.Parameter(torch.zeros(1, embed_dim))
        self.patch_embed = _PatchEmbed(patch_size, embed_dim)
        self.rope_embed = RopeEmbedding(embed_dim // cfg.num_heads, cfg.rope_base, cfg.rope_normalize_coords)
        self.blocks = nn.ModuleList(
            Block(
                embed_dim,
                cfg.num_heads,
                mlp_ratio=cfg.ffn_ratio,
                norm_eps=cfg.norm_eps,
                qkv_bias=cfg.qkv_bias,
                proj_bias=cfg.proj_bias,
                ffn_bias=cfg.ffn_bias,
                mask_k_bias=cfg.mask_k_bias,
                layerscale=cfg.layerscale,
            )
            for _ in range(cfg.depth)
        )
        self.norm = nn.LayerNorm(embed_dim, eps=cfg.norm_eps)

    def forward(self, images: Tensor) -> Tensor:
        """images: [N, 3, H, W] (ImageNet-normalised) -> patch tokens [N, (H/p)*(W/p), C]."""
        N, _, H, W = images.shape
        x = self.patch_embed(images)
        cls = self.cls_token + 0 * self.mask_token
        parts = [cls.expand(N, -1, -1)]
        if self.n_storage_tokens > 0:
            parts.append(self.storage_tokens.expand(N, -1, -1))
        x = torch.cat([*parts, x], dim=1)
        rope = self.rope_embed(H // self.patch_size, W // self.patch_size)
        for blk in self.blocks:
            x = blk(x, rope)
        return self.norm(x)[:, 1 + self.n_storage_tokens :]
