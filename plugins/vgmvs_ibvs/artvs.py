"""ART-VS: adaptive-resolution tiling on dense ViT patch descriptors (ViT-VS when ``grid: 1``).

Coarse phase: both images resized to the backbone's native size n, patch descriptors matched by mutual nearest
neighbours on cosine similarity, the ``n_pairs`` most similar kept. When the mean pixel feature error has
fallen to ``tau`` of its first value, the estimator switches once to the tiled phase: both images resized to
G*n, cut into G x G tiles of size n, tile k of the reference matched only against tile k of the current
image, ``pairs_per_tile`` pairs per tile, pooled and ranked by similarity, the top ``n_pairs`` kept.

Matched points are patch centres mapped back to the original pixels; depths come from the depth images.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vgmvs.interfaces import Estimator
from vgmvs.types import EstimationError, Frame, PointFeatures
from vgmvs_ibvs.config import ArtVsConfig
from vgmvs_ibvs.descriptors import DenseDescriptor, make_descriptor
from vgmvs_ibvs.features import ToolMask, build_features

log = logging.getLogger(__name__)


@dataclass
class Matches:
    """Pairs between a reference and a current descriptor map, in resized-image pixels (patch centres)."""

    uv_ref: np.ndarray  # (M, 2)
    uv_cur: np.ndarray  # (M, 2)
    sim: np.ndarray  # (M,) cosine similarity, descending
    tile: np.ndarray  # (M,) tile index (0 in the coarse phase)


def similarity(desc_a: np.ndarray, desc_b: np.ndarray) -> np.ndarray:
    """desc_a @ desc_b.T, float32, through cv2.gemm (single-threaded) instead of numpy's BLAS.

    numpy's OpenBLAS splits a 256 x 128 x 256 product over both cores; on this shared 2-core machine the second
    core is usually busy and the call then took 8-16 ms instead of ~0.3-1.7 ms (measured; cv2.gemm 1.7 ms).
    """
    import cv2

    a = np.ascontiguousarray(desc_a, dtype=np.float32)
    b = np.ascontiguousarray(desc_b, dtype=np.float32)
    if a.size == 0 or b.size == 0:
        return np.zeros((len(a), len(b)), np.float32)
    return cv2.gemm(a, b, 1.0, None, 0.0, flags=cv2.GEMM_2_T)


def mutual_nearest(desc_a: np.ndarray, desc_b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mutual nearest neighbours of unit rows: (indices into a, indices into b, cosine similarity)."""
    S = similarity(desc_a, desc_b)
    ab = np.argmax(S, axis=1)
    ba = np.argmax(S, axis=0)
    ia = np.flatnonzero(ba[ab] == np.arange(len(desc_a)))
    ib = ab[ia]
    return ia, ib, S[ia, ib]


def patch_centres(gh: int, gw: int, patch: int) -> np.ndarray:
    """(gh*gw, 2) pixel (u, v) of each patch centre, row-major like the descriptor maps."""
    v, u = np.meshgrid((np.arange(gh) + 0.5) * patch - 0.5, (np.arange(gw) + 0.5) * patch - 0.5, indexing="ij")
    return np.stack([u.ravel(), v.ravel()], axis=1)


KeepFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def match_maps(ref: np.ndarray, cur: np.ndarray, patch: int, k: int, min_sim: float = -1.0,
               offset: tuple[float, float] = (0.0, 0.0), tile: int = 0, keep_fn: KeepFn | None = None) -> Matches:
    """Top-k mutual-NN pairs between two (gh, gw, C) maps; pixel coords shifted by ``offset`` (u, v).

    ``keep_fn(uv_ref, uv_cur) -> bool mask`` drops pairs (e.g. on the tool) before the top-k cut.
    """
    gh, gw, C = ref.shape
    ia, ib, sim = mutual_nearest(ref.reshape(-1, C), cur.reshape(-1, C))
    uv = patch_centres(gh, gw, patch) + np.asarray(offset, dtype=np.float64)
    keep = sim > min_sim
    if keep_fn is not None:
        keep &= keep_fn(uv[ia], uv[ib])
    ia, ib, sim = ia[keep], ib[keep], sim[keep]
    order = np.argsort(-sim, kind="stable")[:k]
    return Matches(uv[ia[order]], uv[ib[order]], sim[order], np.full(len(order), tile))


def split_tiles(images: np.ndarray, grid: int) -> np.ndarray:
    """(B, G*h, G*w, 3) -> (B*G*G, h, w, 3), tiles row-major per image."""
    B, H, W = images.shape[:3]
    h, w = H // grid, W // grid
    t = images.reshape(B, grid, h, grid, w, -1).transpose(0, 1, 3, 2, 4, 5)
    return t.reshape(B * grid * grid, h, w, -1)


def match_tiled(ref_tiles: np.ndarray, cur_tiles: np.ndarray, grid: int, patch: int, per_tile: int, k: int,
                min_sim: float = -1.0, keep_fn: KeepFn | None = None) -> Matches:
    """Tile k of the reference against tile k of the current image only; pool, rank by similarity, keep top k.

    ref_tiles, cur_tiles: (G*G, gh, gw, C) descriptor maps, tiles row-major. Coordinates are in the G*n image.
    """
    gh, gw = ref_tiles.shape[1:3]
    parts = []
    for t in range(grid * grid):
        r, c = divmod(t, grid)
        parts.append(match_maps(ref_tiles[t], cur_tiles[t], patch, per_tile, min_sim,
                                offset=(c * gw * patch, r * gh * patch), tile=t, keep_fn=keep_fn))
    uv_ref = np.concatenate([m.uv_ref for m in parts])
    uv_cur = np.concatenate([m.uv_cur for m in parts])
    sim = np.concatenate([m.sim for m in parts])
    tile = np.concatenate([m.tile for m in parts])
    order = np.argsort(-sim, kind="stable")[:k]
    return Matches(uv_ref[order], uv_cur[order], sim[order], tile[order])


