"""Registers the metric adapters: ``sim3`` (closed-form scale + rotation) and ``finetune`` (camera head + hand–eye)."""

from vgmvs.hookspecs import hookimpl
from vgmvs_adapters.finetune import FinetuneAdapter
from vgmvs_adapters.finetune_config import FinetuneConfig
from vgmvs_adapters.sim3 import Sim3Adapter, Sim3Config


@hookimpl
def vgmvs_register(registry) -> None:
    registry.add_adapter("sim3", Sim3Adapter, Sim3Config)
    registry.add_adapter("finetune", FinetuneAdapter, FinetuneConfig)
