"""Photometric augmentation of training images (paper Sec. III-D): brightness, contrast, saturation, gamma, then
Gaussian blur, in that order, on a batch of float images [M, 3, H, W] in [0, 1].

Parameters are drawn with numpy from the caller's generator (``draw_params``) for the whole global batch, so
every DDP rank draws the same numbers and applies its own slice: a run's result does not depend on how many
processes share it. ``apply`` is vectorised (one grouped convolution for all blur kernels).
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from vgmvs_adapters.finetune_config import AugmentConfig

# ITU-R BT.601 luma weights for the grey image of saturation and contrast
_LUMA = (0.299, 0.587, 0.114)


def draw_params(cfg: AugmentConfig, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 5) float64: brightness, contrast, saturation, gamma factors and blur sigma (0: no blur)."""

    def factor(x: float) -> np.ndarray:
        return rng.uniform(1.0 - x, 1.0 + x, n)

    out = np.stack([factor(cfg.brightness), factor(cfg.contrast), factor(cfg.saturation), factor(cfg.gamma),
                    rng.uniform(*cfg.blur_sigma, n)], axis=1)
    out[rng.random(n) >= cfg.blur_prob, 4] = 0.0
    return out


def _grey(x: Tensor) -> Tensor:
    w = torch.tensor(_LUMA, dtype=x.dtype, device=x.device).view(1, 3, 1, 1)
    return (x * w).sum(1, keepdim=True)


def _blur(x: Tensor, sigma: Tensor) -> Tensor:
    """Separable Gaussian blur with one sigma per image (0 = unchanged)."""
    M, C, H, W = x.shape
    s_max = float(sigma.max())
    if s_max <= 0:
        return x
    r = max(1, math.ceil(3.0 * s_max))
    k = torch.arange(-r, r + 1, dtype=x.dtype, device=x.device)
    s = sigma.to(x.dtype).clamp_min(1e-6)[:, None]
    g = torch.exp(-0.5 * (k[None] / s) ** 2)
    g = g / g.sum(1, keepdim=True)
    ident = (k == 0).to(x.dtype)[None].expand(M, -1)
    g = torch.where((sigma > 0)[:, None].to(x.device), g, ident)  # sigma 0: a delta kernel
    g = g.repeat_interleave(C, dim=0)  # [M*C, 2r+1]
    y = x.reshape(1, M * C, H, W)
    y = F.conv2d(F.pad(y, (r, r, 0, 0), mode="replicate"), g[:, None, None, :], groups=M * C)
    y = F.conv2d(F.pad(y, (0, 0, r, r), mode="replicate"), g[:, None, :, None], groups=M * C)
    return y.reshape(M, C, H, W)


def apply(x: Tensor, params: np.ndarray) -> Tensor:
    """Augment images x [M, 3, H, W] in [0, 1] with ``draw_params`` rows (one per image)."""
    p = torch.as_tensor(params, dtype=x.dtype, device=x.device)
    b, c, s, g, sigma = (p[:, i].view(-1, 1, 1, 1) for i in range(5))
    x = (x * b).clamp(0, 1)
    mean = _grey(x).mean(dim=(2, 3), keepdim=True)
    x = ((x - mean) * c + mean).clamp(0, 1)
    grey = _grey(x)
    x = ((x - grey) * s + grey).clamp(0, 1)
    x = x.clamp_min(1e-6) ** g
    return _blur(x, sigma.view(-1)).clamp(0, 1)
