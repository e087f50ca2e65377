"""The hooks a vgmvs plugin may implement: the one file a plugin author must read.

A plugin is a module (or object) with ``@hookimpl``-decorated functions, exposed through the entry-point
group ``vgmvs`` in its ``pyproject.toml``::

    [project.entry-points.vgmvs]
    my_plugin = "my_package.plugin"
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:
    from vgmvs.plugins import Registry

hookspec = pluggy.HookspecMarker("vgmvs")
hookimpl = pluggy.HookimplMarker("vgmvs")


@hookspec
def vgmvs_register(registry: Registry) -> None:
    """Add components by name with their pydantic config classes.

    Call ``registry.add_estimator(name, cls, config_cls)``; likewise ``add_adapter``, ``add_controller``,
    ``add_robot``, ``add_camera`` (a camera a robot section nests: ``robot.camera.type``) and ``add_scene``.
    Names must be unique across all plugins.
    """


@hookspec
def vgmvs_add_commands(subparsers: Any) -> None:
    """Add CLI subcommands: ``subparsers`` is argparse's ``_SubParsersAction`` of ``vgmvs``.

    Each parser must set ``func=callable(args) -> int`` with ``set_defaults``.
    """
