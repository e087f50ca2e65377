"""Wrist camera: RGB + metric depth from PyBullet, with intrinsics that match the renderer to the pixel.

Measured facts (tests/plugins/pybullet/test_camera.py checks them by projecting known points):

* TinyRenderer: ``fx = P[0] w / 2``, ``fy = P[5] h / 2``, ``cx = w (1 - P[8]) / 2``, ``cy = h (1 + P[9]) / 2 - 1``
  (pixel (0, 0) is the centre of the top-left pixel; note the ``- 1``: it is not ``h / 2``).
* EGL (eglRenderer plugin): the same minus half a pixel in x, plus half a pixel in y
  (``cx = w (1 - P[8]) / 2 - 0.5``, ``cy = h (1 + P[9]) / 2 - 0.5``).
* Depth buffer ``d`` to metric z-depth: ``z = far near / (far - (far - near) d)``.

Supersampling by k renders at (k h, k w) and area-averages k x k blocks; a low-resolution pixel centre u maps
to the high-resolution coordinate k u + (k - 1) / 2, so ``f = f_k / k`` and ``c = (c_k - (k - 1) / 2) / k``.
"""

from __future__ import annotations

import math
import pkgutil
import warnings

import numpy as np

from vgmvs_pybullet.config import CameraConfig

GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenCV camera (z forward, y down) -> OpenGL camera (-z forward)


def projection_matrix(h: int, w: int, vfov_deg: float, near: float, far: float) -> list[float]:
    """OpenGL projection (column-major 16 floats, as PyBullet wants it) with square pixels, centred."""
    f = 1.0 / math.tan(math.radians(vfov_deg) / 2.0)
    aspect = w / h
    P = np.zeros((4, 4))
    P[0, 0] = f / aspect
    P[1, 1] = f
    P[2, 2] = (far + near) / (near - far)
    P[2, 3] = 2.0 * far * near / (near - far)
    P[3, 2] = -1.0
    return P.T.reshape(-1).tolist()


def intrinsics_from_projection(P: list[float], h: int, w: int, renderer: str) -> np.ndarray:
    """K (3, 3) in OpenCV convention for the column-major projection ``P`` rendered at (h, w) by ``renderer``."""
    fx = P[0] * w / 2.0
    fy = P[5] * h / 2.0
    if renderer == "tiny":
        cx = w * (1.0 - P[8]) / 2.0
        cy = h * (1.0 + P[9]) / 2.0 - 1.0
    elif renderer == "egl":
        cx = w * (1.0 - P[8]) / 2.0 - 0.5
        cy = h * (1.0 + P[9]) / 2.0 - 0.5
    else:
        raise ValueError(f"renderer {renderer!r} unknown; choose 'tiny' or 'egl'")
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def downsampled_intrinsics(K_hi: np.ndarray, k: int) -> np.ndarray:
    """Intrinsics after area-downsampling by an integer factor k (block averages of k x k pixels)."""
    K = K_hi.copy()
    K[0, 0] /= k
    K[1, 1] /= k
    K[0, 2] = (K_hi[0, 2] - (k - 1) / 2.0) / k
    K[1, 2] = (K_hi[1, 2] - (k - 1) / 2.0) / k
    return K


def view_matrix(T_w_c: np.ndarray) -> list[float]:
    """PyBullet view matrix (column-major) for an OpenCV camera pose T_w_c."""
    T_gl_w = np.linalg.inv(T_w_c @ GL_FROM_CV)
    return T_gl_w.T.reshape(-1).tolist()