def resize(rgb: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    import cv2

    h, w = hw
    interp = cv2.INTER_AREA if h < rgb.shape[0] or w < rgb.shape[1] else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(rgb), (w, h), interpolation=interp)


def to_original(uv: np.ndarray, resized_hw: tuple[int, int], original_hw: tuple[int, int]) -> np.ndarray:
    """Pixel coords in a resized image -> the original image (pixel centres at integers in both)."""
    sy, sx = original_hw[0] / resized_hw[0], original_hw[1] / resized_hw[1]
    return (uv + 0.5) * np.array([sx, sy]) - 0.5


class TilingSwitch:
    """Coarse until the mean pixel error reaches tau * (its first value), then tiled for good."""

    def __init__(self, tau: float, enabled: bool = True) -> None:
        self.tau = tau
        self.enabled = enabled
        self.reset()

    def reset(self) -> None:
        self.tiled = False
        self.e0: float | None = None

    def update(self, mean_px_error: float) -> bool:
        """Feed one coarse-phase error; returns True on the call that switches."""
        if self.tiled or not self.enabled:
            return False
        if self.e0 is None:
            self.e0 = mean_px_error
            return False
        if mean_px_error <= self.tau * self.e0:
            self.tiled = True
            return True
        return False


class ArtVsEstimator(Estimator):
    name = "artvs"

    def __init__(self, config: ArtVsConfig, descriptor: DenseDescriptor | None = None) -> None:
        self.config = config
        self.descriptor = descriptor if descriptor is not None else make_descriptor(config.descriptor)
        self.label = self.descriptor.label
        if config.descriptor.type != "dinov2":
            log.warning("artvs runs with descriptor %s: results are labelled as such", self.label)
        self.switch = TilingSwitch(config.tau, enabled=config.grid > 1)
        t = config.tool_mask
        self.tool = ToolMask(t.auto, t.tol_m, t.dilate_px, exclude_boxes=t.exclude_boxes)
        self._ref: Frame | None = None
        self._ref_coarse: np.ndarray | None = None
        self._ref_tiles: np.ndarray | None = None

    @property
    def tiled_hw(self) -> tuple[int, int]:
        n_h, n_w = self.config.native_hw
        return n_h * self.config.grid, n_w * self.config.grid

    def _coarse_map(self, rgb: np.ndarray) -> np.ndarray:
        return self.descriptor.describe(resize(rgb, self.config.native_hw)[None])[0]

    def _tile_maps(self, rgb: np.ndarray) -> np.ndarray:
        return self.descriptor.describe(split_tiles(resize(rgb, self.tiled_hw)[None], self.config.grid))

    def set_reference(self, frame: Frame) -> None:
        """Describe the reference once for both phases; the tiling switch starts over."""
        self._ref = frame
        self._ref_coarse = self._coarse_map(frame.rgb)
        self._ref_tiles = self._tile_maps(frame.rgb) if self.config.grid > 1 else None
        self.switch.reset()
        self.tool.set_reference(frame)

    def match(self, frame: Frame) -> tuple[Matches, tuple[int, int]]:
        """Matches for the current phase and the resized size their coordinates refer to."""
        c = self.config
        p = self.descriptor.patch
        self.tool.update(frame)
        hw = self.tiled_hw if self.switch.tiled else c.native_hw
        keep_fn = None
        if self.tool.mask is not None and self.tool.mask.any():
            def keep_fn(uv_ref: np.ndarray, uv_cur: np.ndarray) -> np.ndarray:
                return ~(self.tool.excluded(to_original(uv_ref, hw, self._ref.hw))
                         | self.tool.excluded(to_original(uv_cur, hw, frame.hw)))
        if self.switch.tiled:
            cur = self._tile_maps(frame.rgb)
            return match_tiled(self._ref_tiles, cur, c.grid, p, c.pairs_per_tile, c.n_pairs,
                               c.min_similarity, keep_fn), hw
        return match_maps(self._ref_coarse, self._coarse_map(frame.rgb), p, c.n_pairs, c.min_similarity,
                          keep_fn=keep_fn), hw

    def estimate(self, frame: Frame) -> PointFeatures:
        if self._ref is None:
            raise RuntimeError("set_reference() must be called before estimate()")
        phase = "tiled" if self.switch.tiled else "coarse"
        m, resized_hw = self.match(frame)
        if len(m.sim) < 4:
            raise EstimationError(f"{len(m.sim)} mutual matches ({phase} phase), need 4", reason="few_features")
        uv = to_original(m.uv_cur, resized_hw, frame.hw)
        uv_star = to_original(m.uv_ref, resized_hw, self._ref.hw)
        mean_px = float(np.mean(np.linalg.norm(uv - uv_star, axis=1)))
        switched = self.switch.update(mean_px) if phase == "coarse" else False
        info = {"phase": phase, "mean_px_error": mean_px, "switched": switched, "descriptor": self.label,
                "mean_similarity": float(np.mean(m.sim))}
        return build_features(frame, self._ref, uv, uv_star, 4, info=info)
