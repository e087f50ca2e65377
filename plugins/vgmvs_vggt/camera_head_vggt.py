"""VGGT camera head: iterative refinement of the pose encoding with AdaLN-modulated camera tokens.

token_norm on token 0 of each frame; for k in range(num_iterations): the input is embed_pose(empty_pose_tokens)
at k = 0, else embed_pose(previous raw, un-activated accumulated encoding, detached); shift, scale, gate =
poseLN_modulation(input).chunk(3) (SiLU -> Linear); x = gate * (adaln_norm(tokens) * (1 + scale) + shift) +
tokens; trunk (no RoPE) over the S camera tokens; raw += pose_branch(trunk_norm(x)); output activate(raw)
(t, q linear; fov = relu(x) + fov_min).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .config import VggtCameraHeadConfig
from .layers import Block, Mlp


class VggtCameraHead(nn.Module):
    def __init__(self, cfg: VggtCameraHeadConfig, dim_in: int) -> None:
        super().__init__()
        self.num_iterations = cfg.num_iterations
        self.fov_min = cfg.fov_min
        self.empty_pose_tokens = nn.Parameter(torch.zeros(1, 1, 9))
        self.trunk = nn.Sequential(
            *(
                Block(dim_in, cfg.num_heads, mlp_ratio=cfg.mlp_ratio, norm_eps=cfg.norm_eps)
                for _ in range(cfg.trunk_depth)
            )
        )
        self.token_norm = nn.LayerNorm(dim_in, eps=cfg.norm_eps)
        self.trunk_norm = nn.LayerNorm(dim_in, eps=cfg.norm_eps)
        self.embed_pose = nn.Linear(9, dim_in)
        self.poseLN_modulation = nn.Sequential(nn.SiLU(), nn.Linear(dim_in, 3 * dim_in))
        self.adaln_norm = nn.LayerNorm(dim_in, elementwise_affine=False, eps=cfg.adaln_eps)
        self.pose_branch = Mlp(dim_in, dim_in // 2, 9)

    def activate(self, raw: Tensor) -> Tensor:
        return torch.cat([raw[..., :7], F.relu(raw[..., 7:]) + self.fov_min], dim=-1)

    def forward_all(self, tokens_list: list[Tensor | None]) -> list[Tensor]:
        """Activated pose encodings [B, S, 9] of every iteration (the last one is the prediction)."""
        tokens = tokens_list[-1]
        if tokens is None:
            raise ValueError("the aggregator did not output its last layer, which the camera head needs")
        B, S = tokens.shape[:2]
        pose_tokens = self.token_norm(tokens[:, :, 0].to(self.token_norm.weight.dtype))
        raw: Tensor | None = None
        out = []
        for _ in range(self.num_iterations):
            inp = self.embed_pose(self.empty_pose_tokens.expand(B, S, -1) if raw is None else raw.detach())
            shift, scale, gate = self.poseLN_modulation(inp).chunk(3, dim=-1)
            x = gate * (self.adaln_norm(pose_tokens) * (1 + scale) + shift) + pose_tokens
            delta = self.pose_branch(self.trunk_norm(self.trunk(x)))
            raw = delta if raw is None else raw + delta
            out.append(self.activate(raw))
        return out

    def forward(self, tokens_list: list[Tensor | None]) -> Tensor:
        return self.forward_all(tokens_list)[-1]
