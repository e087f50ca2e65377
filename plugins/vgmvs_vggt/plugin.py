"""vgmvs plugin entry point (``vggt = "vgmvs_vggt.plugin"``): components and the ``vgmvs vggt`` commands.

Nothing imported here imports torch; the estimators import it when they are built, the commands when they run.
"""

from __future__ import annotations

from vgmvs.hookspecs import hookimpl

from .estimator import VggtEstimator, VggtOmegaEstimator
from .estimator_config import VggtConfig, VggtOmegaConfig


@hookimpl
def vgmvs_register(registry) -> None:
    registry.add_estimator("vggt_omega", VggtOmegaEstimator, VggtOmegaConfig)
    registry.add_estimator("vggt", VggtEstimator, VggtConfig)


@hookimpl
def vgmvs_add_commands(subparsers) -> None:
    from .cli import add_commands

    add_commands(subparsers)
