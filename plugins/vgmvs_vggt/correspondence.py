"""Correspondence reading: where the anchor's patches are in the current view, and the pose PnP makes of it.

A pose regressor trained on one scene reads a tilt and a sideways shift alike until it has learned the weak
parallax cue that tells them apart (``docs/new_scene.md``: in a new scene 20 minutes left the rotation error at
0.92-0.99 of the motion). Asking the network instead *where each anchor patch went* is a local question with
80 answers per image, and the anchor's depth turns the answers into a metric pose by PnP: geometry separates
rotation from translation, the network only has to match.

- :class:`CorrespondenceHead` reads the aggregator's last-layer patch tokens of the anchor (frame 0) and the
  current view (frame 1): a feature correlation over the current view's patches, soft-argmax to a coarse
  position, and a sub-patch offset from the anchor feature and the attended current feature.
- :class:`AnchorPoints` are the anchor's patch centres with their 3D points (metric, anchor camera) from the
  anchor's depth; patches on the tool or the sky are left out.
- :func:`correspondence_labels` projects them into a view of known pose (training);
  :func:`pose_from_correspondences` solves PnP (OpenCV's RANSAC, then Levenberg-Marquardt on the inliers).

The head's parameters live in the model's state dict under ``correspondence_head.``; a checkpoint with those
keys gets the head on load. No official checkpoint has them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

PREFIX = "correspondence_head."
MIN_POINTS = 6  # PnP's least: fewer inliers and the reading fails


def input_intrinsics(K: np.ndarray, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
    """Intrinsics after the estimator's resize from src_hw to dst_hw (pixel centres kept, align_corners=False)."""
    sy, sx = dst_hw[0] / src_hw[0], dst_hw[1] / src_hw[1]
    K2 = np.array(K, dtype=np.float64, copy=True)
    K2[0, 0] *= sx
    K2[1, 1] *= sy
    K2[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    K2[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return K2


def resize_mask(mask: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """A boolean mask at another resolution, nearest pixel centre (a tool mask between camera and model input)."""
    rows = np.minimum(((np.arange(hw[0]) + 0.5) * mask.shape[0] / hw[0]).astype(int), mask.shape[0] - 1)
    cols = np.minimum(((np.arange(hw[1]) + 0.5) * mask.shape[1] / hw[1]).astype(int), mask.shape[1] - 1)
    return mask[rows][:, cols]


def patch_centres(hw: tuple[int, int], patch: int) -> np.ndarray:
    """[N, 2] (u, v) pixel centres of the patches of an input of size hw, row-major like the patch tokens
    (pixel (0, 0) is the centre of the top-left pixel)."""
    gh, gw = hw[0] // patch, hw[1] // patch
    v, u = np.meshgrid(np.arange(gh) * patch + (patch - 1) / 2.0, np.arange(gw) * patch + (patch - 1) / 2.0,
                       indexing="ij")
    return np.stack([u.ravel(), v.ravel()], axis=1)


class CorrespondenceHead(nn.Module):
    """``head(anchor_tokens [B, N, D], current_tokens [B, N, D]) -> (uv [B, N, 2] px, logits [B, N, N])``:
    for every anchor patch, its pixel in the current view (model input resolution)."""

    def __init__(self, dim_in: int, dim: int = 96, hidden: int = 192, patch: int = 16,
                 input_hw: tuple[int, int] = (128, 160)) -> None:
        super().__init__()
        self.patch = patch
        self.norm = nn.LayerNorm(dim_in)
        self.proj = nn.Linear(dim_in, dim)
        self.log_temp = nn.Parameter(torch.tensor(math.log(0.1)))
        self.refine = nn.Sequential(nn.Linear(3 * dim, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(),
                                    nn.Linear(hidden, 2))
        self.set_input_hw(input_hw)

    def set_input_hw(self, hw: tuple[int, int]) -> None:
        """The patch grid the tokens come from (the positions are not parameters: any input size works)."""
        self.input_hw = tuple(hw)
        self.positions = torch.tensor(patch_centres(self.input_hw, self.patch), dtype=torch.float32)

    @classmethod
    def from_state_dict(cls, sd: dict[str, Tensor], patch: int, input_hw: tuple[int, int] = (128, 160)
                        ) -> CorrespondenceHead:
        """A head shaped like the ``correspondence_head.*`` entries of ``sd`` (prefix included)."""
        dim, dim_in = sd[PREFIX + "proj.weight"].shape
        hidden = sd[PREFIX + "refine.0.weight"].shape[0]
        return cls(dim_in, dim, hidden, patch, input_hw)

    def forward(self, anchor_tokens: Tensor, current_tokens: Tensor) -> tuple[Tensor, Tensor]:
        n = anchor_tokens.shape[1]
        if n != len(self.positions) or current_tokens.shape[1] != n:
            raise ValueError(f"correspondence head: {n} anchor and {current_tokens.shape[1]} current patch tokens, "
                             f"the grid of {self.input_hw[0]}x{self.input_hw[1]} has {len(self.positions)}")
        a = self.proj(self.norm(anchor_tokens))
        c = self.proj(self.norm(current_tokens))
        logits = nn.functional.normalize(a, dim=-1) @ nn.functional.normalize(c, dim=-1).transpose(1, 2)
        logits = logits / self.log_temp.exp()
        p = logits.softmax(-1)
        coarse = p @ self.positions.to(p)
        attended = p @ c
        offset = self.refine(torch.cat([a, attended, a - attended], dim=-1)) * self.patch
        return coarse + offset, logits


@dataclass
class AnchorPoints:
    """The anchor's patch centres ``uv`` [N, 2] (model input px), their 3D points ``X`` [N, 3] in the anchor
    camera (metres) and which of them are scene (``valid`` [N]); ``K`` the intrinsics at the input size."""

    uv: np.ndarray
    X: np.ndarray
    valid: np.ndarray
    K: np.ndarray
    input_hw: tuple[int, int]

    @classmethod
    def from_depth(cls, depth: np.ndarray, K: np.ndarray, input_hw: tuple[int, int], patch: int,
                   tool_mask: np.ndarray | None = None, far: float | None = None) -> AnchorPoints:
        """``depth`` (H, W) metric z-depth of the anchor image and ``K`` its intrinsics, at any resolution of
        the input's aspect; ``tool_mask`` (H, W) True on the tool, which moves with the camera. Without a mask,
        a pixel nearer than half the median depth counts as tool (the fingers are a few cm from the lens)."""
        H, W = depth.shape
        h, w = input_hw
        sx, sy = w / W, h / H
        K_in = input_intrinsics(K, (H, W), input_hw)
        uv = patch_centres(input_hw, patch)
        # the depth under each patch centre, read at the depth map's own pixel
        col = np.clip(np.round((uv[:, 0] + 0.5) / sx - 0.5).astype(int), 0, W - 1)
        row = np.clip(np.round((uv[:, 1] + 0.5) / sy - 0.5).astype(int), 0, H - 1)
        z = depth[row, col].astype(np.float64)
        valid = np.isfinite(z) & (z > 0)
        if far is not None:
            valid &= z < 0.99 * far
        if tool_mask is not None:
            valid &= ~tool_mask[row, col]
        elif valid.any():
            valid &= z > 0.5 * np.median(z[valid])
        z = np.where(valid, z, 1.0)
        X = np.stack([(uv[:, 0] - K_in[0, 2]) / K_in[0, 0] * z, (uv[:, 1] - K_in[1, 2]) / K_in[1, 1] * z, z], 1)
        return cls(uv=uv, X=X, valid=valid, K=K_in, input_hw=tuple(input_hw))


def correspondence_labels(points: AnchorPoints, T_c_a: np.ndarray, tool_mask: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Where the anchor points are in views of pose ``T_c_a`` [B, 4, 4] (the anchor in the view's camera):
    (uv [B, N, 2] float32 px, visible [B, N] bool: scene, in front, inside the image, not behind the tool).
    Occlusion by the scene itself is not checked."""
    K = points.K
    h, w = points.input_hw
    Xc = np.einsum("bij,nj->bni", T_c_a[:, :3, :3], points.X) + T_c_a[:, None, :3, 3]
    z = Xc[..., 2]
    safe = np.where(z > 1e-6, z, 1.0)
    uv = np.stack([K[0, 0] * Xc[..., 0] / safe + K[0, 2], K[1, 1] * Xc[..., 1] / safe + K[1, 2]], axis=-1)
    ok = (z > 1e-3) & (uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= h - 1)
    ok &= points.valid[None]
    if tool_mask is not None:
        col = np.clip(np.round(uv[..., 0]).astype(int), 0, w - 1)
        row = np.clip(np.round(uv[..., 1]).astype(int), 0, h - 1)
        ok &= ~tool_mask[row, col]
    return uv.astype(np.float32), ok


def pose_from_correspondences(points: AnchorPoints, uv: np.ndarray, reprojection_px: float = 2.0
                              ) -> tuple[np.ndarray, int]:
    """(T_c_a 4x4 metric, inlier count) from the predicted pixels ``uv`` [N, 2] of the anchor points.
    Raises ValueError when fewer than MIN_POINTS land in the image or agree on a pose."""
    import cv2

    h, w = points.input_hw
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    sel = points.valid & inside & np.isfinite(uv).all(axis=1)
    if sel.sum() < MIN_POINTS:
        raise ValueError(f"only {int(sel.sum())} anchor points are read inside the image (PnP needs {MIN_POINTS})")
    X, x = points.X[sel], uv[sel].astype(np.float64)
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(X, x, points.K, None, reprojectionError=reprojection_px,
                                                 iterationsCount=200, flags=cv2.SOLVEPNP_EPNP)
    if not ok or inliers is None or len(inliers) < MIN_POINTS:
        raise ValueError(f"PnP found no pose that {MIN_POINTS} of the {len(X)} read anchor points agree on")
    inliers = inliers.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(X[inliers], x[inliers], points.K, None, rvec, tvec)
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.ravel()
    return T, int(len(inliers))
