"""Plugin loading (pluggy + entry points) and the registry of named components."""

from __future__ import annotations

import importlib.metadata
import os
from dataclasses import dataclass, field
from typing import Any

import pluggy

from vgmvs import hookspecs

KINDS = ("estimator", "adapter", "controller", "robot", "camera", "scene")
FIRST_PARTY_DISTRIBUTION = "vgmvs"
# Set to 1 to load only vgmvs' own plugins (tests use this to stay independent of what else is installed).
DISABLE_AUTOLOAD_ENV = "VGMVS_DISABLE_PLUGIN_AUTOLOAD"


class RegistryError(ValueError):
    """A component name is registered twice or is unknown."""


@dataclass(frozen=True)
class Entry:
    """One registered component: its class, its config class and who registered it."""

    name: str
    kind: str
    cls: type
    config_cls: type
    plugin: str
    distribution: str


@dataclass
class LoadReport:
    loaded: list[str] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)  # (plugin name, "ErrorType: message")
    distributions: dict[str, str] = field(default_factory=dict)  # plugin name -> distribution providing it


class Registry:
    """Named components by kind, filled by the plugins' ``vgmvs_register`` hooks."""

    def __init__(self) -> None:
        self.entries: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}
        self.report = LoadReport()
        self._current: tuple[str, str] = ("<direct>", "")

    def _add(self, kind: str, name: str, cls: type, config_cls: type) -> None:
        table = self.entries[kind]
        if name in table:
            raise RegistryError(
                f"{kind} {name!r} registered by both {table[name].plugin!r} and {self._current[0]!r}"
            )
        table[name] = Entry(name, kind, cls, config_cls, *self._current)

    def add_estimator(self, name: str, cls: type, config_cls: type) -> None:
        self._add("estimator", name, cls, config_cls)

    def add_adapter(self, name: str, cls: type, config_cls: type) -> None:
        self._add("adapter", name, cls, config_cls)

    def add_controller(self, name: str, cls: type, config_cls: type) -> None:
        self._add("controller", name, cls, config_cls)

    def add_robot(self, name: str, cls: type, config_cls: type) -> None:
        self._add("robot", name, cls, config_cls)

    def add_scene(self, name: str, cls: type, config_cls: type) -> None:
        self._add("scene", name, cls, config_cls)

    def add_camera(self, name: str, cls: type, config_cls: type) -> None:
        """A Camera; selected inside a robot section: ``robot: {type: ..., camera: {type: name, ...}}``."""
        self._add("camera", name, cls, config_cls)

    def get(self, kind: str, name: str) -> Entry:
        """The entry for ``name``; RegistryError listing the available names otherwise."""
        table = self.entries[kind]
        if name not in table:
            available = ", ".join(sorted(table)) or "(none)"
            hint = ""
            if self.report.failed:
                hint = " (plugins that failed to load: " + ", ".join(n for n, _ in self.report.failed) + ")"
            raise RegistryError(f"unknown {kind} type {name!r}; available {kind}s: {available}{hint}")
        return table[name]

    def names(self, kind: str) -> list[str]:
        return sorted(self.entries[kind])


def _distribution_of(ep: importlib.metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return dist.metadata["Name"] if dist is not None else "?"


def plugin_manager(extra_plugins: list[tuple[str, Any]] | None = None) -> tuple[pluggy.PluginManager, LoadReport]:
    """A PluginManager with every ``vgmvs`` entry point registered, one at a time.

    A plugin that raises on import is reported in the LoadReport and skipped; the rest still load.
    ``extra_plugins`` are (name, module-or-object) pairs registered after the entry points (tests).
    """
    pm = pluggy.PluginManager("vgmvs")
    pm.add_hookspecs(hookspecs)
    report = LoadReport()
    first_party_only = os.environ.get(DISABLE_AUTOLOAD_ENV, "") not in ("", "0")
    seen: set[str] = set()
    for ep in importlib.metadata.entry_points(group="vgmvs"):
        dist = _distribution_of(ep)
        if ep.name in seen or (first_party_only and dist != FIRST_PARTY_DISTRIBUTION):
            continue
        seen.add(ep.name)
        try:
            pm.register(ep.load(), name=ep.name)
            report.loaded.append(ep.name)
            report.distributions[ep.name] = dist
        except Exception as exc:  # one broken plugin must not hide the others
            report.failed.append((ep.name, f"{type(exc).__name__}: {exc}"))
    for name, plugin in extra_plugins or []:
        pm.register(plugin, name=name)
        report.loaded.append(name)
    return pm, report


def build_registry(pm: pluggy.PluginManager | None = None, report: LoadReport | None = None) -> Registry:
    """Call every plugin's ``vgmvs_register`` into a fresh Registry (each plugin's failures are isolated)."""
    if pm is None:
        pm, report = plugin_manager()
    registry = Registry()
    registry.report = report or LoadReport()
    for name, plugin in pm.list_name_plugin():
        impl = getattr(plugin, "vgmvs_register", None)
        if impl is None:
            continue
        registry._current = (name, registry.report.distributions.get(name, "?"))
        try:
            impl(registry=registry)
        except RegistryError:
            raise
        except Exception as exc:
            registry.report.failed.append((name, f"{type(exc).__name__} in vgmvs_register: {exc}"))
    registry._current = ("<direct>", "")
    return registry


_DEFAULT: Registry | None = None


def default_registry() -> Registry:
    """The registry built from installed plugins, built once per process."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = build_registry()
    return _DEFAULT
