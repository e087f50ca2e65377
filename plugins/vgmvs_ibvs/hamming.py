"""Exact nearest neighbours of binary descriptors (ORB's 256 bits) in Hamming distance, against a fixed set.

The reference image's descriptors are indexed once; each frame asks for its two nearest reference descriptors
(Lowe's ratio test) or its mutual best matches (cross-check). Brute force over every pair is the dominant cost of
ORB-IBVS (2000 x 2000 pairs at 480x640: about 20 ms in OpenCV's BFMatcher on one core, docs/baselines.md), so
two backends compute the same exact answer:

- ``faiss``: ``faiss.IndexBinaryFlat``, a popcount kernel about 3x faster than BFMatcher on one core (the
  optional extra ``vgmvs[fast]``, also in ``dev``), run on one thread (process-wide ``omp_set_num_threads(1)``);
- ``opencv``: ``cv2.BFMatcher(NORM_HAMMING)``, always available.

Both are exact, so the distances are identical; they may order equally distant neighbours differently. The
ratio test cannot see that (a tie for the best neighbour fails it, and the second neighbour's index is not
used), so ratio matching gives the same matches with either backend. Cross-check keeps OpenCV's tie rule and
always uses OpenCV.
"""

from __future__ import annotations

import importlib.util
from typing import Literal

import numpy as np

Backend = Literal["auto", "faiss", "opencv"]


def faiss_available() -> bool:
    return importlib.util.find_spec("faiss") is not None


class HammingIndex:
    """Exact Hamming-distance search of query descriptors against ``reference`` ((N, B) uint8, B bytes each)."""

    def __init__(self, reference: np.ndarray, backend: Backend = "auto") -> None:
        import cv2

        if backend == "faiss" and not faiss_available():
            raise ImportError("orb_ibvs matcher 'faiss' needs faiss; install it with: pip install 'vgmvs[fast]'")
        self.reference = np.ascontiguousarray(reference, dtype=np.uint8)
        self.backend = "faiss" if backend == "faiss" or (backend == "auto" and faiss_available()) else "opencv"
        self._bf = cv2.BFMatcher(cv2.NORM_HAMMING)
        self._bf_cross = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
        self._faiss = None
        if self.backend == "faiss":
            import faiss

            # one thread: faiss's OpenMP threads spin at their barriers, and on a loaded 2-core machine a 2-thread
            # search made a step 7x slower (3.3 s instead of 0.47 s, measured); bench workers fill the cores anyway
            faiss.omp_set_num_threads(1)
            self._faiss = faiss.IndexBinaryFlat(8 * self.reference.shape[1])
            self._faiss.add(self.reference)

    def knn2(self, query: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each query row: (index of its nearest reference row, its distance, the second-nearest distance);
        (M,) int, (M,) float, (M,) float. Needs at least 2 reference rows."""
        query = np.ascontiguousarray(query, dtype=np.uint8)
        if len(self.reference) < 2 or len(query) == 0:
            return np.zeros(0, dtype=int), np.zeros(0), np.zeros(0)
        if self._faiss is not None:
            D, I = self._faiss.search(query, 2)
            return I[:, 0].astype(int), D[:, 0].astype(np.float64), D[:, 1].astype(np.float64)
        knn = self._bf.knnMatch(query, self.reference, k=2)  # k=2 with >= 2 rows: every entry has two
        flat = np.array([(a.trainIdx, a.distance, b.distance) for a, b in knn], dtype=np.float64).reshape(-1, 3)
        return flat[:, 0].astype(int), flat[:, 1], flat[:, 2]

    def cross_check(self, query: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mutual best matches: (query indices, reference indices, distances), OpenCV's BFMatcher(crossCheck)."""
        matches = self._bf_cross.match(np.ascontiguousarray(query, dtype=np.uint8), self.reference)
        flat = np.array([(m.queryIdx, m.trainIdx, m.distance) for m in matches], dtype=np.float64).reshape(-1, 3)
        return flat[:, 0].astype(int), flat[:, 1].astype(int), flat[:, 2]
