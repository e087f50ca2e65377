"""Registers the ``realsense`` camera, the ``franka`` and ``ur`` robots and the ``real_cell`` scene. No SDK is
imported here."""

from __future__ import annotations

from vgmvs.hookspecs import hookimpl
from vgmvs_hardware.cell import RealCell, RealCellConfig
from vgmvs_hardware.config import FrankaConfig, RealsenseConfig, URConfig


@hookimpl
def vgmvs_register(registry) -> None:
    from vgmvs_hardware.franka import FrankaRobot
    from vgmvs_hardware.realsense import RealsenseCamera
    from vgmvs_hardware.ur import URRobot

    registry.add_camera("realsense", RealsenseCamera, RealsenseConfig)
    registry.add_robot("franka", FrankaRobot, FrankaConfig)
    registry.add_robot("ur", URRobot, URConfig)
    registry.add_scene("real_cell", RealCell, RealCellConfig)
