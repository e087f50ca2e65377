"""Point features in normalized image coordinates and their interaction matrix (Chaumette & Hutchinson 2006).

A 3-D point P_c = (X, Y, Z) in the camera frame (OpenCV axes) projects to x = X/Z, y = Y/Z. For a camera
twist v_c = (v, w) (m/s, rad/s, camera frame, the camera moving), ds/dt = L(x, y, Z) v_c with

    L = [[-1/Z,    0, x/Z,      x y, -(1 + x^2),  y],
         [   0, -1/Z, y/Z, 1 + y^2,       -x y, -x]].
"""

from __future__ import annotations

import numpy as np

from vgmvs.types import EstimationError


def normalize_pixels(uv: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(N, 2) pixels -> (N, 2) normalized coordinates x = (u - cx) / fx - skew term, y = (v - cy) / fy."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    K = np.asarray(K, dtype=np.float64)
    y = (uv[:, 1] - K[1, 2]) / K[1, 1]
    x = (uv[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    return np.stack([x, y], axis=1)


def project(P_c: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points -> (N, 2) normalized coordinates."""
    P_c = np.asarray(P_c, dtype=np.float64).reshape(-1, 3)
    return P_c[:, :2] / P_c[:, 2:3]


def point_interaction(s: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """(N, 2) normalized points and (N,) depths (m) -> (2N, 6) interaction matrix, rows (x0, y0, x1, y1, ...)."""
    s = np.asarray(s, dtype=np.float64).reshape(-1, 2)
    Z = np.broadcast_to(np.asarray(Z, dtype=np.float64), (len(s),))
    if np.any(~np.isfinite(Z)) or np.any(Z <= 0):
        raise ValueError(f"depths must be finite and positive, got min {np.min(Z)!r}")
    x, y = s[:, 0], s[:, 1]
    iz = 1.0 / Z
    L = np.zeros((len(s), 2, 6))
    L[:, 0] = np.stack([-iz, np.zeros_like(x), x * iz, x * y, -(1 + x * x), y], axis=1)
    L[:, 1] = np.stack([np.zeros_like(x), -iz, y * iz, 1 + y * y, -x * y, -x], axis=1)
    return L.reshape(-1, 6)


def check_point_set(uv: np.ndarray, min_points: int = 4, min_spread_px: float = 2.0) -> None:
    """Raise EstimationError unless there are >= min_points points that are not (nearly) collinear.

    Collinearity: the smaller principal spread of the pixel cloud (std along its minor axis) must exceed
    ``min_spread_px``; 4 points on one line make the point interaction matrix rank-deficient.
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    if len(uv) < min_points:
        raise EstimationError(f"{len(uv)} matched points, need at least {min_points}", reason="few_features")
    centred = uv - uv.mean(axis=0)
    minor = np.linalg.svd(centred, compute_uv=False)[-1] / np.sqrt(len(uv))
    if minor < min_spread_px:
        raise EstimationError(f"{len(uv)} points are nearly collinear (minor-axis spread {minor:.2f} px)",
                              reason="collinear_features")


def sample_depth(depth: np.ndarray | None, uv: np.ndarray, window: int = 1) -> np.ndarray | None:
    """Metric depth at (N, 2) pixels: median of the valid (finite, > 0) values in a (2w+1)^2 window.

    Returns None when there is no depth image; NaN for points with no valid depth around them.
    """
    if depth is None:
        return None
    depth = np.asarray(depth, dtype=np.float64)
    h, w = depth.shape
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    ui = np.clip(np.rint(uv[:, 0]).astype(int), 0, w - 1)
    vi = np.clip(np.rint(uv[:, 1]).astype(int), 0, h - 1)
    offsets = np.arange(-window, window + 1)
    du, dv = np.meshgrid(offsets, offsets)
    uu = np.clip(ui[:, None] + du.ravel()[None], 0, w - 1)
    vv = np.clip(vi[:, None] + dv.ravel()[None], 0, h - 1)
    vals = depth[vv, uu]
    vals = np.where(np.isfinite(vals) & (vals > 0), vals, np.nan)
    out = np.full(len(uv), np.nan)
    ok = np.any(np.isfinite(vals), axis=1)
    out[ok] = np.nanmedian(vals[ok], axis=1)
    return out
