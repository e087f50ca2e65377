"""DPT-style dense heads.

* :class:`OmegaDenseHead` — VGGT-Ω depth head (runs; checked against the golden fixture). Never built by the
  estimator; only ``build_model(..., enable_depth=True)`` builds it.
* :class:`VggtDptWeights` and :class:`VggtTrackWeights` — VGGT's point/depth/track heads as *weights only*
  (same module tree, names and shapes as upstream, no forward), so the full official VGGT state dict loads
  with ``strict=True``. Not executed and not verified numerically.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .config import OmegaDenseHeadConfig, VggtDenseHeadsConfig


def _uv_grid(width: int, height: int, aspect_ratio: float, dtype: torch.dtype, device: torch.device) -> Tensor:
    """[height, width, 2] UV coordinates spanning the image plane normalised by its diagonal."""
    diag = (aspect_ratio**2 + 1.0) ** 0.5
    span_x, span_y = aspect_ratio / diag, 1.0 / diag
    xs = torch.linspace(-span_x * (width - 1) / width, span_x * (width - 1) / width, steps=width, dtype=dtype,
                        device=device)
    ys = torch.linspace(-span_y * (height - 1) / height, span_y * (height - 1) / height, steps=height,
                        dtype=dtype, device=device)
    uu, vv = torch.meshgrid(xs, ys, indexing="xy")
    return torch.stack((uu, vv), dim=-1)


def _sincos_1d(dim: int, pos: Tensor, omega_0: float) -> Tensor:
    omega = torch.arange(dim // 2, dtype=torch.float64, device=pos.device)
    omega /= dim / 2.0
    omega = 1.0 / omega_0**omega
    out = pos.reshape(-1).to(torch.float64)[:, None] * omega[None, :]
    return torch.cat([torch.sin(out), torch.cos(out)], dim=1).float()


def _uv_embed(grid: Tensor, dim: int, omega_0: float) -> Tensor:
    H, W, _ = grid.shape
    flat = grid.reshape(-1, 2)
    emb = torch.cat([_sincos_1d(dim // 2, flat[:, 0], omega_0), _sincos_1d(dim // 2, flat[:, 1], omega_0)], dim=-1)
    return emb.view(H, W, dim)


class ResidualConvUnit(nn.Module):
    def __init__(self, features: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(features, features, 3, padding=1)
        self.conv2 = nn.Conv2d(features, features, 3, padding=1)

    def forward(self, x: Tensor) -> Tensor:
        return self.conv2(F.relu(self.conv1(F.relu(x)))) + x


class FusionBlock(nn.Module):
    def __init__(self, features: int, has_residual: bool = True) -> None:
        super().__init__()
        self.out_conv = nn.Conv2d(features, features, 1)
        self.has_residual = has_residual
        if has_residual:
            self.resConfUnit1 = ResidualConvUnit(features)
        self.resConfUnit2 = ResidualConvUnit(features)

    def forward(self, x: Tensor, residual: Tensor | None = None, size: tuple[int, int] | None = None) -> Tensor:
        if self.has_residual:
            x = x + self.resConfUnit1(residual)
        x = self.resConfUnit2(x)
        if size is not None and tuple(x.shape[-2:]) != tuple(size):
            x = F.interpolate(x, size=size, mode="bilinear", align_corners=True)
        return self.out_conv(x)


def _resize_layers(out_channels: tuple[int, ...]) -> nn.ModuleList:
    c = out_channels
    return nn.ModuleList([
        nn.ConvTranspose2d(c[0], c[0], 4, stride=4),
        nn.ConvTranspose2d(c[1], c[1], 2, stride=2),
        nn.Identity(),
        nn.Conv2d(c[3], c[3], 3, stride=2, padding=1),
    ])


def _scratch(out_channels: tuple[int, ...], features: int) -> nn.Module:
    s = nn.Module()
    for i, c in enumerate(out_channels, start=1):
        setattr(s, f"layer{i}_rn", nn.Conv2d(c, features, 3, padding=1, bias=False))
    s.refinenet1 = FusionBlock(features)
    s.refinenet2 = FusionBlock(features)
    s.refinenet3 = FusionBlock(features)
    s.refinenet4 = FusionBlock(features, has_residual=False)
    return s


class OmegaDenseHead(nn.Module):
    """VGGT-Ω depth head: depth [B, S, H, W, 1] = exp(.), depth_conf [B, S, H, W] = 1 + exp(.)."""

    def __init__(self, cfg: OmegaDenseHeadConfig, dim_in: int, patch_size: int, patch_token_start: int) -> None:
        super().__init__()
        if patch_size % 4:
            raise ValueError(f"the dense head needs a patch size divisible by 4, got {patch_size}")
        self.cfg = cfg
        self.patch_size = patch_size
        self.patch_token_start = patch_token_start
        self.shuffle = patch_size // 4
        self.norm = nn.LayerNorm(dim_in, eps=cfg.norm_eps)
        self.projects = nn.ModuleList(nn.Conv2d(dim_in, oc, 1) for oc in cfg.out_channels)
        self.resize_layers = _resize_layers(cfg.out_channels)
        self.scratch = _scratch(cfg.out_channels, cfg.features)
        self.proj = nn.Conv2d(cfg.features, self.shuffle**2, 1)
        self.proj_conf = nn.Conv2d(cfg.features, self.shuffle**2, 1)

    def _pos(self, x: Tensor, width: int, height: int) -> Tensor:
        grid = _uv_grid(x.shape[-1], x.shape[-2], width / height, x.dtype, x.device)
        emb = _uv_embed(grid, x.shape[1], self.cfg.pos_embed_omega_0) * self.cfg.pos_embed_ratio
        return x + emb.permute(2, 0, 1)[None]

    def forward(self, tokens_list: list[Tensor | None], image_hw: tuple[int, int]) -> tuple[Tensor, Tensor]:
        S = next(t for t in tokens_list if t is not None).shape[1]
        chunk = self.cfg.frames_chunk_size or S
        parts = [self._forward_frames(tokens_list, image_hw, s, min(s + chunk, S)) for s in range(0, S, chunk)]
        return torch.cat([p[0] for p in parts], dim=1), torch.cat([p[1] for p in parts], dim=1)

    def _forward_frames(self, tokens_list, image_hw, s0: int, s1: int) -> tuple[Tensor, Tensor]:
        H, W = image_hw
        h, w = H // self.patch_size, W // self.patch_size
        feats = []
        for fi, li in enumerate(self.cfg.intermediate_layer_idx):
            x = tokens_list[li]
            if x is None:
                raise ValueError(f"the aggregator did not cache layer {li}, which the dense head needs")
            x = x[:, s0:s1, self.patch_token_start :].float()
            B, S = x.shape[:2]
            x = self.norm(x.reshape(B * S, -1, x.shape[-1]))
            x = x.permute(0, 2, 1).reshape(B * S, -1, h, w)
            x = self._pos(self.projects[fi](x), W, H)
            feats.append(self.resize_layers[fi](x))
        sc = self.scratch
        l1, l2, l3, l4 = (getattr(sc, f"layer{i}_rn")(f) for i, f in enumerate(feats, start=1))
        out = sc.refinenet4(l4, size=l3.shape[2:])
        out = sc.refinenet3(out, l3, size=l2.shape[2:])
        out = sc.refinenet2(out, l2, size=l1.shape[2:])
        out = sc.refinenet1(out, l1, size=l1.shape[2:])
        out = self._pos(out, W, H)
        depth = torch.exp(F.pixel_shuffle(self.proj(out), self.shuffle).permute(0, 2, 3, 1))
        conf = 1.0 + torch.exp(F.pixel_shuffle(self.proj_conf(out), self.shuffle).permute(0, 2, 3, 1).squeeze(-1))
        return depth.view(B, S, *depth.shape[1:]), conf.view(B, S, *conf.shape[1:])


class _NoForward(nn.Module):
    def forward(self, *args, **kwargs):  # noqa: ARG002
        raise NotImplementedError(
            f"{type(self).__name__} holds the official weights only (strict loading); it is not executed by vgmvs"
        )


class VggtDptWeights(_NoForward):
    """VGGT DPTHead parameter tree (point/depth heads; ``feature_only`` for the track feature extractor)."""

    def __init__(self, dim_in: int, features: int, out_channels: tuple[int, ...], output_dim: int | None) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim_in)
        self.projects = nn.ModuleList(nn.Conv2d(dim_in, oc, 1) for oc in out_channels)
        self.resize_layers = _resize_layers(out_channels)
        self.scratch = _scratch(out_channels, features)
        if output_dim is None:
            self.scratch.output_conv1 = nn.Conv2d(features, features, 3, padding=1)
        else:
            self.scratch.output_conv1 = nn.Conv2d(features, features // 2, 3, padding=1)
            self.scratch.output_conv2 = nn.Sequential(
                nn.Conv2d(features // 2, 32, 3, padding=1), nn.ReLU(), nn.Conv2d(32, output_dim, 1)
            )


class _AttnBlockWeights(nn.Module):
    def __init__(self, dim: int, mlp_ratio: float, cross: bool) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        if cross:
            self.norm_context = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        attn = nn.MultiheadAttention(dim, 8, batch_first=True)
        if cross:
            self.cross_attn = attn
        else:
            self.attn = attn
        from .layers import Mlp

        self.mlp = Mlp(dim, int(dim * mlp_ratio))


class VggtTrackWeights(_NoForward):
    """VGGT TrackHead parameter tree (feature extractor + tracker with its update transformer)."""

    def __init__(self, cfg: VggtDenseHeadsConfig, dim_in: int) -> None:
        super().__init__()
        f, L = cfg.track_features, cfg.track_latent_dim
        self.feature_extractor = VggtDptWeights(dim_in, f, cfg.out_channels, None)
        tr = nn.Module()
        corr_dim = cfg.track_corr_levels * (2 * cfg.track_corr_radius + 1) ** 2
        in_dim = L + 4
        tr.query_ref_token = nn.Parameter(torch.zeros(1, 2, in_dim))
        from .layers import Mlp

        tr.corr_mlp = Mlp(corr_dim, L, f)
        uf = nn.Module()
        uf.virual_tracks = nn.Parameter(torch.zeros(1, cfg.track_num_virtual, 1, L))  # sic: upstream spelling
        uf.input_norm = nn.LayerNorm(in_dim)
        uf.input_transform = nn.Linear(in_dim, L)
        uf.output_norm = nn.LayerNorm(L)
        uf.flow_head = nn.Linear(L, f + 2)
        uf.time_blocks = nn.ModuleList(_AttnBlockWeights(L, cfg.track_mlp_ratio, False) for _ in range(cfg.track_depth))
        uf.space_virtual_blocks = nn.ModuleList(
            _AttnBlockWeights(L, cfg.track_mlp_ratio, False) for _ in range(cfg.track_depth)
        )
        uf.space_point2virtual_blocks = nn.ModuleList(
            _AttnBlockWeights(L, cfg.track_mlp_ratio, True) for _ in range(cfg.track_depth)
        )
        uf.space_virtual2point_blocks = nn.ModuleList(
            _AttnBlockWeights(L, cfg.track_mlp_ratio, True) for _ in range(cfg.track_depth)
        )
        tr.updateformer = uf
        tr.fmap_norm = nn.LayerNorm(f)
        tr.ffeat_norm = nn.LayerNorm(f)
        tr.ffeat_updater = nn.Sequential(nn.Linear(f, f), nn.GELU())
        tr.vis_predictor = nn.Sequential(nn.Linear(f, 1))
        tr.conf_predictor = nn.Sequential(nn.Linear(f, 1))
        self.tracker = tr
