"""The stand-in's loss: scene-point displacement and rotation, each relative to the true motion.

Why scene points rather than (t, q): a camera rotation about its centre and a translation across the optical
axis shift the image almost alike; only parallax between depth layers tells them apart. Supervising t and q
separately asks the network to resolve that weak cue before any loss falls, and "predict the identity" is the
optimum it found (``notes/probe-scene-contraction.md``). The displacement of the reference's own scene points
``|T̂ X − T X|`` charges each error by the image motion it causes: a tilt mistaken for a translation costs only
the parallax it gets wrong, and rotation and (scale-normalised) translation share one unit. A smaller relative
rotation term keeps the tilt itself supervised, and a penalty keeps |q| near 1 so the gradient through the
quaternion normalisation does not fade.

Both terms are relative (``error / (true motion + ε)``) so every decade of motion counts alike; ε is annealed
from coarse to fine (a fixed small ε stalled in the probe).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from vgmvs_vggt.pose_encoding import quat_to_mat


def decode_T_c_c0(enc: Tensor, swapped: Tensor) -> tuple[Tensor, Tensor]:
    """Frame 1's encoding [B, 9] -> (R [B, 3, 3], t [B, 3]) of T_c_c0, inverting the pairs fed current-first."""
    R = quat_to_mat(enc[:, 3:7])
    t = enc[:, :3]
    R_inv = R.transpose(1, 2)
    t_inv = -(R_inv @ t[:, :, None])[:, :, 0]
    s = swapped[:, None]
    return torch.where(s[:, :, None], R_inv, R), torch.where(s, t_inv, t)


def rotation_distance(Ra: Tensor, Rb: Tensor) -> Tensor:
    """Angle between rotations [B] (rad), from the chordal distance: smooth at zero, exact for small angles."""
    chord = (Ra - Rb).flatten(1).norm(dim=1) / (2.0 * math.sqrt(2.0))
    return 2.0 * torch.asin(chord.clamp(max=1.0))


def stand_in_loss(enc: Tensor, swapped: Tensor, R_true: Tensor, t_true: Tensor, points: Tensor,
                  eps_point: float, eps_rot: float, rot_weight: float, qnorm_weight: float) -> tuple[Tensor, dict]:
    """Loss over a batch. ``enc`` [B, 9] frame 1's prediction; ``points`` [B, P, 3] reference scene points in
    the reference camera, scale-normalised like ``t_true``; ``R_true``/``t_true`` the label T_c_c0."""
    R, t = decode_T_c_c0(enc, swapped)
    pred = points @ R.transpose(1, 2) + t[:, None]
    true = points @ R_true.transpose(1, 2) + t_true[:, None]
    point_err = (pred - true).norm(dim=-1).mean(-1)
    motion = (true - points).norm(dim=-1).mean(-1)
    rot_err = rotation_distance(R, R_true)
    angle = rotation_distance(torch.eye(3, dtype=R_true.dtype, device=R_true.device).expand_as(R_true), R_true)
    qnorm = enc[:, 3:7].norm(dim=-1)
    terms = {
        "point": (point_err / (motion + eps_point)).mean(),
        "rot": (rot_err / (angle + eps_rot)).mean(),
        "qnorm": ((qnorm - 1.0) ** 2).mean(),
    }
    total = terms["point"] + rot_weight * terms["rot"] + qnorm_weight * terms["qnorm"]
    return total, terms


def depth_loss(pred: Tensor, label: Tensor) -> Tensor:
    """The dense auxiliary loss: mean |log d̂ − log d| over the pixels with a label (``label`` > 0), both
    [B, S, h, w] and scale-normalised like the translation, so the depth head learns each frame's geometry
    in the units the camera head predicts in. Log depth: a near and a far surface count alike."""
    known = label > 0
    if not known.any():
        return pred.sum() * 0.0
    return (pred[known].clamp_min(1e-6).log() - label[known].log()).abs().mean()
