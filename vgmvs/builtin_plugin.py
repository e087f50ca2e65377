"""The core's own components, registered through the same entry-point group as any plugin."""

from vgmvs.hookspecs import hookimpl
from vgmvs.pbvs import PbvsConfig, PbvsController
from vgmvs.taught import TaughtScene, TaughtSceneConfig


@hookimpl
def vgmvs_register(registry) -> None:
    registry.add_controller("pbvs", PbvsController, PbvsConfig)
    registry.add_scene("taught", TaughtScene, TaughtSceneConfig)  # a target taught with `vgmvs teach`
