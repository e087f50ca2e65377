"""Registers the ``realsense`` camera and the ``franka`` and ``ur`` robots. No SDK is imported here."""

from __future__ import annotations

from vgmvs.hookspecs import hookimpl
from vgmvs_hardware.config import FrankaConfig, RealsenseConfig, URConfig


@hookimpl
def vgmvs_register(registry) -> None:
    from vgmvs_hardware.franka import FrankaRobot
    from vgmvs_hardware.realsense import RealsenseCamera
    from vgmvs_hardware.ur import URRobot

    registry.add_camera("realsense", RealsenseCamera, RealsenseConfig)
    registry.add_robot("franka", FrankaRobot, FrankaConfig)
    registry.add_robot("ur", URRobot, URConfig)
