"""Franka Emika Panda from pybullet_data (franka_panda/panda.urdf) with a D405-like wrist camera."""

from __future__ import annotations

import numpy as np

from vgmvs import se3
from vgmvs_pybullet.arm import ArmModel, PybulletArm
from vgmvs_pybullet.config import PandaConfig


class PandaModel(ArmModel):
    arm_joints = [0, 1, 2, 3, 4, 5, 6]
    tcp_link = 11  # panda_grasptarget: between the fingertips, z = approach axis
    finger_joints = [9, 10]
    home_q = [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785]
    # The D405 sits on the side of the hand (+x of the TCP frame, away from the finger plane), at the height
    # of the hand base, tilted so its optical axis crosses the tool axis 5 cm beyond the fingertips.
    mount_position_e = (0.065, 0.0, -0.095)
    mount_aim_e = (0.0, 0.0, 0.05)


class PandaRobot(PybulletArm):
    """``pybullet_panda``: TCP = link 11 ``panda_grasptarget``; fingers held at ``gripper_opening``."""

    name = "pybullet_panda"
    model = PandaModel()

    def __init__(self, config: PandaConfig) -> None:
        super().__init__(config)

    def _model_key(self) -> str:
        return self._urdf_path()

    @staticmethod
    def _urdf_path() -> str:
        import pybullet_data

        return f"{pybullet_data.getDataPath()}/franka_panda/panda.urdf"

    def _load(self, client: int, T_w_base: np.ndarray) -> int:
        import pybullet as p

        pos, quat = se3.to_pos_quat_xyzw(T_w_base)
        path = self._urdf_path()
        flags = p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
        flags |= p.URDF_ENABLE_CACHED_GRAPHICS_SHAPES
        return p.loadURDF(path, pos.tolist(), quat.tolist(), useFixedBase=True, flags=flags, physicsClientId=client)
