"""Torch pose algebra and the fine-tuning loss (paper eqs. eq:cam_to_ee, eq:loss_total, eq:loss_translation,
eq:loss_rotation). Quaternions are XYZW like the VGGT pose encoding; everything is batched over leading dims.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


def quat_normalize(q: Tensor, eps: float = 1e-12) -> Tensor:
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def quat_conj(q: Tensor) -> Tensor:
    return torch.cat([-q[..., :3], q[..., 3:]], dim=-1)


def quat_mul(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product a ⊗ b of XYZW quaternions (rotation a after b); leading dims broadcast."""
    a, b = torch.broadcast_tensors(a, b)
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    v = aw * bv + bw * av + torch.cross(av, bv, dim=-1)
    w = aw * bw - (av * bv).sum(-1, keepdim=True)
    return torch.cat([v, w], dim=-1)


def quat_rotate(q: Tensor, v: Tensor) -> Tensor:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4); leading dims broadcast."""
    shape = torch.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    q, v = q.expand(*shape, 4), v.expand(*shape, 3)
    qv, qw = q[..., :3], q[..., 3:]
    t = 2.0 * torch.cross(qv, v, dim=-1)
    return v + qw * t + torch.cross(qv, t, dim=-1)


def quat_exp(rotvec: Tensor) -> Tensor:
    """Rotation vector (..., 3) -> unit quaternion XYZW, smooth at zero."""
    theta2 = (rotvec * rotvec).sum(-1, keepdim=True)
    theta = torch.sqrt(theta2 + 1e-24)
    half = 0.5 * theta
    # sin(theta/2)/theta, with its Taylor series near 0 so the gradient at the identity is finite
    k = torch.where(theta2 < 1e-8, 0.5 - theta2 / 48.0, torch.sin(half) / theta)
    return torch.cat([k * rotvec, torch.cos(half)], dim=-1)


def quat_angle(q_a: Tensor, q_b: Tensor, eps: float = 1e-12) -> Tensor:
    """Geodesic angle (rad) between unit quaternions, sign-invariant: arccos(2 <q_a, q_b>^2 - 1).

    Evaluated as 2 atan2(|v|, |w|) of q_b^-1 ⊗ q_a, the same value with a finite gradient at zero error
    (arccos has an infinite slope at 1).
    """
    rel = quat_mul(quat_conj(q_b), q_a)
    v = torch.sqrt((rel[..., :3] ** 2).sum(-1) + eps)
    return 2.0 * torch.atan2(v, rel[..., 3].abs())


def quat_to_matrix(q: Tensor) -> Tensor:
    x, y, z, w = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], dim=-1).reshape(*q.shape[:-1], 3, 3)


def matrix_to_quat(R: Tensor) -> Tensor:
    """(…, 3, 3) rotation -> XYZW with w >= 0 (via numpy/scipy on CPU: for labels and init, not for gradients)."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R.detach().cpu().double().reshape(-1, 3, 3).numpy()).as_quat()
    q[q[:, 3] < 0] *= -1
    return torch.as_tensor(q, dtype=R.dtype, device=R.device).reshape(*R.shape[:-2], 4)


def pose_enc_to_q_t(enc: Tensor, compose_with_reference: bool = False) -> tuple[Tensor, Tensor]:
    """Pose encodings [B, 2, 9] (frame 0 = reference) -> (q, t) of T_c_c0 for frame 1, as the estimator does:
    the encoding of frame 1 itself, or with ``compose_with_reference`` E_1 inv(E_0)."""
    q1, t1 = quat_normalize(enc[:, 1, 3:7]), enc[:, 1, :3]
    if not compose_with_reference:
        return q1, t1
    return compose_inverse(q1, t1, quat_normalize(enc[:, 0, 3:7]), enc[:, 0, :3])


def compose_inverse(q_a: Tensor, t_a: Tensor, q_b: Tensor, t_b: Tensor) -> tuple[Tensor, Tensor]:
    """(q, t) of ``T_a inv(T_b)`` for (q, t) pairs: the anchored reading ``T_C_R = T_C_A inv(T_R_A)``."""
    q = quat_mul(q_a, quat_conj(q_b))
    return q, t_a - quat_rotate(q, t_b)


