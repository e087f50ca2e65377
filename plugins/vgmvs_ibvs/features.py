"""Shared steps of the feature estimators: grid spread, depth lookup, PointFeatures assembly."""

from __future__ import annotations

from typing import Any

import numpy as np

from vgmvs.types import EstimationError, Frame, PointFeatures
from vgmvs_ibvs.interaction import check_point_set, normalize_pixels, sample_depth


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W) uint8 luma (BT.601 weights, as OpenCV's RGB2GRAY)."""
    import cv2

    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def grid_select(uv: np.ndarray, score: np.ndarray, hw: tuple[int, int], grid: tuple[int, int], per_cell: int,
                max_points: int) -> np.ndarray:
    """Indices of at most ``per_cell`` best (lowest score) points per grid cell, then the best ``max_points``.

    Spreading the kept points over the image keeps the interaction matrix well conditioned.
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    if len(uv) == 0:
        return np.zeros(0, dtype=int)
    h, w = hw
    rows, cols = grid
    r = np.clip((uv[:, 1] + 0.5) * rows / h, 0, rows - 1).astype(int)
    c = np.clip((uv[:, 0] + 0.5) * cols / w, 0, cols - 1).astype(int)
    cell = r * cols + c
    order = np.lexsort((score, cell))  # by cell, then by score
    rank = np.zeros(len(uv), dtype=int)
    sorted_cells = cell[order]
    starts = np.r_[0, np.flatnonzero(np.diff(sorted_cells)) + 1]
    for a, b in zip(starts, np.r_[starts[1:], len(order)]):
        rank[order[a:b]] = np.arange(b - a)
    kept = np.flatnonzero(rank < per_cell)
    kept = kept[np.argsort(score[kept], kind="stable")][:max_points]
    return np.sort(kept)


def build_features(frame: Frame, reference: Frame, uv: np.ndarray, uv_star: np.ndarray, min_points: int,
                   Z_star: np.ndarray | None = None, info: dict[str, Any] | None = None) -> PointFeatures:
    """PointFeatures from matched pixels: normalized coordinates, depths from the depth images, checks.

    Points with an invalid depth (when depth images exist) are dropped. ``Z_star`` may be given precomputed.
    Raises EstimationError("few_features" / "collinear_features") when fewer than ``min_points`` usable,
    non-collinear points remain.
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    uv_star = np.asarray(uv_star, dtype=np.float64).reshape(-1, 2)
    Z = sample_depth(frame.depth, uv)
    if Z_star is None:
        Z_star = sample_depth(reference.depth, uv_star)
    keep = np.ones(len(uv), dtype=bool)
    if Z is not None:
        keep &= np.isfinite(Z)
    if Z_star is not None:
        keep &= np.isfinite(Z_star)
    if not np.all(keep):
        uv, uv_star = uv[keep], uv_star[keep]
        Z = None if Z is None else Z[keep]
        Z_star = None if Z_star is None else Z_star[keep]
    if len(uv) < min_points:
        raise EstimationError(f"{len(uv)} points with valid depth, need {min_points}", reason="few_features")
    check_point_set(uv, min_points)
    check_point_set(uv_star, min_points)
    return PointFeatures(s=normalize_pixels(uv, frame.K), s_star=normalize_pixels(uv_star, reference.K), Z=Z,
                         Z_star=Z_star, uv=uv, uv_star=uv_star, info=dict(info or {}))
