"""SE(3) / SO(3) on plain numpy arrays, one convention everywhere.

``T_a_b`` is a (4, 4) float64 homogeneous matrix: the pose of frame b expressed in frame a, so
``p_a = T_a_b @ p_b`` and ``T_a_c = T_a_b @ T_b_c``. Quaternions are XYZW (scalar last, like scipy and
the VGGT pose encoding) and are stored with ``w >= 0``. Rotation vectors (axis * angle) are in radians.
Twists are ``(v, w)``: linear velocity (m/s) first, angular velocity (rad/s) second.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

__all__ = [
    "make", "identity", "inv", "compose", "translation", "rotation",
    "quat_xyzw_to_matrix", "matrix_to_quat_xyzw", "rotvec_to_matrix", "matrix_to_rotvec",
    "from_pos_quat_xyzw", "to_pos_quat_xyzw", "angle", "angle_between", "translation_norm",
    "exp", "log", "integrate_twist", "interpolate", "look_at", "scale_motion", "check_pose",
]


def check_pose(T: np.ndarray, name: str = "T") -> np.ndarray:
    """Return T as float64 (4, 4); raise ValueError naming the shape if it is not a homogeneous pose."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a (4, 4) pose, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} contains NaN or inf")
    return T


def make(R: np.ndarray | None = None, t: np.ndarray | None = None) -> np.ndarray:
    """(3, 3) rotation and (3,) translation -> (4, 4) pose; missing parts are identity / zero."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def identity() -> np.ndarray:
    return np.eye(4)


def inv(T_a_b: np.ndarray) -> np.ndarray:
    """T_a_b -> T_b_a, using the rigid-body structure (R^T, -R^T t) instead of a general inverse."""
    R = T_a_b[:3, :3]
    t = T_a_b[:3, 3]
    T_b_a = np.eye(4)
    T_b_a[:3, :3] = R.T
    T_b_a[:3, 3] = -R.T @ t
    return T_b_a


def compose(*poses: np.ndarray) -> np.ndarray:
    """compose(T_a_b, T_b_c, ...) -> T_a_z (left to right matrix product)."""
    out = np.eye(4)
    for T in poses:
        out = out @ T
    return out


def translation(T: np.ndarray) -> np.ndarray:
    return np.array(T[:3, 3], dtype=np.float64)


def rotation(T: np.ndarray) -> np.ndarray:
    return np.array(T[:3, :3], dtype=np.float64)


def translation_norm(T: np.ndarray) -> float:
    """|t| of a pose, in the pose's units (metres inside vgmvs)."""
    return float(np.linalg.norm(T[:3, 3]))


def quat_xyzw_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion XYZW -> (3, 3) rotation. Raises ValueError if | |q| - 1 | > 1e-6."""
    q = np.asarray(q_xyzw, dtype=np.float64).reshape(4)
    n = np.linalg.norm(q)
    if abs(n - 1.0) > 1e-6:
        raise ValueError(f"quaternion must have unit norm, got |q| = {n:.8f} (normalise it first)")
    return Rotation.from_quat(q).as_matrix()


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> (4,) unit quaternion XYZW with w >= 0."""
    q = Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat()
    return -q if q[3] < 0 else q


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Axis-angle (3,) in radians -> (3, 3) rotation (the SO(3) exponential)."""
    return Rotation.from_rotvec(np.asarray(rotvec, dtype=np.float64).reshape(3)).as_matrix()


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> axis-angle (3,) in radians with angle in [0, pi] (the SO(3) logarithm)."""
    return Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_rotvec()


def from_pos_quat_xyzw(position: np.ndarray, q_xyzw: np.ndarray) -> np.ndarray:
    """Position (3,) metres + quaternion XYZW (normalised here) -> (4, 4) pose."""
    q = np.asarray(q_xyzw, dtype=np.float64).reshape(4)
    return make(Rotation.from_quat(q / np.linalg.norm(q)).as_matrix(), position)


