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


def _reflect101(j: int, n: int) -> int:
    """OpenCV's BORDER_REFLECT_101 (the default border of cv2.blur): ... 2 1 | 0 1 2 ... n-1 | n-2 ..."""
    if n == 1:
        return 0
    while j < 0 or j >= n:
        j = -j if j < 0 else 2 * (n - 1) - j
    return j


def box_matrix(n: int, k: int) -> np.ndarray:
    """(n, n) float64 matrix of cv2.blur's 1-D normalised box filter of width k (anchor k // 2, REFLECT_101)."""
    B = np.zeros((n, n))
    a = k // 2
    for i in range(n):
        for t in range(k):
            B[i, _reflect101(i - a + t, n)] += 1.0 / k
    return B


def _band(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense (R, n) rows with few nonzeros -> (indices (R, K), weights (R, K) float32), zero-padded."""
    K = max(1, int(np.max(np.count_nonzero(rows, axis=1))))
    idx = np.zeros((len(rows), K), np.intp)
    wts = np.zeros((len(rows), K), np.float32)
    for r, row in enumerate(rows):
        nz = np.flatnonzero(row)
        idx[r, :len(nz)] = nz
        wts[r, :len(nz)] = row[nz]
    return idx, wts


def atan2_0_2pi(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """float32 atan2(y, x) mapped to [0, 2 pi] like ``np.arctan2(y, x) % (2 pi)``, to ~2e-7 rad, ~4x faster here.

    Octant reduction to t = min/max in [0, 1], then t > tan(pi/8) -> pi/4 + atan((t - 1) / (t + 1)), and the
    Cephes atanf polynomial on |t| <= tan(pi/8). atan2(+-0, +-0) = 0 (numpy gives pi for x = -0.0; a zero
    gradient has zero magnitude, so its bin does not matter).
    """
    ax, ay = np.abs(x), np.abs(y)
    hi = np.maximum(ax, ay)
    lo = np.minimum(ax, ay)
    t = lo / np.where(hi > 0, hi, np.float32(1.0))
    big = t > np.float32(0.41421356)
    t = np.where(big, (t - 1) / (t + 1), t)
    z = t * t
    a = (((np.float32(8.05374449538e-2) * z - np.float32(1.38776856032e-1)) * z + np.float32(1.99777106478e-1)) * z
         - np.float32(3.33329491539e-1)) * z * t + t
    a += np.where(big, np.float32(np.pi / 4), np.float32(0.0))
    a = np.where(ay > ax, np.float32(np.pi / 2) - a, a)
    a = np.where(x < 0, np.float32(np.pi) - a, a)
    return np.where(y < 0, np.float32(2 * np.pi) - a, a)  # -0.0 in y counts as positive, as arctan2 % 2 pi does


class _Pooling:
    """Triangular pooling (two cv2.blur box passes) sampled at the descriptor's cell centres, as sparse weights.

    blur(blur(m)) sampled at rows ys and columns xs is A_y m A_x^T with A = (B @ B)[samples] (B: ``box_matrix``);
    each row of A has at most 2k - 1 nonzeros, so it is applied as k-banded gathers on the unique sample rows and
    columns only (neighbouring patches share sample positions).
    """

    def __init__(self, h: int, w: int, patch: int, cell: int) -> None:
        gh, gw = h // patch, w // patch
        cy = (np.arange(gh) + 0.5) * patch - 0.5
        cx = (np.arange(gw) + 0.5) * patch - 0.5
        offs = (np.arange(4) - 1.5) * cell
        ys = np.clip(np.rint(cy[:, None] + offs[None]), 0, h - 1).astype(int)  # (gh, 4)
        xs = np.clip(np.rint(cx[:, None] + offs[None]), 0, w - 1).astype(int)  # (gw, 4)
        uy, self.inv_y = np.unique(ys.ravel(), return_inverse=True)
        ux, self.inv_x = np.unique(xs.ravel(), return_inverse=True)
        By, Bx = box_matrix(h, cell), box_matrix(w, cell)
        self.iy, self.wy = _band((By @ By)[uy])
        self.ix, self.wx = _band((Bx @ Bx)[ux])
        self.gh, self.gw = gh, gw

    def __call__(self, M: np.ndarray) -> np.ndarray:
        """(B, h, w, C) float32 -> (B, gh, gw, 4, 4, C): the pooled maps at the 4 x 4 cell centres of each patch."""
        T = self.wy[None, :, 0, None, None] * M[:, self.iy[:, 0]]
        for k in range(1, self.iy.shape[1]):
            T += self.wy[None, :, k, None, None] * M[:, self.iy[:, k]]
        R = self.wx[None, None, :, 0, None] * T[:, :, self.ix[:, 0]]
        for k in range(1, self.ix.shape[1]):
            R += self.wx[None, None, :, k, None] * T[:, :, self.ix[:, k]]
        R = R[:, self.inv_y][:, :, self.inv_x]  # (B, gh*4, gw*4, C)
        B, C = len(M), M.shape[-1]
        return R.reshape(B, self.gh, 4, self.gw, 4, C).transpose(0, 1, 3, 2, 4, 5)


class DenseSift(DenseDescriptor):
    """Dense SIFT (the vlfeat DSIFT layout): 4 x 4 spatial cells x 8 orientation bins at every patch centre.

    Gradient orientations are soft-binned, each orientation map is pooled over cells of ``support * patch / 4``
    pixels (triangular weights, two box filters), sampled at the 16 cell centres around each patch centre,
    then normalised as SIFT (L2, clip 0.2, L2), optionally RootSIFT. Upright (no orientation assignment),
    like the ViT patch tokens it stands in for. Patches whose mean gradient magnitude is below
    ``min_contrast`` get a zero descriptor (cosine 0 with everything), so they never match.

    Vectorised over the batch: the 8 orientation maps are written by a scatter (each pixel feeds two bins), and
    the two box filters are evaluated only at the sampled cell centres (``_Pooling``); this equals the
    per-bin cv2.blur implementation it replaced to float rounding (tests/plugins/ibvs/test_ibvs_descriptor.py).
    """

    N_BINS = 8  # a power of two (bin wrap-around by bit mask)

    def __init__(self, config: DenseSiftConfig) -> None:
        import cv2

        self.config = config
        self.patch = config.patch
        self.cell = max(1, int(round(config.support * config.patch / 4)))
        self.label = "dense_sift (weight-free; not ART-VS with DINOv2)"
        self._cv2 = cv2
        self._pooling: dict[tuple[int, int], _Pooling] = {}
        self._buffers: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray]] = {}  # bin maps, flat offsets

    def _gradients(self, images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cv2 = self._cv2
        B, h, w = images.shape[:3]
        gx = np.empty((B, h, w), np.float32)
        gy = np.empty((B, h, w), np.float32)
        for i, rgb in enumerate(images):
            gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
            gray = cv2.GaussianBlur(gray, (0, 0), 0.8)
            cv2.Sobel(gray, cv2.CV_32F, 1, 0, dst=gx[i], ksize=1)
            cv2.Sobel(gray, cv2.CV_32F, 0, 1, dst=gy[i], ksize=1)
        return gx, gy

    def describe(self, images: np.ndarray) -> np.ndarray:
        images = self._check(images)
        B, h, w = images.shape[:3]
        nb = self.N_BINS
        pool = self._pooling.get((h, w))
        if pool is None:
            pool = self._pooling[(h, w)] = _Pooling(h, w, self.patch, self.cell)
        if (B, h, w) not in self._buffers:  # reused: a fresh 6 MB buffer per call costs page faults
            self._buffers[(B, h, w)] = (np.empty((B, h, w, nb), np.float32),
                                        (np.arange(B * h * w, dtype=np.int32) * nb).reshape(B, h, w))
        M, base = self._buffers[(B, h, w)]
        gx, gy = self._gradients(images)
        mag = np.sqrt(gx * gx + gy * gy)
        ori = atan2_0_2pi(gy, gx) * np.float32(nb / (2 * np.pi))
        fl = np.floor(ori)
        frac = ori - fl
        b0 = fl.astype(np.int32) & (nb - 1)  # ori == 8.0 (angle 2 pi) is bin 0
        M.fill(0.0)  # soft orientation bins: two nonzeros per pixel
        flat = M.reshape(-1)
        flat[(base + b0).reshape(-1)] = (mag * (1 - frac)).reshape(-1)
        flat[(base + ((b0 + 1) & (nb - 1))).reshape(-1)] = (mag * frac).reshape(-1)
        d = pool(M).reshape(B, pool.gh, pool.gw, 16 * nb)
        contrast = d.sum(axis=-1) / 16.0  # ~ mean gradient magnitude around the patch centre
        d = np.minimum(l2_normalise(d), 0.2)
        d = l2_normalise(d)
        if self.config.root_sift:
            d = l2_normalise(np.sqrt(d / np.maximum(d.sum(axis=-1, keepdims=True), 1e-8)))
        d[contrast < self.config.min_contrast] = 0.0  # flat patches: normalising would turn noise into a match
        return np.ascontiguousarray(d, dtype=np.float32)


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
