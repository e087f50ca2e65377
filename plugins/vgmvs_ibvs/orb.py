"""ORB-IBVS: ORB keypoints matched between the reference and the current image (paper Sec. IV-A baseline).

Per frame: ORB at the camera's native resolution -> Hamming matching (ratio test or cross-check) -> RANSAC
verification (fundamental matrix or homography) -> at most a few matches per grid cell -> PointFeatures with
per-point depths from the depth images. cv2 is imported when the estimator is built.

The reference's keypoints, descriptors and depths are computed once, and its descriptors indexed once
(``vgmvs_ibvs.hamming``: exact search, faiss when installed, else OpenCV's BFMatcher; the same matches).
"""

from __future__ import annotations

import numpy as np

from vgmvs.interfaces import Estimator
from vgmvs.types import EstimationError, Frame, PointFeatures
from vgmvs_ibvs.config import OrbIbvsConfig
from vgmvs_ibvs.features import ToolMask, build_features, grid_select, to_gray
from vgmvs_ibvs.hamming import HammingIndex
from vgmvs_ibvs.interaction import sample_depth


class OrbIbvsEstimator(Estimator):
    name = "orb_ibvs"

    def __init__(self, config: OrbIbvsConfig) -> None:
        import cv2

        self.config = config
        self._cv2 = cv2
        self._orb = cv2.ORB_create(nfeatures=config.n_features, scaleFactor=config.scale_factor,
                                   nlevels=config.n_levels, fastThreshold=config.fast_threshold)
        self._ref: Frame | None = None
        self._ref_uv = np.zeros((0, 2))
        self._ref_desc: np.ndarray | None = None
        self._index: HammingIndex | None = None  # the reference descriptors, indexed once
        self._ref_Z: np.ndarray | None = None
        t = config.tool_mask
        self.tool = ToolMask(t.auto, t.tol_m, t.dilate_px, exclude_boxes=t.exclude_boxes)

    def _detect(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        kps, desc = self._orb.detectAndCompute(to_gray(rgb), None)
        uv = np.asarray(self._cv2.KeyPoint_convert(kps), dtype=np.float64).reshape(-1, 2)  # kp.pt, no Python loop
        return uv, desc

    def set_reference(self, frame: Frame) -> None:
        """Detect once on the reference; a reference without features makes every estimate fail (as data)."""
        self._ref = frame
        self._ref_uv, self._ref_desc = self._detect(frame.rgb)
        self._index = None if self._ref_desc is None else HammingIndex(self._ref_desc, self.config.matcher)
        self._ref_Z = sample_depth(frame.depth, self._ref_uv)
        self.tool.set_reference(frame)

    def match(self, desc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(query indices into current, train indices into reference, Hamming distances)."""
        c = self.config
        if c.matching == "cross_check":
            qi, ti, dist = self._index.cross_check(desc)
        else:
            ti, dist, second = self._index.knn2(desc)
            qi = np.flatnonzero(dist < c.ratio * second)  # Lowe's ratio test
            ti, dist = ti[qi], dist[qi]
        keep = dist <= c.max_hamming
        return qi[keep], ti[keep], dist[keep]

    def verify(self, uv: np.ndarray, uv_star: np.ndarray) -> np.ndarray:
        """Boolean inlier mask of the RANSAC model (all True when geometric == "none")."""
        c, cv2 = self.config, self._cv2
        if c.geometric == "none":
            return np.ones(len(uv), dtype=bool)
        need = 8 if c.geometric == "fundamental" else 4
        if len(uv) < need:
            raise EstimationError(f"{len(uv)} matches, RANSAC ({c.geometric}) needs {need}", reason="few_features")
        a, b = uv.astype(np.float32), uv_star.astype(np.float32)
        if c.geometric == "fundamental":
            _, mask = cv2.findFundamentalMat(a, b, cv2.FM_RANSAC, c.ransac_px, 0.999)
        else:
            _, mask = cv2.findHomography(a, b, cv2.RANSAC, c.ransac_px)
        if mask is None:
            raise EstimationError(f"RANSAC ({c.geometric}) found no model", reason="few_features")
        return mask.ravel().astype(bool)

    def estimate(self, frame: Frame) -> PointFeatures:
        if self._ref is None:
            raise RuntimeError("set_reference() must be called before estimate()")
        c = self.config
        if self._ref_desc is None or len(self._ref_uv) < c.min_points:
            raise EstimationError(f"reference image has {len(self._ref_uv)} ORB keypoints", reason="few_features")
        uv_all, desc = self._detect(frame.rgb)
        if desc is None or len(uv_all) < c.min_points:
            raise EstimationError(f"current image has {len(uv_all)} ORB keypoints", reason="few_features")
        qi, ti, dist = self.match(desc)
        self.tool.update(frame)
        free = ~(self.tool.excluded(uv_all[qi]) | self.tool.excluded(self._ref_uv[ti]))
        n_masked = int((~free).sum())
        qi, ti, dist = qi[free], ti[free], dist[free]
        n_matches = len(qi)
        if n_matches < c.min_points:
            raise EstimationError(f"{n_matches} ORB matches, need {c.min_points}", reason="few_features")
        inl = self.verify(uv_all[qi], self._ref_uv[ti])
        qi, ti, dist = qi[inl], ti[inl], dist[inl]
        keep = grid_select(uv_all[qi], dist, frame.hw, c.grid, c.per_cell, c.max_points)
        qi, ti = qi[keep], ti[keep]
        info = {"n_keypoints": len(uv_all), "n_matches": n_matches, "n_inliers": int(inl.sum()), "n_kept": len(qi),
                "n_masked": n_masked}
        Z_star = None if self._ref_Z is None else self._ref_Z[ti]
        return build_features(frame, self._ref, uv_all[qi], self._ref_uv[ti], c.min_points, Z_star=Z_star,
                              info=info)
