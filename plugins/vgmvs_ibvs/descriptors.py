"""Dense patch-descriptor backends for ART-VS: one L2-normalised descriptor per p x p patch of the input.

- ``dinov2``: DINOv2 ViT patch tokens (last layer, after the final LayerNorm), from a local official checkpoint.
- ``dense_sift``: weight-free stand-in, OpenCV SIFT computed at every patch centre. Results made with it are
  labelled ``dense_sift (weight-free)``: it is NOT ART-VS with DINOv2.
"""

from __future__ import annotations

import abc

import numpy as np

from vgmvs_ibvs.config import DenseSiftConfig, Dinov2Config


class DenseDescriptor(abc.ABC):
    """images (B, h, w, 3) uint8 RGB, h and w multiples of ``patch`` -> (B, h/p, w/p, C) float32, unit norm."""

    patch: int
    label: str

    @abc.abstractmethod
    def describe(self, images: np.ndarray) -> np.ndarray: ...

    def _check(self, images: np.ndarray) -> np.ndarray:
        images = np.asarray(images)
        if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
            raise ValueError(f"descriptor input must be (B, h, w, 3) uint8, got {images.shape} {images.dtype}")
        if images.shape[1] % self.patch or images.shape[2] % self.patch:
            raise ValueError(f"image size {images.shape[1:3]} is not a multiple of the patch size {self.patch}")
        return images


def l2_normalise(x: np.ndarray, eps: float = 1e-8) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), eps)


class DenseSift(DenseDescriptor):
    """Dense SIFT (the vlfeat DSIFT layout): 4 x 4 spatial cells x 8 orientation bins at every patch centre.

    Gradient orientations are soft-binned, each orientation map is pooled over cells of ``support * patch / 4``
    pixels (triangular weights, two box filters), sampled at the 16 cell centres around each patch centre,
    then normalised as SIFT (L2, clip 0.2, L2), optionally RootSIFT. Upright (no orientation assignment),
    like the ViT patch tokens it stands in for. Patches whose mean gradient magnitude is below
    ``min_contrast`` get a zero descriptor (cosine 0 with everything), so they never match.
    """

    N_BINS = 8

    def __init__(self, config: DenseSiftConfig) -> None:
        import cv2

        self.config = config
        self.patch = config.patch
        self.label = "dense_sift (weight-free; not ART-VS with DINOv2)"
        self._cv2 = cv2

    def _one(self, rgb: np.ndarray) -> np.ndarray:
        cv2, p = self._cv2, self.patch
        h, w = rgb.shape[:2]
        gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
        gray = cv2.GaussianBlur(gray, (0, 0), 0.8)
        gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=1)
        gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=1)
        mag = np.sqrt(gx * gx + gy * gy)
        ori = (np.arctan2(gy, gx) % (2 * np.pi)) * (self.N_BINS / (2 * np.pi))
        b0 = np.floor(ori).astype(np.int32) % self.N_BINS
        frac = (ori - np.floor(ori)).astype(np.float32)
        cell = max(1, int(round(self.config.support * p / 4)))
        gh, gw = h // p, w // p
        cy = (np.arange(gh) + 0.5) * p - 0.5
        cx = (np.arange(gw) + 0.5) * p - 0.5
        offs = (np.arange(4) - 1.5) * cell
        ys = np.clip(np.rint(cy[:, None] + offs[None]), 0, h - 1).astype(int)  # (gh, 4)
        xs = np.clip(np.rint(cx[:, None] + offs[None]), 0, w - 1).astype(int)  # (gw, 4)
        out = np.empty((gh, gw, 4, 4, self.N_BINS), np.float32)
        for b in range(self.N_BINS):
            m = mag * ((b0 == b) * (1 - frac) + (((b0 + 1) % self.N_BINS) == b) * frac)
            m = cv2.blur(cv2.blur(m, (cell, cell)), (cell, cell))  # triangular pooling over one cell
            np.maximum(m, 0.0, out=m)  # running-sum box filters leave tiny negatives
            out[..., b] = m[ys[:, None, :, None], xs[None, :, None, :]]
        d = out.reshape(gh, gw, -1)
        contrast = d.sum(axis=-1) / 16.0  # ~ mean gradient magnitude around the patch centre
        d = np.minimum(l2_normalise(d), 0.2)
        d = l2_normalise(d)
        if self.config.root_sift:
            d = l2_normalise(np.sqrt(d / np.maximum(d.sum(axis=-1, keepdims=True), 1e-8)))
        d[contrast < self.config.min_contrast] = 0.0  # flat patches: normalising would turn noise into a match
        return d

    def describe(self, images: np.ndarray) -> np.ndarray:
        images = self._check(images)
        return np.stack([self._one(img) for img in images]).astype(np.float32)


class Dinov2Dense(DenseDescriptor):
    MEAN = (0.485, 0.456, 0.406)  # ImageNet normalisation used by DINOv2
    STD = (0.229, 0.224, 0.225)

    def __init__(self, config: Dinov2Config, model=None) -> None:
        import torch

        from vgmvs_ibvs.dinov2_backbone import PATCH, load_dinov2

        self.config = config
        self.patch = PATCH
        self.label = f"dinov2_{config.arch}"
        self._torch = torch
        self.device = torch.device(config.device)
        self.dtype = torch.float16 if config.half else torch.float32
        self.model = (model if model is not None else load_dinov2(config.checkpoint, config.arch)).eval()
        self.model.to(self.device, self.dtype)
        self._mean = torch.tensor(self.MEAN, device=self.device).view(1, 3, 1, 1)
        self._std = torch.tensor(self.STD, device=self.device).view(1, 3, 1, 1)

    def describe(self, images: np.ndarray) -> np.ndarray:
        images = self._check(images)
        torch, p = self._torch, self.patch
        B, h, w = images.shape[:3]
        with torch.inference_mode():
            x = torch.from_numpy(np.ascontiguousarray(images)).to(self.device).permute(0, 3, 1, 2).float() / 255.0
            x = ((x - self._mean) / self._std).to(self.dtype)
            tokens = self.model(x).float()
            tokens = torch.nn.functional.normalize(tokens, dim=-1)
        return tokens.reshape(B, h // p, w // p, -1).cpu().numpy()


def make_descriptor(config: DenseSiftConfig | Dinov2Config) -> DenseDescriptor:
    if config.type == "dense_sift":
        return DenseSift(config)
    if config.type == "dinov2":
        return Dinov2Dense(config)
    raise ValueError(f"unknown descriptor type {config.type!r}; choose dense_sift or dinov2")
