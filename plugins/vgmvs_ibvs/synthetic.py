"""A textured plane seen by a pinhole camera: exact images and depth for tests and the latency bench.

The plane is world z = 0, textured over [-half, half]^2 metres; images are rendered by the plane homography
(cv2.warpPerspective), depth by ray-plane intersection. No simulator needed.
"""

from __future__ import annotations

import numpy as np

from vgmvs import se3
from vgmvs.types import Frame


def make_texture(size: int = 1024, seed: int = 0, n_shapes: int = 600) -> np.ndarray:
    """(size, size, 3) uint8 texture: random rectangles and discs on smooth noise (corners for ORB)."""
    import cv2

    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.uniform(0, 255, (size, size)).astype(np.float32), (0, 0), size / 100)
    img = cv2.normalize(noise, None, 40, 215, cv2.NORM_MINMAX).astype(np.uint8)
    img = np.repeat(img[..., None], 3, axis=2)
    for _ in range(n_shapes):
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        x, y = (int(v) for v in rng.integers(0, size, 2))
        r = int(rng.integers(size // 200 + 2, size // 25))
        if rng.random() < 0.5:
            cv2.rectangle(img, (x, y), (x + r, y + int(rng.integers(2, 2 * r))), colour, -1)
        else:
            cv2.circle(img, (x, y), r // 2, colour, -1)
    return img


class PlaneCamera:
    """Renders the textured plane z = 0 (world) from a camera pose T_w_c with intrinsics K."""

    def __init__(self, hw: tuple[int, int] = (240, 320), fx: float = 300.0, half: float = 0.15,
                 texture: np.ndarray | None = None) -> None:
        h, w = hw
        self.hw = (int(h), int(w))
        self.K = np.array([[fx, 0.0, (w - 1) / 2], [0.0, fx, (h - 1) / 2], [0.0, 0.0, 1.0]])
        self.half = half
        self.texture = make_texture() if texture is None else texture

    def _tex_to_world(self) -> np.ndarray:
        n = self.texture.shape[0]
        s = 2 * self.half / n  # metres per texel; texel (i, j) centre at -half + (j + 0.5) s
        return np.array([[s, 0, -self.half + 0.5 * s], [0, s, -self.half + 0.5 * s], [0, 0, 1.0]])

    def render(self, T_w_c: np.ndarray, timestamp: float = 0.0) -> Frame:
        import cv2

        T_c_w = se3.inv(T_w_c)
        H_img_plane = self.K @ np.c_[T_c_w[:3, 0], T_c_w[:3, 1], T_c_w[:3, 3]]  # (X, Y, 1) -> pixels
        H = H_img_plane @ self._tex_to_world()
        h, w = self.hw
        rgb = cv2.warpPerspective(self.texture, H, (w, h), flags=cv2.INTER_AREA, borderMode=cv2.BORDER_CONSTANT,
                                  borderValue=(0, 0, 0))
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        rays_c = np.stack([(u - self.K[0, 2]) / self.K[0, 0], (v - self.K[1, 2]) / self.K[1, 1], np.ones_like(u)],
                          axis=-1)
        rays_w_z = rays_c @ T_w_c[2, :3]  # z component in world of each ray direction (per unit camera depth)
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = -T_w_c[2, 3] / rays_w_z
        depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
        return Frame(rgb=np.ascontiguousarray(rgb), K=self.K.copy(), timestamp=timestamp,
                     depth=depth.astype(np.float32), T_w_c=T_w_c.copy())


def looking_down(height: float = 0.2, xy: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Camera pose T_w_c ``height`` m above the plane point ``xy``, optical axis straight down."""
    return se3.make(se3.rotvec_to_matrix([np.pi, 0.0, 0.0]), [xy[0], xy[1], height])
