"""Plan the calibration poses: camera views of the board with spread-out rotations that the arm can take.

Candidates sit on a spherical cap around the board centre at the start view's distance, in ``rings`` tilt
rings (optical axis vs board normal) of ``per_ring`` azimuths, each rolled about the optical axis by -roll,
0 and +roll, all looking at the board centre. The start pose comes first; then farthest-point sampling
in rotation: each next pose is the visible candidate whose smallest rotation to the poses already chosen is
largest, and a candidate the robot refuses (``check``: unreachable, joint limit, collision) is skipped. That
keeps the relative rotations between poses large and their axes spread, which AX = XB needs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vgmvs import se3
from vgmvs.calibration.config import BoardConfig, PlanConfig


@dataclass
class PlannedPose:
    T_w_e: np.ndarray  # TCP goal
    T_w_c: np.ndarray  # the camera there under the nominal mount
    tilt_deg: float
    azimuth_deg: float
    roll_deg: float


@dataclass
class Plan:
    poses: list[PlannedPose]
    refused: dict[str, int] = field(default_factory=dict)  # reason -> candidates the robot refused
    not_visible: int = 0  # candidates whose board would leave the image
    candidates: int = 0


def board_outline_b(spec: BoardConfig) -> np.ndarray:
    """(4, 3) outer corners of the pattern in the board frame (m)."""
    w, h = spec.squares[0] * spec.square_mm / 1000.0, spec.squares[1] * spec.square_mm / 1000.0
    return np.array([[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, h, 0.0], [0.0, h, 0.0]])


def board_in_view(T_w_c: np.ndarray, T_w_b: np.ndarray, spec: BoardConfig, K: np.ndarray, hw: tuple[int, int],
                  region: tuple[tuple[float, float], tuple[float, float]]) -> bool:
    """All four pattern corners in front of the camera and inside ``region`` (shares of the image size)."""
    pts = (T_w_b[:3, :3] @ board_outline_b(spec).T).T + T_w_b[:3, 3]
    T_c_w = se3.inv(T_w_c)
    pc = pts @ T_c_w[:3, :3].T + T_c_w[:3, 3]
    if np.any(pc[:, 2] <= 1e-3):
        return False
    u = K[0, 0] * pc[:, 0] / pc[:, 2] + K[0, 2]
    v = K[1, 1] * pc[:, 1] / pc[:, 2] + K[1, 2]
    h, w = hw
    (u0, v0), (u1, v1) = region
    return bool(np.all((u >= u0 * w) & (u <= u1 * w) & (v >= v0 * h) & (v <= v1 * h)))


def aim_rotation(K: np.ndarray, hw: tuple[int, int], region: tuple[tuple[float, float], tuple[float, float]]
                 ) -> np.ndarray:
    """Q (3, 3) with Q @ ray = z for the camera ray through the region's centre: a camera rotated by it
    (R @ Q) sees along R's z at that pixel instead of the image centre."""
    h, w = hw
    (u0, v0), (u1, v1) = region
    u, v = 0.5 * (u0 + u1) * w, 0.5 * (v0 + v1) * h
    ray = np.array([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], 1.0])
    ray /= np.linalg.norm(ray)
    axis = np.cross(ray, [0.0, 0.0, 1.0])
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return np.eye(3)
    return se3.rotvec_to_matrix(axis / s * math.atan2(s, ray[2]))


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def candidate_views(T_w_c_start: np.ndarray, T_w_b: np.ndarray, centre_b: np.ndarray, distance: float,
                    cfg: PlanConfig, Q: np.ndarray) -> list[tuple[np.ndarray, float, float, float]]:
    """(T_w_c, tilt deg, azimuth deg, roll deg) on the cap; roll 0 keeps the start view's image x axis as
    close as the new viewing direction allows (the arm's wrist stays near where it was). ``Q``: aim_rotation."""
    centre = T_w_b[:3, :3] @ centre_b + T_w_b[:3, 3]
    normal = -T_w_b[:3, 2]  # board z points into the board: the printed side faces -z
    if normal @ (T_w_c_start[:3, 3] - centre) < 0:
        normal = -normal
    u = T_w_b[:3, 0]
    v = np.cross(normal, u)
    x_start = T_w_c_start[:3, 0]
    rolls = (-cfg.roll_deg, 0.0, cfg.roll_deg) if cfg.roll_deg > 0 else (0.0,)
    out = []
    tilts = np.linspace(*cfg.tilt_deg, cfg.rings) if cfg.rings > 1 else [cfg.tilt_deg[1]]
    for r, tilt in enumerate(tilts):
        for k in range(cfg.per_ring):
            az = 2.0 * math.pi * (k + 0.5 * (r % 2)) / cfg.per_ring
            t = math.radians(tilt)
            direction = math.cos(t) * normal + math.sin(t) * (math.cos(az) * u + math.sin(az) * v)
            z = -direction
            x = x_start - (x_start @ z) * z
            if np.linalg.norm(x) < 1e-6:
                continue
            x /= np.linalg.norm(x)
            R = np.stack([x, np.cross(z, x), z], axis=1)
            for roll in rolls:
                out.append((se3.make(R @ _rz(math.radians(roll)) @ Q, centre + distance * direction), float(tilt),
                            math.degrees(az), roll))
    return out


