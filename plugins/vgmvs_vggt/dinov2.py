"""DINOv2-with-registers ViT (the VGGT patch embedding).

conv -> [cls, patches] + learned pos-embed (the patch part resampled to the input grid with antialiased
bicubic interpolation in float32) -> registers inserted after cls (no pos-embed) -> blocks -> LayerNorm
(eps 1e-6); the aggregator uses the patch tokens.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .config import DinoV2Config
from .dinov3 import _PatchEmbed
from .layers import Block


class DinoV2(nn.Module):
    def __init__(self, cfg: DinoV2Config, patch_size: int, embed_dim: int, num_register_tokens: int) -> None:
        super().__init__()
        self.patch_size = patch_size
        self.cfg = cfg
        self.num_register_tokens = num_register_tokens
        grid = cfg.img_size // patch_size
        self.cls_token = nn.Parameter(torch.zeros(1, 1, embed_dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + grid * grid, embed_dim))
        if num_register_tokens > 0:
            self.register_tokens = nn.Parameter(torch.zeros(1, num_register_tokens, embed_dim))
        self.mask_token = nn.Parameter(torch.zeros(1, embed_dim))
        self.patch_embed = _PatchEmbed(patch_size, embed_dim)
        self.blocks = nn.ModuleList(
            Block(
                embed_dim,
                cfg.num_heads,
                mlp_ratio=cfg.mlp_ratio,
                norm_eps=cfg.norm_eps,
                qkv_bias=cfg.qkv_bias,
                proj_bias=cfg.proj_bias,
                ffn_bias=cfg.ffn_bias,
                layerscale=cfg.layerscale,
            )
            for _ in range(cfg.depth)
        )
        self.norm = nn.LayerNorm(embed_dim, eps=cfg.norm_eps)

    def interpolated_pos_embed(self, H: int, W: int) -> Tensor:
        """pos_embed for an H x W image: [1, 1 + (H/p)*(W/p), C], in the pos_embed's dtype."""
        h, w = H // self.patch_size, W // self.patch_size
        n_pos = self.pos_embed.shape[1] - 1
        if h * w == n_pos and H == W:
            return self.pos_embed
        pos = self.pos_embed.float()
        M = int(math.sqrt(n_pos))
        if M * M != n_pos:
            raise ValueError(f"pos_embed has {n_pos} patch entries, not a square grid")
        patch = pos[:, 1:].reshape(1, M, M, -1).permute(0, 3, 1, 2)
        if self.cfg.interpolate_offset:
            scale = ((h + self.cfg.interpolate_offset) / M, (w + self.cfg.interpolate_offset) / M)
            patch = F.interpolate(patch, scale_factor=scale, mode="bicubic", antialias=self.cfg.interpolate_antialias)
        else:
            patch = F.interpolate(patch, size=(h, w), mode="bicubic", antialias=self.cfg.interpolate_antialias)
        patch = patch.permute(0, 2, 3, 1).reshape(1, h * w, -1)
        return torch.cat([pos[:, :1], patch], dim=1).to(self.pos_embed.dtype)

    def forward(self, images: Tensor) -> Tensor:
        """images: [N, 3, H, W] (ImageNet-normalised) -> patch tokens [N, (H/p)*(W/p), C]."""
        N, _, H, W = images.shape
        x = self.patch_embed(images)
        x = torch.cat([self.cls_token.expand(N, -1, -1), x], dim=1)
        x = x + self.interpolated_pos_embed(H, W)
        if self.num_register_tokens > 0:
            x = torch.cat([x[:, :1], self.register_tokens.expand(N, -1, -1), x[:, 1:]], dim=1)
        for blk in self.blocks:
            x = blk(x)
        return self.norm(x)[:, 1 + self.num_register_tokens :]
