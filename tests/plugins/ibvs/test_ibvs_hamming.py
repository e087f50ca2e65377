"""The exact Hamming search behind ORB-IBVS: faiss and OpenCV give the same neighbours and the same features."""

from __future__ import annotations

import numpy as np
import pytest
from vgmvs_ibvs.config import OrbIbvsConfig
from vgmvs_ibvs.hamming import HammingIndex
from vgmvs_ibvs.orb import OrbIbvsEstimator
from vgmvs_ibvs.synthetic import PlaneCamera, looking_down

from vgmvs import se3

pytest.importorskip("faiss", reason="faiss is not installed (vgmvs[fast]); only the OpenCV backend runs")


def _popcount_distances(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    return np.unpackbits(q[:, None, :] ^ r[None, :, :], axis=2).sum(axis=2)


def test_knn2_is_exact_and_backends_agree():
    """Nearest and second-nearest distances equal a brute-force popcount; duplicated rows make ties, and the
    nearest index agrees wherever the nearest is unique (the only case the ratio test can accept)."""
    rng = np.random.default_rng(0)
    ref = rng.integers(0, 256, (300, 32), dtype=np.uint8)
    ref[150:170] = ref[100:120]  # exact ties for the best neighbour
    query = np.concatenate([ref[95:125] ^ rng.integers(0, 2, (30, 32), dtype=np.uint8),
                            rng.integers(0, 256, (70, 32), dtype=np.uint8)])
    full = np.sort(_popcount_distances(query, ref), axis=1)
    got = {b: HammingIndex(ref, b).knn2(query) for b in ("faiss", "opencv")}
    for backend, (idx, d0, d1) in got.items():
        np.testing.assert_array_equal(d0, full[:, 0], err_msg=backend)
        np.testing.assert_array_equal(d1, full[:, 1], err_msg=backend)
        np.testing.assert_array_equal(_popcount_distances(query, ref)[np.arange(len(query)), idx], d0)
    unique = got["faiss"][1] < got["faiss"][2]
    assert (~unique).sum() >= 10  # the ties are exercised
    np.testing.assert_array_equal(got["faiss"][0][unique], got["opencv"][0][unique])


@pytest.mark.parametrize("cfg", [{}, {"geometric": "homography", "grid": (8, 8), "per_cell": 4},
                                 {"geometric": "none", "max_hamming": 40}])
def test_orb_features_identical_with_either_backend(cfg):
    """The fixed synthetic pairs (the ORB tests' plane) give bit-identical features and counts."""
    cam = PlaneCamera((240, 320), fx=300.0)
    T_w_c0 = looking_down(0.2)
    ref = cam.render(T_w_c0)
    for rv, t in (([3, -2, 6], [0.01, 0.005, -0.02]), ([0, 0, 25], [0.03, -0.02, 0.04])):
        cur = cam.render(T_w_c0 @ se3.make(se3.rotvec_to_matrix(np.radians(rv)), t))
        out = {}
        for backend in ("faiss", "opencv"):
            est = OrbIbvsEstimator(OrbIbvsConfig(matcher=backend, **cfg))
            est.set_reference(ref)
            assert est._index.backend == backend
            out[backend] = est.estimate(cur)
        a, b = out["faiss"], out["opencv"]
        assert len(a.uv) >= 50
        np.testing.assert_array_equal(a.uv, b.uv)
        np.testing.assert_array_equal(a.uv_star, b.uv_star)
        np.testing.assert_array_equal(a.Z, b.Z)
        assert a.info == b.info
