"""The 9-D camera pose encoding of VGGT / VGGT-Ω and its conversion to the project's ``T_c_c0``.

``enc = [t (3), q (4, XYZW, scalar last), fov_h, fov_w]`` (radians). (R(q), t) is the camera-from-world
extrinsic [R | t] of a frame in OpenCV axes, and by the training convention the world is the camera of frame 0,
the reference. For the current frame c that extrinsic maps points from c0 into c: ``p_c = R p_c0 + t``. In the
project's naming (``T_a_b`` = pose of frame b in frame a, ``p_a = T_a_b p_b``) that is exactly ``T_c_c0``, the
pose of the reference camera expressed in the current camera (paper eq:relative_pose) — no inversion.

``quat_to_mat`` scales by 2 / |q|^2 (the model's q is not normalised); ``mat_to_quat`` picks the
best-conditioned of four candidates and standardises to qw >= 0, as upstream.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor


def quat_to_mat(q_xyzw: Tensor) -> Tensor:
    """[..., 4] XYZW quaternion (any non-zero norm) -> [..., 3, 3] rotation."""
    i, j, k, r = torch.unbind(q_xyzw, -1)
    two_s = 2.0 / (q_xyzw * q_xyzw).sum(-1)
    m = torch.stack(
        (
            1 - two_s * (j * j + k * k),
            two_s * (i * j - k * r),
            two_s * (i * k + j * r),
            two_s * (i * j + k * r),
            1 - two_s * (i * i + k * k),
            two_s * (j * k - i * r),
            two_s * (i * k - j * r),
            two_s * (j * k + i * r),
            1 - two_s * (i * i + j * j),
        ),
        -1,
    )
    return m.reshape(q_xyzw.shape[:-1] + (3, 3))


def mat_to_quat(R: Tensor) -> Tensor:
    """[..., 3, 3] rotation -> [..., 4] XYZW unit quaternion with qw >= 0."""
    batch = R.shape[:-2]
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = torch.unbind(R.reshape(batch + (9,)), -1)
    arg = torch.stack(
        [1.0 + m00 + m11 + m22, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22], -1
    )
    q_abs = torch.where(arg > 0, torch.sqrt(arg.clamp_min(0)), torch.zeros_like(arg))
    cand = torch.stack(
        [
            torch.stack([q_abs[..., 0] ** 2, m21 - m12, m02 - m20, m10 - m01], -1),
            torch.stack([m21 - m12, q_abs[..., 1] ** 2, m10 + m01, m02 + m20], -1),
            torch.stack([m02 - m20, m10 + m01, q_abs[..., 2] ** 2, m12 + m21], -1),
            torch.stack([m10 - m01, m20 + m02, m21 + m12, q_abs[..., 3] ** 2], -1),
        ],
        -2,
    )  # rows: candidates, columns r, i, j, k
    floor = torch.tensor(0.1, dtype=q_abs.dtype, device=q_abs.device)
    cand = cand / (2.0 * q_abs[..., None].maximum(floor))
    best = q_abs.argmax(-1)
    q_rijk = torch.gather(cand, -2, best[..., None, None].expand(batch + (1, 4))).squeeze(-2)
    q = q_rijk[..., [1, 2, 3, 0]]
    return torch.where(q[..., 3:4] < 0, -q, q)


def extri_intri_to_pose_encoding(extrinsics: Tensor, intrinsics: Tensor, image_hw: tuple[int, int]) -> Tensor:
    """[..., 3, 4] camera-from-world [R | t] and [..., 3, 3] K (pixels) -> [..., 9] float32 encoding."""
    H, W = image_hw
    R, t = extrinsics[..., :3, :3], extrinsics[..., :3, 3]
    quat = mat_to_quat(R)
    fov_h = 2 * torch.atan((H / 2) / intrinsics[..., 1, 1])
    fov_w = 2 * torch.atan((W / 2) / intrinsics[..., 0, 0])
    return torch.cat([t, quat, fov_h[..., None], fov_w[..., None]], dim=-1).float()


def pose_encoding_to_extri_intri(enc: Tensor, image_hw: tuple[int, int]) -> tuple[Tensor, Tensor]:
    """[..., 9] encoding -> ([..., 3, 4] camera-from-world [R | t], [..., 3, 3] K with the centre at (W/2, H/2))."""
    H, W = image_hw
    t, q, fov_h, fov_w = enc[..., :3], enc[..., 3:7], enc[..., 7], enc[..., 8]
    extr = torch.cat([quat_to_mat(q), t[..., None]], dim=-1)
    fy = (H / 2.0) / torch.tan(fov_h / 2.0)
    fx = (W / 2.0) / torch.tan(fov_w / 2.0)
    K = torch.zeros(enc.shape[:-1] + (3, 3), dtype=enc.dtype, device=enc.device)
    K[..., 0, 0], K[..., 1, 1] = fx, fy
    K[..., 0, 2], K[..., 1, 2], K[..., 2, 2] = W / 2, H / 2, 1.0
    return extr, K


def pose_encoding_to_T_c_c0(enc: Tensor | np.ndarray) -> np.ndarray:
    """One frame's encoding (9,) -> ``T_c_c0`` (4, 4) float64: the reference camera c0 in this camera c.

    The encoding's extrinsic maps world (= frame 0 = c0) points into camera c, which is ``T_c_c0``
    (see the module docstring). q is normalised in float64 first; a zero or non-finite q raises ValueError.
    """
    e = np.asarray(enc.detach().cpu().double() if isinstance(enc, Tensor) else enc, dtype=np.float64).reshape(-1)
    if e.shape != (9,):
        raise ValueError(f"expected a (9,) pose encoding, got shape {e.shape}")
    q = e[3:7]
    n = np.linalg.norm(q)
    if not np.all(np.isfinite(e)) or n < 1e-12:
        raise ValueError(f"pose encoding is not usable (quaternion norm {n}, values {e.tolist()})")
    x, y, z, w = q / n
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = e[:3]
    return T


def T_c_c0_to_pose_encoding(T_c_c0: np.ndarray, K: np.ndarray, image_hw: tuple[int, int]) -> np.ndarray:
    """Inverse of the above for labels: (4, 4) T_c_c0 and (3, 3) K -> (9,) float32 encoding."""
    T = torch.as_tensor(np.asarray(T_c_c0, dtype=np.float64)[:3, :4])
    Kt = torch.as_tensor(np.asarray(K, dtype=np.float64))
    return extri_intri_to_pose_encoding(T, Kt, image_hw).numpy()
