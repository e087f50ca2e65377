"""The core's own components, registered through the same entry-point group as any plugin."""

from vgmvs.hookspecs import hookimpl
from vgmvs.pbvs import PbvsConfig, PbvsController


@hookimpl
def vgmvs_register(registry) -> None:
    registry.add_controller("pbvs", PbvsController, PbvsConfig)
