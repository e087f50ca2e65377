"""Pose encoding <-> extrinsics/intrinsics against upstream cases, and the T_c_c0 convention."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from safetensors.torch import load_file  # noqa: E402
from vgmvs_vggt.pose_encoding import (  # noqa: E402
    T_c_c0_to_pose_encoding,
    extri_intri_to_pose_encoding,
    pose_encoding_to_extri_intri,
    pose_encoding_to_T_c_c0,
)

# A few float32 ulps, relative: each decoded or encoded value is a handful of elementwise ops (sqrt, atan, tan,
# products) away from its input, so CPUs whose SIMD kernels differ by an ulp or two still agree to this, while
# a real defect (a wrong fov normalisation, W and H swapped, a transposed rotation, a dropped 2/|q|^2) moves a
# value by percent or more. The absolute part covers entries of unit scale that cancel towards 0 (rotation
# entries, the zeros of K); values with a scale (focal lengths of ~1000 px, cx, cy) get the relative part.
ULPS = 8


def _assert_close_f32(actual, expected):
    eps = torch.finfo(expected.dtype).eps
    torch.testing.assert_close(actual, expected, rtol=ULPS * eps, atol=ULPS * eps)


@pytest.fixture(scope="module")
def cases(data_dir):
    return load_file(data_dir / "pose_encoding" / "cases.safetensors")


def test_encoding_matches_upstream_cases(cases):
    """Each of the 8 encoding cases (incl. the qw = 0 and j/k/i-branch rotations) matches to a few float32 ulps."""
    for n in range(8):
        H, W = (int(v) for v in cases["enc_image_hw"][n])
        enc = extri_intri_to_pose_encoding(cases["enc_extrinsics"][n][None], cases["enc_intrinsics"][n][None], (H, W))
        assert enc.dtype == torch.float32
        _assert_close_f32(enc[0], cases["enc_pose_encoding"][n])


def test_decoding_matches_upstream_cases(cases):
    """Unnormalised encodings decode to the upstream [R|t] and K to a few float32 ulps (relative for K)."""
    for n in range(8):
        H, W = (int(v) for v in cases["dec_image_hw"][n])
        extr, K = pose_encoding_to_extri_intri(cases["dec_pose_encoding"][n][None], (H, W))
        assert extr.dtype == K.dtype == torch.float32
        _assert_close_f32(extr[0], cases["dec_extrinsics"][n])
        _assert_close_f32(K[0], cases["dec_intrinsics"][n])


def test_T_c_c0_maps_reference_points_into_current_camera():
    """T_c_c0 from an encoding maps a point given in c0 to c exactly as the extrinsic does: p_c = R p_c0 + t."""
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    enc = np.concatenate([[0.1, -0.2, 0.3], q * 1.7, [0.9, 1.1]])
    T_c_c0 = pose_encoding_to_T_c_c0(enc)
    assert T_c_c0.dtype == np.float64 and T_c_c0.shape == (4, 4)
    extr, _ = pose_encoding_to_extri_intri(torch.tensor(enc, dtype=torch.float64)[None], (48, 64))
    p_c0 = np.array([0.3, -0.1, 2.0])
    p_c_expected = extr[0].numpy()[:, :3] @ p_c0 + extr[0].numpy()[:, 3]
    np.testing.assert_allclose((T_c_c0 @ np.append(p_c0, 1.0))[:3], p_c_expected, atol=1e-12)
    np.testing.assert_allclose(T_c_c0[:3, :3] @ T_c_c0[:3, :3].T, np.eye(3), atol=1e-12)


def test_T_c_c0_round_trip_and_bad_input():
    """Encoding a T_c_c0 and decoding it gives it back; a zero quaternion is refused."""
    T = np.eye(4)
    c, s = np.cos(0.4), np.sin(0.4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [0.05, -0.01, 0.2]
    K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
    enc = T_c_c0_to_pose_encoding(T, K, (240, 320))
    np.testing.assert_allclose(pose_encoding_to_T_c_c0(enc), T, atol=1e-6)
    with pytest.raises(ValueError, match="quaternion norm"):
        pose_encoding_to_T_c_c0(np.zeros(9))
