"""The per-orientation-bin dense-SIFT implementation that `DenseSift` replaced (commit f3e4ee3), kept verbatim as
the reference the vectorised descriptor is tested against (tests/plugins/ibvs/test_ibvs_descriptor.py)."""

from __future__ import annotations

import cv2
import numpy as np
from vgmvs_ibvs.config import DenseSiftConfig
from vgmvs_ibvs.descriptors import l2_normalise

N_BINS = 8


def dense_sift_reference_one(rgb: np.ndarray, config: DenseSiftConfig) -> np.ndarray:
    p = config.patch
    h, w = rgb.shape[:2]
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    gray = cv2.GaussianBlur(gray, (0, 0), 0.8)
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=1)
    mag = np.sqrt(gx * gx + gy * gy)
    ori = (np.arctan2(gy, gx) % (2 * np.pi)) * (N_BINS / (2 * np.pi))
    b0 = np.floor(ori).astype(np.int32) % N_BINS
    frac = (ori - np.floor(ori)).astype(np.float32)
    cell = max(1, int(round(config.support * p / 4)))
    gh, gw = h // p, w // p
    cy = (np.arange(gh) + 0.5) * p - 0.5
    cx = (np.arange(gw) + 0.5) * p - 0.5
    offs = (np.arange(4) - 1.5) * cell
    ys = np.clip(np.rint(cy[:, None] + offs[None]), 0, h - 1).astype(int)  # (gh, 4)
    xs = np.clip(np.rint(cx[:, None] + offs[None]), 0, w - 1).astype(int)  # (gw, 4)
    out = np.empty((gh, gw, 4, 4, N_BINS), np.float32)
    for b in range(N_BINS):
        m = mag * ((b0 == b) * (1 - frac) + (((b0 + 1) % N_BINS) == b) * frac)
        m = cv2.blur(cv2.blur(m, (cell, cell)), (cell, cell))  # triangular pooling over one cell
        np.maximum(m, 0.0, out=m)  # running-sum box filters leave tiny negatives
        out[..., b] = m[ys[:, None, :, None], xs[None, :, None, :]]
    d = out.reshape(gh, gw, -1)
    contrast = d.sum(axis=-1) / 16.0  # ~ mean gradient magnitude around the patch centre
    d = np.minimum(l2_normalise(d), 0.2)
    d = l2_normalise(d)
    if config.root_sift:
        d = l2_normalise(np.sqrt(d / np.maximum(d.sum(axis=-1, keepdims=True), 1e-8)))
    d[contrast < config.min_contrast] = 0.0
    return d


def dense_sift_reference(images: np.ndarray, config: DenseSiftConfig) -> np.ndarray:
    return np.stack([dense_sift_reference_one(img, config) for img in images]).astype(np.float32)