def to_pos_quat_xyzw(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(4, 4) pose -> (position (3,), quaternion XYZW (4,) with w >= 0)."""
    return translation(T), matrix_to_quat_xyzw(T[:3, :3])


def angle(T_or_R: np.ndarray) -> float:
    """Rotation angle in radians, in [0, pi], of a (4, 4) pose or a (3, 3) rotation."""
    R = np.asarray(T_or_R)[:3, :3]
    # arccos of the trace is ill-conditioned near 0; the rotation-vector norm is not.
    return float(np.linalg.norm(Rotation.from_matrix(R).as_rotvec()))


def angle_between(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle (radians) between two rotations (or the rotation parts of two poses)."""
    return angle(np.asarray(R_a)[:3, :3].T @ np.asarray(R_b)[:3, :3])


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _left_jacobian(phi: np.ndarray) -> np.ndarray:
    """SO(3) left Jacobian V(phi), mapping the twist's linear part to the pose translation."""
    theta = np.linalg.norm(phi)
    W = _skew(phi)
    if theta < 1e-6:  # Taylor expansion: avoids 0/0 in the closed form
        return np.eye(3) + 0.5 * W + W @ W / 6.0
    a = (1.0 - np.cos(theta)) / theta**2
    b = (theta - np.sin(theta)) / theta**3
    return np.eye(3) + a * W + b * W @ W


def exp(xi: np.ndarray) -> np.ndarray:
    """SE(3) exponential of a twist xi = (rho, phi) (6,) -> (4, 4) pose."""
    xi = np.asarray(xi, dtype=np.float64).reshape(6)
    rho, phi = xi[:3], xi[3:]
    return make(rotvec_to_matrix(phi), _left_jacobian(phi) @ rho)


def log(T: np.ndarray) -> np.ndarray:
    """SE(3) logarithm: (4, 4) pose -> twist (rho, phi) (6,), the inverse of ``exp``."""
    phi = matrix_to_rotvec(T[:3, :3])
    rho = np.linalg.solve(_left_jacobian(phi), T[:3, 3])
    return np.concatenate([rho, phi])


def integrate_twist(v_c: np.ndarray, dt: float) -> np.ndarray:
    """Constant body twist v_c = (v, w) (m/s, rad/s) held for dt seconds -> displacement T_c_c' = exp(v dt).

    This is how the IBVS baselines turn a camera velocity into a pose increment for the Cartesian controller.
    """
    return exp(np.asarray(v_c, dtype=np.float64).reshape(6) * float(dt))


def interpolate(T_a: np.ndarray, T_b: np.ndarray, alpha: float) -> np.ndarray:
    """Pose between T_a (alpha=0) and T_b (alpha=1): SLERP on rotation, linear on translation."""
    rots = Rotation.from_matrix(np.stack([T_a[:3, :3], T_b[:3, :3]]))
    R = Slerp([0.0, 1.0], rots)([float(alpha)]).as_matrix()[0]
    t = (1.0 - alpha) * T_a[:3, 3] + alpha * T_b[:3, 3]
    return make(R, t)


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera pose T_w_c (OpenCV axes: z toward target, x right, y down) at ``eye`` looking at ``target``.

    ``up`` is the world direction that should appear up in the image (so camera -y points along it as far as
    possible). Raises ValueError when eye == target; falls back to another up when up is parallel to the view.
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    if np.linalg.norm(z) < 1e-12:
        raise ValueError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    up = np.asarray(up, dtype=np.float64)
    x = np.cross(z, up)  # camera x = right = forward x up (with y down)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make(np.stack([x, y, z], axis=1), eye)


def scale_motion(T: np.ndarray, factor: float) -> np.ndarray:
    """Shrink (or grow) a displacement: translation * factor and rotation vector * factor (keeps direction)."""
    return make(rotvec_to_matrix(matrix_to_rotvec(T[:3, :3]) * factor), T[:3, 3] * factor)
