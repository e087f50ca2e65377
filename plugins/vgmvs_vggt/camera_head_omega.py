"""VGGT-Ω camera head: one pass of a transformer trunk over the camera+register tokens of all frames.

token_norm over the 1+R special tokens of the last aggregator layer -> trunk (no RoPE) on [B, S*(1+R), 2C]
-> trunk_norm on token 0 of each frame -> Linear(2C, C) -> GELU -> Linear(C, 9) -> activation
(t, q linear; fov = relu(x) + fov_min).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .config import OmegaCameraHeadConfig
from .layers import Block


class OmegaCameraHead(nn.Module):
    def __init__(self, cfg: OmegaCameraHeadConfig, dim_in: int, patch_token_start: int) -> None:
        super().__init__()
        self.patch_token_start = patch_token_start
        self.fov_min = cfg.fov_min
        self.token_norm = nn.LayerNorm(dim_in, eps=cfg.norm_eps)
        self.trunk = nn.ModuleList(
            Block(dim_in, cfg.num_heads, mlp_ratio=cfg.ffn_ratio, norm_eps=cfg.norm_eps, mask_k_bias=cfg.mask_k_bias)
            for _ in range(cfg.trunk_depth)
        )
        self.trunk_norm = nn.LayerNorm(dim_in, eps=cfg.norm_eps)
        self.camera_branch = nn.Sequential(
            nn.Linear(dim_in, dim_in // 2), nn.GELU(), nn.Linear(dim_in // 2, 9)
        )

    def forward(self, tokens_list: list[Tensor | None]) -> Tensor:
        """Aggregated token list -> pose encoding [B, S, 9] (float32)."""
        tokens = tokens_list[-1]
        if tokens is None:
            raise ValueError("the aggregator did not output its last layer, which the camera head needs")
        B, S = tokens.shape[:2]
        P = self.patch_token_start
        x = self.token_norm(tokens[:, :, :P].to(self.token_norm.weight.dtype)).reshape(B, S * P, -1)
        for blk in self.trunk:
            x = blk(x)
        cam = self.trunk_norm(x.reshape(B, S, P, -1)[:, :, 0])
        raw = self.camera_branch(cam)
        return torch.cat([raw[..., :7], F.relu(raw[..., 7:]) + self.fov_min], dim=-1)
