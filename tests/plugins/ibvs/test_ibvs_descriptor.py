"""The vectorised dense-SIFT descriptor equals the per-bin cv2.blur implementation it replaced (float rounding)."""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from vgmvs_ibvs.config import DenseSiftConfig
from vgmvs_ibvs.descriptors import DenseSift, atan2_0_2pi, box_matrix
from vgmvs_ibvs.synthetic import PlaneCamera, looking_down

from vgmvs import se3

sys.path.insert(0, str(Path(__file__).parent))
from ibvs_dsift_reference import dense_sift_reference  # noqa: E402


@pytest.mark.parametrize("n, k", [(20, 7), (20, 8), (9, 7), (224, 7), (3, 5)])
def test_box_matrix_is_cv2_blur(n, k):
    """Applied along rows and columns, box_matrix reproduces cv2.blur (REFLECT_101 border, anchor k // 2)."""
    m = np.random.default_rng(n * k).random((n, n + 3)).astype(np.float64)
    expected = cv2.blur(m, (k, k))
    got = box_matrix(n, k) @ m @ box_matrix(n + 3, k).T
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_atan2_matches_numpy_on_the_circle():
    rng = np.random.default_rng(0)
    y = rng.normal(size=200_000).astype(np.float32)
    x = rng.normal(size=200_000).astype(np.float32)
    special = np.array([0.0, -0.0, 1.0, -1.0, 1e-30, -1e-30, 3.0], np.float32)
    y = np.concatenate([y, np.repeat(special, len(special)), x[:1000]])
    x = np.concatenate([x, np.tile(special, len(special)), x[:1000]])  # last block: exact diagonals
    ref = np.arctan2(y, x) % (2 * np.pi)
    got = atan2_0_2pi(y, x)
    assert got.dtype == np.float32
    d = np.abs(got.astype(np.float64) - ref.astype(np.float64))
    d = np.minimum(d, 2 * np.pi - d)  # 0 and 2 pi are the same direction (both give bin 0, weight 1)
    d[(x == 0) & (y == 0)] = 0.0  # atan2(+-0, -0) = pi here 0: a zero gradient has zero weight in every bin
    assert d.max() < 1e-6
    assert np.all((got >= 0) & (got <= np.float32(2 * np.pi)))


def _images():
    cam = PlaneCamera((112, 168), fx=160.0)
    ref = cam.render(looking_down(0.2)).rgb
    moved = cam.render(looking_down(0.2) @ se3.make(se3.rotvec_to_matrix(np.radians([2, -1, 7])),
                                                     [0.01, 0.004, -0.02])).rgb
    noise = np.random.default_rng(3).integers(0, 256, (112, 168, 3), dtype=np.uint8)
    flat = np.full((112, 168, 3), 90, np.uint8)
    flat[40:70, 50:120] = 160  # one edge-bounded block: flat patches (zero descriptors) next to textured ones
    return np.stack([ref, moved, noise, flat])


@pytest.mark.parametrize("cfg", [DenseSiftConfig(), DenseSiftConfig(root_sift=False),
                                 DenseSiftConfig(patch=16, support=2.0), DenseSiftConfig(patch=14, support=3.0)])
def test_fast_dense_sift_equals_the_previous_implementation(cfg):
    images = _images()
    if images.shape[1] % cfg.patch or images.shape[2] % cfg.patch:
        images = np.ascontiguousarray(images[:, :cfg.patch * (112 // cfg.patch), :cfg.patch * (168 // cfg.patch)])
    expected = dense_sift_reference(images, cfg)
    got = DenseSift(cfg).describe(images)
    assert got.shape == expected.shape and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, atol=2e-5)
    np.testing.assert_array_equal(np.linalg.norm(got, axis=-1) == 0, np.linalg.norm(expected, axis=-1) == 0)
    # batched = one at a time (the tiled phase describes G*G tiles in one call), to a few float32 ulps of the
    # unit-norm descriptor: a batch of 4 and a batch of 1 may take different SIMD/BLAS paths on another CPU,
    # while mixing up two images of the batch would move entries by ~0.1
    eps = np.finfo(np.float32).eps
    np.testing.assert_allclose(got[1:2], DenseSift(cfg).describe(images[1:2]), rtol=4 * eps, atol=4 * eps)


def test_fast_dense_sift_same_matches_on_a_tile_batch():
    """On the 224 x 224 tiles of a 448 x 448 view, the fast and the reference maps give the same mutual NN."""
    from vgmvs_ibvs.artvs import mutual_nearest, split_tiles

    cam = PlaneCamera((448, 448), fx=600.0)
    a = split_tiles(cam.render(looking_down(0.2)).rgb[None], 2)
    b = split_tiles(cam.render(looking_down(0.2, (0.004, -0.002))).rgb[None], 2)
    cfg = DenseSiftConfig()
    fast = DenseSift(cfg)
    for t in range(4):
        fa, fb = fast.describe(a[t:t + 1])[0], fast.describe(b[t:t + 1])[0]
        ra, rb = dense_sift_reference(a[t:t + 1], cfg)[0], dense_sift_reference(b[t:t + 1], cfg)[0]
        C = fa.shape[-1]
        got, exp = mutual_nearest(fa.reshape(-1, C), fb.reshape(-1, C)), mutual_nearest(ra.reshape(-1, C),
                                                                                         rb.reshape(-1, C))
        np.testing.assert_array_equal(got[0], exp[0])
        np.testing.assert_array_equal(got[1], exp[1])
        np.testing.assert_allclose(got[2], exp[2], atol=1e-5)