def plan_poses(T_w_e_start: np.ndarray, T_e_c: np.ndarray, T_w_b: np.ndarray, spec: BoardConfig, K: np.ndarray,
               hw: tuple[int, int], cfg: PlanConfig, check: Callable[[np.ndarray], str | None],
               distance: float | None = None, spares: int = 0) -> Plan:
    """Up to ``cfg.poses + spares`` poses in visiting order, the start first; the spares stand in for poses
    that fail when visited. ``T_w_b``: the board as seen from the start under the nominal mount ``T_e_c``;
    ``check(T_w_e)``: why the robot cannot rest there, or None."""
    from vgmvs.calibration.charuco import board_centre_b

    centre_b = board_centre_b(spec)
    T_w_c_start = T_w_e_start @ T_e_c
    centre = T_w_b[:3, :3] @ centre_b + T_w_b[:3, 3]
    if distance is None:
        distance = float(np.linalg.norm(T_w_c_start[:3, 3] - centre))
    plan = Plan([PlannedPose(T_w_e_start.copy(), T_w_c_start, 0.0, 0.0, 0.0)])
    views = candidate_views(T_w_c_start, T_w_b, centre_b, distance, cfg, aim_rotation(K, hw, cfg.image_region))
    plan.candidates = len(views)
    pool = []
    for T_w_c, tilt, az, roll in views:
        if board_in_view(T_w_c, T_w_b, spec, K, hw, cfg.image_region):
            pool.append(PlannedPose(T_w_c @ se3.inv(T_e_c), T_w_c, tilt, az, roll))
        else:
            plan.not_visible += 1
    R_pool = np.array([c.T_w_c[:3, :3] for c in pool]).reshape(-1, 3, 3)
    gaps = _angles(R_pool, T_w_c_start[:3, :3])  # each candidate's smallest rotation to the chosen poses
    while len(pool) and len(plan.poses) < cfg.poses + spares:
        i = int(np.argmax(gaps))
        best = pool.pop(i)
        R_pool, gaps = np.delete(R_pool, i, axis=0), np.delete(gaps, i)
        reason = check(best.T_w_e)
        if reason is None:
            plan.poses.append(best)
            gaps = np.minimum(gaps, _angles(R_pool, best.T_w_c[:3, :3]))
        else:
            plan.refused[reason] = plan.refused.get(reason, 0) + 1
    return plan


def _angles(R_stack: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation angles (rad) between each of R_stack (n, 3, 3) and R."""
    cos = (np.einsum("nij,ij->n", R_stack, R) - 1.0) / 2.0  # trace(R_k^T R) = sum of the elementwise product
    return np.arccos(np.clip(cos, -1.0, 1.0))
