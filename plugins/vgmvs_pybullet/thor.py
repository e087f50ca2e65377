"""``pybullet_thor``: an APPROXIMATION of the Agile Robots Thor arm (no public model exists).

The arm is generated from a modified-DH (Craig) table: a 7-DOF spherical-shoulder / elbow / spherical-wrist
(S-R-S) chain sized to a Thor-class reach (shoulder to TCP ~1.05 m, wrist to flange 0.11 m), with simple
cylinder links, a Robotiq-2F-like parallel gripper and a TCP between its fingertips. Joint limits, speeds and
torques are plausible for a 7-kg-class cobot, not Thor's data sheet. Use it for relative comparisons of
methods in the RAM insertion scene, not to predict Thor's own reach or dynamics.

Row i of the table is (a_{i-1} [m], alpha_{i-1} [rad], d_i [m], theta_offset_i [rad]):
T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i + offset_i) TransZ(d_i).
"""

from __future__ import annotations

import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vgmvs import se3
from vgmvs_pybullet.arm import ArmModel, PybulletArm
from vgmvs_pybullet.config import ThorConfig

H = math.pi / 2
MDH = [  # a_{i-1}, alpha_{i-1}, d_i, theta offset
    (0.0, 0.0, 0.31, 0.0),
    (0.0, -H, 0.0, 0.0),
    (0.0, H, 0.40, 0.0),
    (0.0, -H, 0.0, 0.0),
    (0.0, H, 0.39, 0.0),
    (0.0, -H, 0.0, 0.0),
    (0.0, H, 0.0, 0.0),
]
WRIST_TO_FLANGE = 0.11  # d of the flange frame along joint 7's axis (m)
Q_LIMIT_DEG = [170, 120, 170, 120, 170, 120, 175]
QD_MAX = [1.75, 1.75, 1.75, 2.25, 2.6, 2.6, 2.6]  # rad/s
TORQUE = [200, 200, 120, 120, 50, 50, 30]  # N m
RADIUS = [0.065, 0.065, 0.055, 0.055, 0.045, 0.045, 0.04]  # link radius (m)
MASS = [4.0, 4.0, 3.0, 2.5, 2.0, 1.5, 0.6]  # kg


def mdh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array([[ct, -st, 0.0, a],
                     [st * ca, ct * ca, -sa, -sa * d],
                     [st * sa, ct * sa, ca, ca * d],
                     [0.0, 0.0, 0.0, 1.0]])


def forward_kinematics(q: np.ndarray, mdh=MDH, flange_to_tcp: float = 0.155) -> np.ndarray:
    """T_base_tcp from the table (the test checks the generated URDF against this)."""
    T = np.eye(4)
    for (a, alpha, d, off), qi in zip(mdh, q):
        T = T @ mdh_transform(a, alpha, d, qi + off)
    return T @ se3.make(t=[0.0, 0.0, WRIST_TO_FLANGE + flange_to_tcp])


def _origin(T: np.ndarray) -> str:
    xyz = " ".join(f"{v:.9g}" for v in T[:3, 3])
    with warnings.catch_warnings():  # gimbal lock is harmless here: any valid rpy of R will do
        warnings.simplefilter("ignore")
        rpy = " ".join(f"{v:.9g}" for v in Rotation.from_matrix(T[:3, :3]).as_euler("xyz"))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _segment(p: np.ndarray, radius: float, color: str, shrink: float) -> str:
    """Visual + collision cylinder from the link origin to p (link frame)."""
    length = float(np.linalg.norm(p))
    if length < 1e-6:
        return ""
    z = p / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    T = se3.make(R, p / 2)
    coll_len = max(length - 2.2 * radius, 0.01)
    return (f'<visual>{_origin(T)}<geometry><cylinder radius="{radius * 0.8:.4f}" length="{length:.5f}"/>'
            f'</geometry><material name="{color}"/></visual>'
            f'<collision>{_origin(T)}<geometry><cylinder radius="{radius * 0.8 * shrink:.4f}" '
            f'length="{coll_len:.5f}"/></geometry></collision>')


def _housing(radius: float, color: str, collide: bool = True) -> str:
    out = (f'<visual><origin xyz="0 0 0"/><geometry><cylinder radius="{radius:.4f}" length="{2 * radius:.4f}"/>'
           f'</geometry><material name="{color}"/></visual>')
    if collide:
        out += (f'<collision><origin xyz="0 0 0"/><geometry><cylinder radius="{radius * 0.9:.4f}" '
                f'length="{1.8 * radius:.4f}"/></geometry></collision>')
    return out


def _inertial(mass: float, radius: float) -> str:
    i = mass * radius * radius
    return (f'<inertial><origin xyz="0 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="{i:.6f}" iyy="{i:.6f}" izz="{i:.6f}" ixy="0" ixz="0" iyz="0"/></inertial>')