def camera_to_ee(q_cc0: Tensor, t_cc0: Tensor, q_ec: Tensor, t_ec: Tensor) -> tuple[Tensor, Tensor]:
    """eq:cam_to_ee, T_e_e0 = T_e_c T_c_c0 T_e_c^-1, on (q, t) pairs; q_ec/t_ec broadcast over the batch."""
    q = quat_mul(quat_mul(q_ec, q_cc0), quat_conj(q_ec))
    t = quat_rotate(q_ec, t_cc0) + t_ec - quat_rotate(q, t_ec)
    return q, t


class HandEye(nn.Module):
    """A learned T_e_c: ``q = q_init ⊗ exp(rotvec)``, ``t = t_init + dt``. Parameters start at zero, so the
    transform starts at its prior (identity or the calibrated one) and the rotation has no singularity there."""

    def __init__(self, T_init: Tensor | None = None) -> None:
        super().__init__()
        T_init = torch.eye(4, dtype=torch.float64) if T_init is None else torch.as_tensor(T_init, dtype=torch.float64)
        self.register_buffer("q_init", matrix_to_quat(T_init[:3, :3]).float())
        self.register_buffer("t_init", T_init[:3, 3].float().clone())
        self.rotvec = nn.Parameter(torch.zeros(3))
        self.dt = nn.Parameter(torch.zeros(3))

    def forward(self) -> tuple[Tensor, Tensor]:
        return quat_mul(self.q_init, quat_exp(self.rotvec)), self.t_init + self.dt

    def matrix(self):
        """The current T_e_c as a (4, 4) float64 numpy array."""
        import numpy as np

        with torch.no_grad():
            q, t = self.forward()
            T = np.eye(4)
            T[:3, :3] = quat_to_matrix(q.double()).cpu().numpy()
            T[:3, 3] = t.double().cpu().numpy()
        return T


def pose_loss(q_pred: Tensor, t_pred: Tensor, q_true: Tensor, t_true: Tensor, *, lambda_t: float, lambda_R: float,
              d_max: float, theta_max: float) -> tuple[Tensor, Tensor, Tensor]:
    """(L, L_t, L_R) over a batch (eq:loss_total with eqs. loss_translation and loss_rotation)."""
    L_t = ((t_pred - t_true) ** 2).sum(-1).mean() / (d_max**2)
    L_R = quat_angle(quat_normalize(q_pred), q_true).mean() / theta_max
    return lambda_t * L_t + lambda_R * L_R, L_t, L_R


def relative_pose_loss(q_pred: Tensor, t_pred: Tensor, q_true: Tensor, t_true: Tensor, *, lambda_t: float,
                       lambda_R: float, eps_t: float, eps_R: float) -> tuple[Tensor, Tensor, Tensor]:
    """(L, L_t, L_R) with each pair's error divided by its own motion (+ eps): beyond the paper. The paper's
    squared error over d_max^2 lets the spiral's decimetre pairs outweigh the millimetre ones near the goal,
    where servoing needs the head most."""
    identity = torch.zeros_like(q_true)
    identity[..., 3] = 1.0
    L_t = ((t_pred - t_true).norm(dim=-1) / (t_true.norm(dim=-1) + eps_t)).mean()
    L_R = (quat_angle(quat_normalize(q_pred), q_true) / (quat_angle(q_true, identity) + eps_R)).mean()
    return lambda_t * L_t + lambda_R * L_R, L_t, L_R


def pose_errors(q_pred: Tensor, t_pred: Tensor, q_true: Tensor, t_true: Tensor) -> tuple[Tensor, Tensor]:
    """Per-sample translation error (mm) and rotation error (deg), no gradient."""
    with torch.no_grad():
        e_t = (t_pred - t_true).norm(dim=-1) * 1000.0
        rel = quat_mul(quat_conj(q_true), quat_normalize(q_pred))
        e_R = 2.0 * torch.atan2(rel[..., :3].norm(dim=-1), rel[..., 3].abs()) * (180.0 / math.pi)
    return e_t, e_R