def depth_from_buffer(d: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric z-depth (m) from PyBullet's non-linear depth buffer values in [0, 1]."""
    return far * near / (far - (far - near) * np.asarray(d, dtype=np.float64))


def _area_downsample(img: np.ndarray, k: int) -> np.ndarray:
    if k == 1:
        return img
    import cv2

    h, w = img.shape[0] // k, img.shape[1] // k
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


class Renderer:
    """Renders one PyBullet client from an OpenCV camera pose; owns the renderer choice and the intrinsics."""

    def __init__(self, client: int, config: CameraConfig, egl_loaded: bool | None = None) -> None:
        """``egl_loaded``: the caller already tried to load the EGL plugin (it must be loaded before any body is
        created, or those bodies are not drawn); None: try here."""
        import pybullet as p

        self._p = p
        self.client = client
        self.config = config
        self.renderer = config.renderer
        if egl_loaded is None and config.renderer == "egl":
            egl_loaded = load_egl(client)
        if config.renderer == "egl" and not egl_loaded:
            warnings.warn("eglRenderer plugin failed to load; falling back to TinyRenderer", stacklevel=2)
            self.renderer = "tiny"
        k = config.supersample
        self._hw_hi = (config.height * k, config.width * k)
        self._P = projection_matrix(*self._hw_hi, config.vfov_deg, config.near, config.far)
        self.K_render = intrinsics_from_projection(self._P, *self._hw_hi, self.renderer)
        self.K = downsampled_intrinsics(self.K_render, k)
        self._rng = np.random.default_rng(config.seed)
        self._renderer_flag = p.ER_TINY_RENDERER  # with the EGL plugin loaded, the plugin renders

    def render_raw(self, T_w_c: np.ndarray, segmentation: bool = False):
        """(rgb uint8 (H, W, 3), depth (H, W) m, seg or None) at the render resolution (before downsampling)."""
        p = self._p
        h, w = self._hw_hi
        flags = 0 if segmentation else p.ER_NO_SEGMENTATION_MASK
        out = p.getCameraImage(w, h, view_matrix(T_w_c), self._P, shadow=0,
                               lightDirection=list(self.config.light_direction), renderer=self._renderer_flag,
                               flags=flags, physicsClientId=self.client)
        rgb = np.asarray(out[2], dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
        depth = depth_from_buffer(np.asarray(out[3], dtype=np.float64).reshape(h, w), self.config.near,
                                  self.config.far)
        seg = np.asarray(out[4], dtype=np.int64).reshape(h, w) if segmentation else None
        return rgb, depth, seg

    def render(self, poses_w_c: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB (H, W, 3) uint8 and depth (H, W) float64 m; several poses are averaged (motion blur)."""
        c = self.config
        if not c.render:
            return self.blank()
        k = c.supersample
        if len(poses_w_c) == 1 and k == 1 and c.rgb_noise_std == 0:
            # one render, kept as rendered: the general path below (float average, round, clip) would give the
            # same bytes back, at ~3 ms a frame of 240 x 320
            rgb, depth, _ = self.render_raw(poses_w_c[0])
            return np.ascontiguousarray(rgb), self._sensed_depth(depth)
        acc = None
        depth = None
        for i, T in enumerate(poses_w_c):
            rgb, d, _ = self.render_raw(T)
            acc = rgb.astype(np.float32) if acc is None else acc + rgb
            if i == len(poses_w_c) // 2:
                depth = d  # depth of the exposure midpoint (a depth sensor does not blur like RGB)
        rgb = acc / len(poses_w_c)
        rgb = _area_downsample(rgb, k)
        if c.rgb_noise_std > 0:
            rgb = rgb + self._rng.normal(0.0, c.rgb_noise_std, rgb.shape)
        rgb = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
        return rgb, self._sensed_depth(depth)

    def blank(self) -> tuple[np.ndarray, np.ndarray | None]:
        """What a camera that does not render returns: black RGB and depth at the far plane (or None)."""
        c = self.config
        return np.zeros((c.height, c.width, 3), np.uint8), (np.full((c.height, c.width), c.far) if c.depth else None)

    def _sensed_depth(self, depth: np.ndarray) -> np.ndarray | None:
        """The rendered depth as the camera reports it: downsampled, with its noise (None: no depth asked)."""
        c = self.config
        if not c.depth:
            return None
        depth = _area_downsample(depth.astype(np.float64), c.supersample)
        if c.depth_noise_mm > 0:
            depth = depth + self._rng.normal(0.0, c.depth_noise_mm / 1000.0, depth.shape)
        return depth


def load_egl(client: int) -> bool:
    """Load the eglRenderer plugin into a client (before creating bodies); False when it cannot."""
    import pybullet as p

    try:
        egl = pkgutil.get_loader("eglRenderer")
        if egl is None:
            return False
        plugin = p.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=client)
    except Exception:  # noqa: BLE001 - any failure means: no EGL here
        return False
    return plugin >= 0


def project(K: np.ndarray, T_w_c: np.ndarray, points_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) and depths (N,) of world points seen from camera T_w_c with intrinsics K."""
    pts = np.asarray(points_w, dtype=np.float64).reshape(-1, 3)
    T_c_w = np.linalg.inv(T_w_c)
    pc = pts @ T_c_w[:3, :3].T + T_c_w[:3, 3]
    z = pc[:, 2]
    uv = (pc[:, :2] / z[:, None]) * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]
    return uv, z


def backproject(K: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """(H, W, 3) camera-frame points from a metric z-depth image."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    x = (u - K[0, 2]) / K[0, 0] * depth
    y = (v - K[1, 2]) / K[1, 1] * depth
    return np.stack([x, y, depth], axis=-1)
