"""Hot-path rotation helpers for the 240 Hz controller (scipy's Rotation costs ~0.5 ms a call there).

Same conventions as vgmvs.se3 (XYZW quaternions, rotation vectors in radians); se3 stays the reference and
the tests compare against it.
"""

from __future__ import annotations

import math

import numpy as np

from vgmvs import se3


def quat_xyzw_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
    ])


def pose(position, q_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_xyzw_to_matrix(q_xyzw)
    T[:3, 3] = position
    return T


def matrix_to_quat_xyzw(R) -> list[float]:
    """(3, 3) rotation -> unit quaternion [x, y, z, w] with w >= 0 (Shepperd: the best-conditioned of the four
    branches), as se3.matrix_to_quat_xyzw without scipy's per-call overhead."""
    m00, m01, m02 = float(R[0][0]), float(R[0][1]), float(R[0][2])
    m10, m11, m12 = float(R[1][0]), float(R[1][1]), float(R[1][2])
    m20, m21, m22 = float(R[2][0]), float(R[2][1]), float(R[2][2])
    tr = m00 + m11 + m22
    if tr >= max(m00, m11, m22):
        r = math.sqrt(1.0 + tr) * 2.0
        q = [(m21 - m12) / r, (m02 - m20) / r, (m10 - m01) / r, 0.25 * r]
    elif m00 >= m11 and m00 >= m22:
        r = math.sqrt(1.0 + m00 - m11 - m22) * 2.0
        q = [0.25 * r, (m01 + m10) / r, (m02 + m20) / r, (m21 - m12) / r]
    elif m11 >= m22:
        r = math.sqrt(1.0 + m11 - m00 - m22) * 2.0
        q = [(m01 + m10) / r, 0.25 * r, (m12 + m21) / r, (m02 - m20) / r]
    else:
        r = math.sqrt(1.0 + m22 - m00 - m11) * 2.0
        q = [(m02 + m20) / r, (m12 + m21) / r, 0.25 * r, (m10 - m01) / r]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    sign = -1.0 if q[3] < 0 else 1.0
    return [sign * v / n for v in q]


def pos_quat_xyzw(T) -> tuple[list[float], list[float]]:
    """(4, 4) pose -> (position [x, y, z], quaternion [x, y, z, w], w >= 0), as lists for PyBullet calls."""
    return [float(T[0][3]), float(T[1][3]), float(T[2][3])], matrix_to_quat_xyzw(T)


def rotvec(R: np.ndarray) -> np.ndarray:
    """SO(3) logarithm as a rotation vector; exact near 0, falls back to scipy near pi."""
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = float(np.linalg.norm(v))
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    theta = math.atan2(s, c)
    if theta > 3.0:
        return se3.matrix_to_rotvec(R)
    if s < 1e-12:
        return v
    return v * (theta / s)


def rot(rv: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation vector -> matrix."""
    theta = float(np.linalg.norm(rv))
    if theta < 1e-12:
        return np.eye(3)
    k = rv / theta
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * (K @ K)


def inv(T: np.ndarray) -> np.ndarray:
    return se3.inv(T)


def scale_motion(T: np.ndarray, factor: float) -> np.ndarray:
    """Like se3.scale_motion: rotation vector and translation both times factor."""
    out = np.eye(4)
    out[:3, :3] = rot(rotvec(T[:3, :3]) * factor)
    out[:3, 3] = T[:3, 3] * factor
    return out
