"""Solve AX = XB for the camera mount T_e_c (cv2.calibrateHandEye) and measure how well each pose agrees.

Eye-in-hand: the board is fixed in the world, the camera rides on the TCP. For every pose i,
``T_w_b = T_w_e[i] @ T_e_c @ T_c_b[i]`` is the same board pose; with A = inv(T_w_e[i]) T_w_e[j] and
B = T_c_b[i] inv(T_c_b[j]) that is A X = X B, X = T_e_c.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vgmvs import se3
from vgmvs.calibration.config import METHODS


def solve_hand_eye(T_w_e: list[np.ndarray], T_c_b: list[np.ndarray], method: str = "tsai") -> np.ndarray:
    """T_e_c from >= 3 TCP poses (T_w_e, ``gripper2base``) and board poses (T_c_b, ``target2cam``)."""
    import cv2

    if method not in METHODS:
        raise ValueError(f"hand-eye method {method!r} unknown; choose one of {', '.join(METHODS)}")
    if len(T_w_e) != len(T_c_b) or len(T_w_e) < 3:
        raise ValueError(f"need >= 3 pose pairs, got {len(T_w_e)} TCP and {len(T_c_b)} board poses")
    flag = getattr(cv2, f"CALIB_HAND_EYE_{method.upper()}")
    R, t = cv2.calibrateHandEye([T[:3, :3] for T in T_w_e], [T[:3, 3] for T in T_w_e],
                                [T[:3, :3] for T in T_c_b], [T[:3, 3] for T in T_c_b], method=flag)
    R = np.asarray(R, dtype=np.float64)
    u, _, vt = np.linalg.svd(R)  # the solvers' R is orthonormal to ~1e-9; make it exact
    return se3.make(u @ vt, np.asarray(t, dtype=np.float64).ravel())


@dataclass
class Consistency:
    """How well the poses agree under one T_e_c: each pose's board pose against their consensus."""

    T_w_b: np.ndarray  # consensus board pose in the world (mean rotation, mean position)
    residual_mm: np.ndarray  # (n,) distance of each pose's board centre from the consensus one
    residual_deg: np.ndarray  # (n,) angle between each pose's board rotation and the consensus one

    @property
    def rms_mm(self) -> float:
        return float(np.sqrt(np.mean(self.residual_mm ** 2)))

    @property
    def rms_deg(self) -> float:
        return float(np.sqrt(np.mean(self.residual_deg ** 2)))


def consistency(T_w_e: list[np.ndarray], T_c_b: list[np.ndarray], T_e_c: np.ndarray,
                centre_b: np.ndarray) -> Consistency:
    """The AX = XB residual per pose, as the spread of ``T_w_e[i] T_e_c T_c_b[i]`` (the board in the world):
    translation measured at the board centre ``centre_b`` (board frame, m), rotation in degrees."""
    from scipy.spatial.transform import Rotation

    boards = [Te @ T_e_c @ Tb for Te, Tb in zip(T_w_e, T_c_b)]
    centres = np.array([T[:3, :3] @ centre_b + T[:3, 3] for T in boards])
    R_mean = Rotation.from_matrix(np.array([T[:3, :3] for T in boards])).mean().as_matrix()
    c_mean = centres.mean(axis=0)
    T_w_b = se3.make(R_mean, c_mean - R_mean @ centre_b)
    res_mm = np.linalg.norm(centres - c_mean, axis=1) * 1000.0
    res_deg = np.degrees([se3.angle_between(R_mean, T[:3, :3]) for T in boards])
    return Consistency(T_w_b, res_mm, np.asarray(res_deg))


def pose_difference(T_a: np.ndarray, T_b: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(translation difference b - a in mm (3,), its norm in mm, rotation angle between them in deg)."""
    dt = (T_b[:3, 3] - T_a[:3, 3]) * 1000.0
    return dt, float(np.linalg.norm(dt)), float(np.degrees(se3.angle_between(T_a[:3, :3], T_b[:3, :3])))


def rotation_spread(T_w_c: list[np.ndarray]) -> dict[str, float]:
    """Rotation diversity of a pose set (hand–eye needs it): the smallest relative rotation between any two
    poses and between consecutive ones (deg), and how spread the relative-rotation axes are (the smallest
    singular value of the stacked unit axes of consecutive motions, 0 = all parallel, 0.58 = isotropic)."""
    n = len(T_w_c)
    if n < 2:
        return {"min_pair_deg": 0.0, "min_step_deg": 0.0, "axis_spread": 0.0}
    pair = [np.degrees(se3.angle_between(T_w_c[i][:3, :3], T_w_c[j][:3, :3])) for i in range(n)
            for j in range(i + 1, n)]
    axes = []
    steps = []
    for i in range(n - 1):
        R = T_w_c[i][:3, :3].T @ T_w_c[i + 1][:3, :3]
        rv = se3.matrix_to_rotvec(R)
        steps.append(np.degrees(np.linalg.norm(rv)))
        if np.linalg.norm(rv) > 1e-9:
            axes.append(rv / np.linalg.norm(rv))
    spread = float(np.linalg.svd(np.array(axes), compute_uv=False)[-1] / np.sqrt(len(axes))) if len(axes) >= 3 \
        else 0.0
    return {"min_pair_deg": float(min(pair)), "min_step_deg": float(min(steps)), "axis_spread": spread}


def refine_reprojection(T_w_e: list[np.ndarray], points_b: list[np.ndarray], pixels: list[np.ndarray],
                        K: list[np.ndarray], dist: list[np.ndarray | None], T_e_c0: np.ndarray,
                        T_w_b0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Jointly refine T_e_c and the board pose T_w_b by minimising the reprojection error of every detected
    corner in every image (Levenberg–Marquardt from the AX = XB solution ``T_e_c0`` and its consensus board
    pose ``T_w_b0``). One board pose for all images ties each view's tilt to the others', which a per-image
    PnP cannot. Returns (T_e_c, T_w_b, reprojection RMS px over all corners)."""
    import cv2
    from scipy.optimize import least_squares

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X = T_e_c0 @ se3.make(se3.rotvec_to_matrix(x[0:3]), x[3:6])
        B = T_w_b0 @ se3.make(se3.rotvec_to_matrix(x[6:9]), x[9:12])
        return X, B

    def residuals(x: np.ndarray) -> np.ndarray:
        X, B = unpack(x)
        out = []
        for Te, pb, px, Ki, di in zip(T_w_e, points_b, pixels, K, dist):
            T_c_b = se3.inv(Te @ X) @ B
            rvec = cv2.Rodrigues(T_c_b[:3, :3])[0]
            proj, _ = cv2.projectPoints(pb, rvec, T_c_b[:3, 3], Ki, np.zeros(5) if di is None else di)
            out.append((proj.reshape(-1, 2) - px).ravel())
        return np.concatenate(out)

    # steps of 1e-6 rad / 1e-6 m: well inside the linear range, far above the float noise of the projection
    sol = least_squares(residuals, np.zeros(12), method="lm", diff_step=1e-6, x_scale=np.full(12, 1e-3))
    X, B = unpack(sol.x)
    u, _, vt = np.linalg.svd(X[:3, :3])
    X[:3, :3] = u @ vt
    rms = float(np.sqrt(np.mean(sol.fun.reshape(-1, 2) ** 2) * 2))
    return X, B, rms