def thor_urdf(mdh=MDH, flange_to_tcp: float = 0.155, gripper_opening: float = 0.04) -> str:
    """URDF text of the Thor approximation generated from the modified-DH table."""
    if len(mdh) != 7:
        raise ValueError(f"the Thor approximation needs 7 MDH rows, got {len(mdh)}")
    parts = ['<?xml version="1.0"?>', '<robot name="thor_approx">',
             '<material name="white"><color rgba="0.92 0.92 0.9 1"/></material>',
             '<material name="blue"><color rgba="0.15 0.3 0.6 1"/></material>',
             '<material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>']
    d1 = mdh[0][2]
    parts.append(f'<link name="base">{_inertial(8.0, 0.09)}'
                 f'{_segment(np.array([0.0, 0.0, d1 - 0.07]), 0.09 / 0.8, "white", 0.9)}</link>')
    for i in range(7):
        a, alpha, d, off = mdh[i]
        T = mdh_transform(a, alpha, d, off)
        parent = "base" if i == 0 else f"link{i}"
        lo, hi = -math.radians(Q_LIMIT_DEG[i]), math.radians(Q_LIMIT_DEG[i])
        parts.append(f'<joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="link{i + 1}"/>{_origin(T)}<axis xyz="0 0 1"/>'
                     f'<limit lower="{lo:.6f}" upper="{hi:.6f}" effort="{TORQUE[i]}" velocity="{QD_MAX[i]}"/>'
                     f'<dynamics damping="0.5"/></joint>')
        if i < 6:
            a2, alpha2, d2, _ = mdh[i + 1]
            nxt = mdh_transform(a2, alpha2, d2, 0.0)[:3, 3]
        else:
            nxt = np.array([0.0, 0.0, WRIST_TO_FLANGE])
        color = "blue" if i % 2 else "white"
        parts.append(f'<link name="link{i + 1}">{_inertial(MASS[i], RADIUS[i])}{_housing(RADIUS[i], color)}'
                     f'{_segment(nxt, RADIUS[i], "white", 0.9)}</link>')
    # flange + Robotiq-2F-like gripper (fixed) + TCP between the fingertips
    parts.append(f'<joint name="flange_joint" type="fixed"><parent link="link7"/><child link="flange"/>'
                 f'<origin xyz="0 0 {WRIST_TO_FLANGE}"/></joint>')
    half = gripper_opening / 2.0
    g = []
    for xyz, size in [((0, 0, 0.015), (0.075, 0.075, 0.03)), ((0, 0, 0.065), (0.07, 0.09, 0.07))]:
        box = " ".join(map(str, size))
        pos = " ".join(map(str, xyz))
        g.append(f'<visual><origin xyz="{pos}"/><geometry><box size="{box}"/></geometry>'
                 f'<material name="dark"/></visual><collision><origin xyz="{pos}"/><geometry><box size="{box}"/>'
                 f'</geometry></collision>')
    parts.append(f'<link name="flange">{_inertial(0.9, 0.05)}{"".join(g)}</link>')
    finger_len = 0.06
    zc = flange_to_tcp + 0.01 - finger_len / 2
    for name, y in (("finger_left", half + 0.006), ("finger_right", -half - 0.006)):
        parts.append(f'<joint name="{name}_joint" type="fixed"><parent link="flange"/><child link="{name}"/>'
                     f'<origin xyz="0 {y:.5f} {zc:.5f}"/></joint>')
        parts.append(f'<link name="{name}">{_inertial(0.05, 0.02)}<visual><geometry>'
                     f'<box size="0.022 0.012 {finger_len}"/></geometry><material name="dark"/></visual>'
                     f'<collision><geometry><box size="0.02 0.01 {finger_len - 0.004}"/></geometry></collision>'
                     f'</link>')
    parts.append(f'<joint name="tcp_joint" type="fixed"><parent link="flange"/><child link="tcp"/>'
                 f'<origin xyz="0 0 {flange_to_tcp}"/></joint>')
    parts.append(f'<link name="tcp">{_inertial(0.01, 0.02)}</link>')
    parts.append("</robot>")
    return "\n".join(parts)


class ThorModel(ArmModel):
    arm_joints = [0, 1, 2, 3, 4, 5, 6]
    tcp_link = 10  # joints: 7 revolute, flange, two fingers, tcp
    finger_joints: list[int] = []
    home_q = [0.0, 0.3, 0.0, 1.47, 0.0, 1.37, 0.0]  # TCP about (0.5, 0, 0.35) m, pointing down
    # camera beside the fingers (+y of the TCP frame), so a part held along x does not block its view
    mount_position_e = (0.0, 0.085, -0.10)
    mount_aim_e = (0.0, 0.0, 0.05)


class ThorRobot(PybulletArm):
    """``pybullet_thor``: 7-DOF Thor approximation from a modified-DH table (see the module docstring)."""

    name = "pybullet_thor"
    model = ThorModel()

    def __init__(self, config: ThorConfig) -> None:
        self._urdf_dir = tempfile.TemporaryDirectory(prefix="vgmvs_thor_")
        self._urdf_path = Path(self._urdf_dir.name) / "thor_approx.urdf"
        self._urdf_path.write_text(thor_urdf(config.mdh or MDH, config.flange_to_tcp, config.gripper_opening))
        super().__init__(config)

    def _load(self, client: int, T_w_base: np.ndarray) -> int:
        import pybullet as p

        pos, quat = se3.to_pos_quat_xyzw(T_w_base)
        flags = p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT | p.URDF_USE_INERTIA_FROM_FILE
        return p.loadURDF(str(self._urdf_path), pos.tolist(), quat.tolist(), useFixedBase=True, flags=flags,
                          physicsClientId=client)

    def close(self) -> None:
        super().close()
        self._urdf_dir.cleanup()
