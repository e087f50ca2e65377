"""Registers the feature-based baselines: controller `ibvs`, estimators `orb_ibvs` and `artvs`; CLI `ibvs-bench`."""

from __future__ import annotations

from vgmvs.hookspecs import hookimpl
from vgmvs_ibvs.config import ArtVsConfig, IbvsConfig, OrbIbvsConfig


@hookimpl
def vgmvs_register(registry) -> None:
    from vgmvs_ibvs.artvs import ArtVsEstimator
    from vgmvs_ibvs.controller import IbvsController
    from vgmvs_ibvs.orb import OrbIbvsEstimator

    registry.add_controller("ibvs", IbvsController, IbvsConfig)
    registry.add_estimator("orb_ibvs", OrbIbvsEstimator, OrbIbvsConfig)
    registry.add_estimator("artvs", ArtVsEstimator, ArtVsConfig)


@hookimpl
def vgmvs_add_commands(subparsers) -> None:
    from vgmvs_ibvs.bench import register_command

    register_command(subparsers)
