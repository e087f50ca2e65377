"""Image-based synthesis of near-goal views from rendered RGB-D keyframes (a data-engine candidate).

For a target camera T_w_c near a keyframe: (1) forward-splat the keyframe's depth into the target camera with a
z-buffer (nearest surface wins), close the one-pixel gaps a splat leaves; (2) back-project every target pixel
with that depth into the keyframe and sample the keyframe's colour at twice the output resolution with
bilinear filtering (``cv2.remap``); (3) pixels whose back-projection lands on another surface (disocclusions)
or outside the keyframe come from the next keyframe; the few left are inpainted. The tool layer is composited
afterwards by the rig, as for a direct render.

It is exact in geometry (labels are the poses themselves) and approximate in appearance: colour is resampled
from a 2x render instead of rasterised at the target, so aliasing differs — ``synth_check`` measures how much.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Keyframe:
    T_w_k: np.ndarray  # camera pose
    rgb: np.ndarray  # (2H, 2W, 3) uint8, scene only (no tool)
    depth: np.ndarray  # (2H, 2W) z-depth m


def _pixel_rays(K: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    h, w = hw
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)


class KeyframeSynth:
    """``KeyframeSynth(keyframes, K_key, K_out, out_hw).render(T_w_c)`` -> (rgb, depth) at ``out_hw``."""

    def __init__(self, keyframes: list[Keyframe], K_key: np.ndarray, K_out: np.ndarray,
                 out_hw: tuple[int, int], depth_tol: float = 0.004, far: float = 2.0) -> None:
        self.keyframes = keyframes
        self.K_key = K_key.astype(np.float32)
        self.K_out = K_out.astype(np.float32)
        self.out_hw = out_hw
        self.depth_tol = depth_tol
        self.far = far
        self._rays_out = _pixel_rays(self.K_out, out_hw)
        # splat sources: the keyframe's pixels on a half-resolution grid (one per output pixel at the keyframe)
        self._points = []
        for kf in keyframes:
            d = kf.depth[::2, ::2].astype(np.float32)
            rays = _pixel_rays(self.K_key, kf.depth.shape)[::2, ::2]
            self._points.append((rays * d[..., None]).reshape(-1, 3)[d.reshape(-1) < far * 0.999])

    def _splat_depth(self, X_k: np.ndarray, T_c_k: np.ndarray) -> np.ndarray:
        import cv2

        h, w = self.out_hw
        # project with the 3x4 matrix K [R | t] (element-wise: BLAS threads cost more than they save here)
        P = (self.K_out.astype(np.float64) @ T_c_k[:3]).astype(np.float32)
        x, y, z0 = X_k[:, 0], X_k[:, 1], X_k[:, 2]
        z = P[2, 0] * x + P[2, 1] * y + P[2, 2] * z0 + P[2, 3]
        u = (P[0, 0] * x + P[0, 1] * y + P[0, 2] * z0 + P[0, 3]) / z + 0.5
        v = (P[1, 0] * x + P[1, 1] * y + P[1, 2] * z0 + P[1, 3]) / z + 0.5
        inside = (z > 1e-3) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        idx = v[inside].astype(np.int32) * w + u[inside].astype(np.int32)
        z = z[inside]
        order = np.argsort(-z)  # far first: the nearest write wins
        zbuf = np.full(h * w, np.inf, np.float32)
        zbuf[idx[order]] = z[order]
        zbuf = zbuf.reshape(h, w)
        holes = ~np.isfinite(zbuf)
        if holes.any():  # one-pixel splat gaps: the nearest neighbouring surface
            filled = cv2.erode(np.where(holes, np.float32(1e6), zbuf), np.ones((3, 3), np.uint8))
            zbuf = np.where(holes & (filled < 1e5), filled, zbuf)
        return zbuf

    def render(self, T_w_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        h, w = self.out_hw
        order = np.argsort([np.linalg.norm(kf.T_w_k[:3, 3] - T_w_c[:3, 3]) for kf in self.keyframes])
        rgb = np.zeros((h, w, 3), np.float32)
        depth = np.full((h, w), np.inf, np.float32)
        todo = np.ones((h, w), bool)
        for i in order[:2]:
            kf = self.keyframes[i]
            T_c_k = np.linalg.inv(T_w_c) @ kf.T_w_k
            z = self._splat_depth(self._points[i], T_c_k)
            if not np.isfinite(depth).any():
                depth = z
            # back-project the target pixels with the splatted depth into the keyframe: K_key [R | t] K_out^-1
            zz = np.where(np.isfinite(z), z, 0).astype(np.float32)
            T_k_c = np.linalg.inv(T_c_k)
            M = (self.K_key.astype(np.float64) @ T_k_c[:3, :3]).astype(np.float32)
            m = (self.K_key.astype(np.float64) @ T_k_c[:3, 3]).astype(np.float32)
            rx, ry = self._rays_out[..., 0] * zz, self._rays_out[..., 1] * zz
            hz = M[2, 0] * rx + M[2, 1] * ry + M[2, 2] * zz + m[2]
            zk = np.maximum(hz, 1e-6)
            mx = (M[0, 0] * rx + M[0, 1] * ry + M[0, 2] * zz + m[0]) / zk
            my = (M[1, 0] * rx + M[1, 1] * ry + M[1, 2] * zz + m[1]) / zk
            sampled = cv2.remap(kf.rgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                borderValue=(0, 0, 0))
            seen = cv2.remap(kf.depth.astype(np.float32), mx, my, cv2.INTER_NEAREST,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
            H2, W2 = kf.depth.shape
            good = (np.isfinite(z) & (mx >= 0) & (mx <= W2 - 1) & (my >= 0) & (my <= H2 - 1)
                    & (np.abs(seen - hz) < self.depth_tol))
            take = todo & good
            rgb[take] = sampled[take]
            todo &= ~take
            if not todo.any():
                break
        out = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
        if todo.any():
            out = cv2.inpaint(out, todo.astype(np.uint8), 2, cv2.INPAINT_TELEA)
        return out, np.where(np.isfinite(depth), depth, self.far)
