"""Exact pure-rotation views, synthesised on the fly from one wide, dense render of the reference.

A camera turned about its own centre sees every scene point along the same ray as before, so its image is the
reference image mapped by the homography ``K R^T K_wide^-1`` — no parallax, no disocclusion. The rig renders the
reference once, scene only, with a wider field of view (the rotated view's borders come from outside the
reference's frame) at twice the pixel density; each synthetic view is one ``cv2.warpPerspective`` of it, the
tool layer composited on top (the tool turns with the camera, so it stays where it was in the image).

Why: rotation is the motion a pose regressor fails to learn when translation is mixed in
(``notes/probe-scene-contraction.md``); these samples show it alone, for about a millisecond each.
"""

from __future__ import annotations

import math

import numpy as np

from vgmvs import se3


class RotationViews:
    """``RotationViews(rig).image(R_c0_c)`` -> the camera image (h, w, 3) uint8 after turning by ``R_c0_c``."""

    def __init__(self, rig, wide_vfov_deg: float = 90.0, density: float = 2.0) -> None:
        from vgmvs_pybullet.camera import Renderer

        c = rig.camera.config
        self.rig = rig
        self.K = rig.camera.K_render.copy()  # the rig composites the tool at the render resolution
        self.size = (c.width * c.supersample, c.height * c.supersample)
        f = density * self.K[1, 1]
        half = f * math.tan(math.radians(wide_vfov_deg) / 2.0)
        h = int(2 * round(half))
        w = int(2 * round(half * c.width / c.height))
        wide = Renderer(rig.client, c.model_copy(update={"height": h, "width": w, "vfov_deg": wide_vfov_deg,
                                                         "supersample": 1}))
        rgb, depth, _ = wide.render_raw(rig.T_w_c0)
        self.wide_rgb = rgb.copy()
        self.wide_depth = depth.astype(np.float32)
        self.K_wide = wide.K.copy()

    def homography(self, R_c0_c: np.ndarray) -> np.ndarray:
        """Maps the rotated camera's pixels to the wide reference's pixels."""
        return self.K_wide @ R_c0_c @ np.linalg.inv(self.K)

    def image(self, R_c0_c: np.ndarray) -> np.ndarray:
        import cv2

        size = self.size
        H = self.homography(R_c0_c)
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        rgb = cv2.warpPerspective(self.wide_rgb, H, size, flags=flags, borderMode=cv2.BORDER_REPLICATE)
        depth = cv2.warpPerspective(self.wide_depth, H, size, flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_REPLICATE)
        return self.rig.composite(rgb, depth.astype(np.float64))[0]


def sample_rotation(rng: np.random.Generator, r_deg: tuple[float, float]) -> np.ndarray:
    """R_c0_c with a uniform axis and a log-uniform angle in r_deg."""
    from vgmvs_pretrain.offsets import log_uniform, random_unit

    return se3.rotvec_to_matrix(random_unit(rng) * math.radians(log_uniform(rng, *r_deg)))
