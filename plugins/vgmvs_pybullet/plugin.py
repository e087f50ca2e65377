"""Registers pybullet_panda, pybullet_thor and pybullet_scene, and the ``vgmvs sim`` commands."""

from __future__ import annotations

from vgmvs.hookspecs import hookimpl
from vgmvs_pybullet.config import PandaConfig, PybulletSceneConfig, ThorConfig


@hookimpl
def vgmvs_register(registry) -> None:
    from vgmvs_pybullet.panda import PandaRobot
    from vgmvs_pybullet.scene import PybulletScene
    from vgmvs_pybullet.thor import ThorRobot

    registry.add_robot("pybullet_panda", PandaRobot, PandaConfig)
    registry.add_robot("pybullet_thor", ThorRobot, ThorConfig)
    registry.add_scene("pybullet_scene", PybulletScene, PybulletSceneConfig)


@hookimpl
def vgmvs_add_commands(subparsers) -> None:
    from vgmvs_pybullet.bench_tick import register

    register(subparsers)
