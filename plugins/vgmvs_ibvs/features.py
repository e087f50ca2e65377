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


class ToolMask:
    """Pixels showing things that move with the camera (gripper fingers, the held part), found from depth.

    Such points have zero feature error whatever the pose, so they pull the IBVS error to zero and stop the
    camera at a wrong pose. Where the tool is rigid with the camera its depth at a pixel never changes: on the
    first frame whose depth differs from the reference's over most of the image (the start pose), pixels whose
    depth is unchanged to ``tol_m`` form the mask (opened, then dilated by ``dilate_px``); it is then frozen.
    ``exclude_boxes`` (fractions of the image: u0, v0, u1, v1) are added to it from the start.
    """

    def __init__(self, auto: bool, tol_m: float = 0.001, dilate_px: int = 4, max_fraction: float = 0.6,
                 exclude_boxes: list[tuple[float, float, float, float]] | None = None) -> None:
        self.auto = auto
        self.tol_m = tol_m
        self.dilate_px = dilate_px
        self.max_fraction = max_fraction
        self.exclude_boxes = list(exclude_boxes or [])
        self.mask: np.ndarray | None = None  # (H, W) bool, True = excluded
        self.frozen = False
        self._ref_depth: np.ndarray | None = None

    def set_reference(self, reference: Frame) -> None:
        h, w = reference.hw
        self.mask = np.zeros((h, w), dtype=bool)
        for u0, v0, u1, v1 in self.exclude_boxes:
            self.mask[int(v0 * h):int(np.ceil(v1 * h)), int(u0 * w):int(np.ceil(u1 * w))] = True
        self._ref_depth = None if reference.depth is None else np.asarray(reference.depth, dtype=np.float64)
        self.frozen = not self.auto or self._ref_depth is None

    def update(self, frame: Frame) -> None:
        """Try to build the automatic part from this frame (once)."""
        if self.frozen or frame.depth is None or frame.hw != self._ref_depth.shape:
            return
        import cv2

        d, d0 = np.asarray(frame.depth, dtype=np.float64), self._ref_depth
        valid = np.isfinite(d) & np.isfinite(d0)
        static = valid & (np.abs(d - d0) < self.tol_m)
        if static.sum() > self.max_fraction * max(valid.sum(), 1):
            return  # the camera has (nearly) not moved yet: cannot tell the tool from the scene
        k = np.ones((5, 5), np.uint8)
        m = cv2.morphologyEx(static.astype(np.uint8), cv2.MORPH_OPEN, k)
        if self.dilate_px > 0:
            m = cv2.dilate(m, np.ones((2 * self.dilate_px + 1,) * 2, np.uint8))
        self.mask |= m.astype(bool)
        self.frozen = True

    def excluded(self, uv: np.ndarray) -> np.ndarray:
        """(N,) True for pixels inside the mask."""
        if self.mask is None or not self.mask.any():
            return np.zeros(len(uv), dtype=bool)
        h, w = self.mask.shape
        ui = np.clip(np.rint(uv[:, 0]).astype(int), 0, w - 1)
        vi = np.clip(np.rint(uv[:, 1]).astype(int), 0, h - 1)
        return self.mask[vi, ui]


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
