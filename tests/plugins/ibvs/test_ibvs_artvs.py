"""ART-VS on synthetic descriptor maps: mutual NN, per-tile matching, pooling, the tiling switch; then a loop."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from vgmvs_ibvs.artvs import (
    ArtVsEstimator,
    TilingSwitch,
    match_maps,
    match_tiled,
    mutual_nearest,
    patch_centres,
    split_tiles,
    to_original,
)
from vgmvs_ibvs.config import ArtVsConfig, IbvsConfig
from vgmvs_ibvs.descriptors import DenseDescriptor, l2_normalise
from vgmvs_ibvs.synthetic import PlaneCamera, looking_down

from vgmvs import se3
from vgmvs.config import LoopConfig

sys.path.insert(0, str(Path(__file__).parent))
from ibvs_helpers import servo_on_plane  # noqa: E402

P = 14


def _unit(rng, *shape):
    return l2_normalise(rng.normal(size=shape)).astype(np.float32)


def test_mutual_nearest_recovers_a_permutation():
    """Rows of b are a noisy permutation of a: mutual NN finds exactly that permutation."""
    rng = np.random.default_rng(0)
    a = _unit(rng, 50, 32)
    perm = rng.permutation(50)
    b = l2_normalise(a[perm] + 0.05 * rng.normal(size=(50, 32)))
    ia, ib, sim = mutual_nearest(a, b)
    assert len(ia) == 50
    np.testing.assert_array_equal(perm[ib], ia)
    assert np.all(sim > 0.9)


def test_mutual_nearest_drops_one_sided_matches():
    """Two a rows closest to the same b row: only the better one is mutual."""
    a = l2_normalise(np.array([[1.0, 0.0], [0.9, 0.1]]))
    b = l2_normalise(np.array([[1.0, 0.02], [-1.0, 0.0]]))
    ia, ib, _ = mutual_nearest(a, b)
    np.testing.assert_array_equal(ia, [0])
    np.testing.assert_array_equal(ib, [0])


def test_match_maps_coordinates_and_top_k():
    """A map shifted by one patch to the right matches at +14 px in u; the top-k are the most similar."""
    rng = np.random.default_rng(1)
    ref = _unit(rng, 6, 8, 16)
    cur = np.roll(ref, 1, axis=1)  # content moves one patch right
    cur[:, 0] = _unit(rng, 6, 16)
    m = match_maps(ref, cur, P, k=10)
    assert len(m.sim) == 10 and np.all(np.diff(m.sim) <= 0)
    np.testing.assert_allclose(m.uv_cur - m.uv_ref, np.tile([P, 0.0], (10, 1)))
    np.testing.assert_allclose(patch_centres(1, 2, P), [[6.5, 6.5], [20.5, 6.5]])


def test_split_tiles_layout():
    """Tile (r, c) of a G x G split is the image block rows r*h.., cols c*w.., tiles row-major."""
    img = np.arange(2 * 6 * 8 * 3).reshape(2, 6, 8, 3)
    tiles = split_tiles(img, 2)
    assert tiles.shape == (8, 3, 4, 3)
    np.testing.assert_array_equal(tiles[1], img[0, 0:3, 4:8])
    np.testing.assert_array_equal(tiles[2], img[0, 3:6, 0:4])
    np.testing.assert_array_equal(tiles[7], img[1, 3:6, 4:8])


def test_tiled_matching_stays_within_tiles_and_pools_by_similarity():
    """Tile k matches tile k only (a better copy in another tile is ignored); pooling ranks across tiles."""
    rng = np.random.default_rng(2)
    G, gh, gw, C = 2, 4, 4, 32
    ref = _unit(rng, G * G, gh, gw, C)
    noise = np.array([0.02, 0.3, 0.6, 0.9])  # tile 0 matches best, tile 3 worst
    cur = np.stack([l2_normalise(ref[t] + noise[t] * rng.normal(size=(gh, gw, C))) for t in range(4)])
    cur[1, 0, 0] = ref[0, 0, 0]  # an exact copy of a tile-0 descriptor inside tile 1 (global NN would take it)
    m = match_tiled(ref, cur, G, P, per_tile=3, k=8)
    tile_of = lambda uv: (uv[:, 1] // (gh * P)).astype(int) * G + (uv[:, 0] // (gw * P)).astype(int)  # noqa: E731
    np.testing.assert_array_equal(tile_of(m.uv_ref), m.tile)
    np.testing.assert_array_equal(tile_of(m.uv_cur), m.tile)
    assert len(m.sim) == 8 and np.all(np.diff(m.sim) <= 0)
    counts = np.bincount(m.tile, minlength=4)
    assert counts.max() <= 3  # per-tile cap
    assert counts[0] == 3 and counts[1] == 3  # the better-matching tiles fill the pool first
    # identical content per tile -> identical coordinates, also with the G*n offsets applied
    same = match_tiled(ref, ref.copy(), G, P, per_tile=2, k=8)
    np.testing.assert_allclose(same.uv_ref, same.uv_cur)
    assert set(same.tile.tolist()) == {0, 1, 2, 3}


def test_tiling_switch_fires_once_at_tau():
    """Switches when the error reaches tau * e0 (not before), then stays tiled whatever the error does."""
    sw = TilingSwitch(0.2)
    assert [sw.update(e) for e in (10.0, 5.0, 2.5, 2.01)] == [False] * 4
    assert sw.update(2.0) is True and sw.tiled
    assert sw.update(100.0) is False and sw.tiled
    off = TilingSwitch(0.2, enabled=False)  # grid 1 = ViT-VS: never tiles
    off.update(10.0)
    assert off.update(0.0) is False and not off.tiled


class _ShiftDescriptor(DenseDescriptor):
    """Descriptor = one-hot of the image's red value per patch (so matches are known exactly)."""

    patch = P
    label = "test"

    def __init__(self):
        self.calls = []

    def describe(self, images):
        images = self._check(images)
        self.calls.append(images.shape)
        B, h, w = images.shape[:3]
        red = images[:, P // 2::P, P // 2::P, 0].astype(int)
        out = np.zeros((B, h // P, w // P, 256), np.float32)
        np.put_along_axis(out, red[..., None], 1.0, axis=-1)
        return out


def test_estimator_phases_and_pixel_mapping():
    """Coarse at n, then after the switch G*n tiles; points map back to original pixels."""
    n = 56  # 4 x 4 patches
    desc = _ShiftDescriptor()
    est = ArtVsEstimator(ArtVsConfig(descriptor={"type": "dense_sift"}, native_hw=(n, n), grid=2, n_pairs=6,
                                     pairs_per_tile=4, tau=0.2), descriptor=desc)
    K = np.array([[100.0, 0, 55.5], [0, 100.0, 55.5], [0, 0, 1]])
    from vgmvs.types import Frame

    codes = np.arange(64).reshape(8, 8) * 3 + 10  # unique red value per 14 px block of a 112 x 112 image
    ref_rgb = np.repeat(np.repeat(codes, 14, 0), 14, 1).astype(np.uint8)[..., None].repeat(3, axis=2)
    depth = np.full((112, 112), 0.5, np.float32)
    est.set_reference(Frame(rgb=ref_rgb, K=K, timestamp=0.0, depth=depth))
    assert desc.calls == [(1, n, n, 3), (4, n, n, 3)]  # reference described once per phase
    codes2 = np.concatenate([200 + np.arange(16).reshape(8, 2), codes[:, :-2]], axis=1)  # 2 blocks right, new left
    moved = np.repeat(np.repeat(codes2, 14, 0), 14, 1).astype(np.uint8)[..., None].repeat(3, axis=2)  # +28 px
    f = est.estimate(Frame(rgb=moved, K=K, timestamp=0.0, depth=depth))
    assert f.info["phase"] == "coarse" and len(f.s) >= 4
    np.testing.assert_allclose(f.uv - f.uv_star, np.tile([28.0, 0.0], (len(f.s), 1)))
    f = est.estimate(Frame(rgb=ref_rgb, K=K, timestamp=0.0, depth=depth))  # error 0 <= tau * 28: switch
    assert f.info["switched"] and est.switch.tiled
    f = est.estimate(Frame(rgb=moved, K=K, timestamp=0.0, depth=depth))
    assert f.info["phase"] == "tiled" and desc.calls[-1] == (4, n, n, 3)
    np.testing.assert_allclose(f.uv - f.uv_star, np.tile([28.0, 0.0], (len(f.s), 1)))
    np.testing.assert_allclose(f.Z, 0.5)
    np.testing.assert_allclose(to_original(np.array([[6.5, 6.5]]), (56, 56), (112, 112)), [[13.5, 13.5]])


def test_artvs_dense_sift_closed_loop_on_plane():
    """Weight-free ART-VS servoes from 2.7 cm to within a patch-quantisation bound (< 12 mm) and labels itself."""
    est = ArtVsEstimator(ArtVsConfig(descriptor={"type": "dense_sift"}))
    T_c0_c = se3.make(se3.rotvec_to_matrix(np.radians([3, -2, 5])), [0.015, -0.01, -0.02])
    reason, records, T_err = servo_on_plane(est, T_c0_c, IbvsConfig(gain=10.0), LoopConfig(timeout_s=10.0))
    assert reason == "converged", (reason, [r.failure for r in records][-3:])
    assert se3.translation_norm(T_err) * 1000 < 12.0  # one tiled patch is ~6.7 mm on the plane here
    assert records[-1].e_t_mm < records[0].e_t_mm / 2
    assert "weight-free" in est.label


def test_artvs_dense_sift_descriptor_finds_true_shift():
    """On a real image pair, dense-SIFT mutual matches agree with the true patch shift for most pairs."""
    cam = PlaneCamera((224, 224), fx=300.0)
    est = ArtVsEstimator(ArtVsConfig(descriptor={"type": "dense_sift"}, grid=1))
    est.set_reference(cam.render(looking_down(0.2)))
    dx = 14 * 0.2 / 300.0 * 2  # two patches of camera motion along x -> image content moves 28 px left
    f = est.estimate(cam.render(looking_down(0.2, (dx, 0.0)) @ se3.make()))
    d = f.uv - f.uv_star
    assert np.mean(np.abs(d[:, 0] + 28.0) < 1e-6) > 0.7, d
    with pytest.raises(ValueError, match="multiples of the patch"):
        ArtVsConfig(descriptor={"type": "dense_sift"}, native_hw=(220, 224))
