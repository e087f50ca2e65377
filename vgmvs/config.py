"""Run configs: YAML -> pydantic, ``--set a.b=c`` overrides, per-component validation.

A run config has the sections ``scene``, ``robot``, ``estimator``, ``adapter`` (optional), ``controller``,
``loop``, ``trial``, ``record`` and ``safety``. Component sections pick a registered component with ``type``;
their other fields are validated by that component's own config class (``extra="forbid"``), so a typo fails with
its path.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError

from vgmvs.plugins import Entry, Registry, RegistryError
from vgmvs.safety import SafetyConfig

COMPONENT_SECTIONS = ("scene", "robot", "estimator", "adapter", "controller")


class ConfigError(ValueError):
    """A config that cannot be used; the message names the file and the field path."""


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ComponentSection(BaseModel):
    """``{type: name, ...options}``: options are checked later by the component's own config class."""

    model_config = ConfigDict(extra="allow")
    type: str

    def options(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class NestedComponent(ComponentSection):
    """A component section inside another component's config, e.g. ``robot.camera: {type: realsense, ...}``.

    A component config class declares a field of a subclass (``CameraSection``); ``resolve_component`` validates
    it together with its parent and keeps the result, and the parent component calls ``build()``.
    """

    kind: ClassVar[str]
    _resolved: ResolvedComponent | None = PrivateAttr(None)

    def build(self) -> Any:
        """The component, built from the options validated with the run config (else from the default
        registry, for a config class used on its own)."""
        if self._resolved is None:
            from vgmvs.plugins import default_registry

            self._resolved = resolve_component(self.kind, self, default_registry(), "<config>", prefix=self.kind)
        return self._resolved.entry.cls(self._resolved.config)


class CameraSection(NestedComponent):
    """``camera: {type: NAME, ...}`` inside a robot section: a registered Camera (``registry.add_camera``)."""

    kind: ClassVar[str] = "camera"


class LoopConfig(Strict):
    """Stopping rules and safety clamps of the servo loop (paper Sec. III-B)."""

    rate_hz: float = Field(30.0, gt=0)  # control rate; dt = 1 / rate_hz of robot time per tick
    tau_t_mm: float = Field(0.3, gt=0)  # converged when |t(T_e_e0)| < tau_t_mm ...
    tau_R_deg: float = Field(0.3, gt=0)  # ... and angle(T_e_e0) < tau_R_deg
    timeout_s: float = Field(60.0, gt=0)  # simulated seconds before "timeout" (paper: one minute)
    max_consecutive_failures: int = Field(10, ge=1)  # estimator failures in a row before "estimator_failed"
    max_step_t_mm: float = Field(20.0, gt=0)  # per-tick clamp on the commanded translation
    max_step_R_deg: float = Field(10.0, gt=0)  # per-tick clamp on the commanded rotation
    settle_s: float = Field(0.0, ge=0)  # robot time to wait after convergence before the task motion
    # which TCP pose the increment is applied to (beyond the paper; docs/loop.md): "current", the pose when the
    # command is sent (paper eq:command), or "capture", the pose at the frame's exposure (Frame.T_w_e), which
    # is where the estimate was measured: with frames that arrive late (robot.realism's frame delay) the
    # paper's rule applies an old error to a pose that has moved since
    command_from: Literal["current", "capture"] = "current"
    # Premature-convergence guard (beyond the paper; the defaults are the paper's rule, docs/loop.md). A tick
    # "counts" when its increment is below tau_t_mm / tau_R_deg and the estimate passes every gate set below;
    # the loop converges after `converge_ticks` counting ticks in a row (ticks that do not count are commanded).
    converge_ticks: int = Field(1, ge=1)  # consecutive counting ticks needed (paper: 1)
    # gates on a symmetric estimator's info (vggt_omega `symmetric: true`); None = off. An estimate without the
    # key is a configuration error. Disagreement is measured in the camera frame, in the estimate's units
    max_disagreement_mm: float | None = Field(None, gt=0)  # info["sym_dt"] (m after a metric adapter) below this
    max_disagreement_deg: float | None = Field(None, gt=0)  # info["sym_dR_deg"] below this
    min_confidence: float | None = Field(None, ge=0, le=1)  # info["confidence"] at least this (scale-free)


class TrialConfig(Strict):
    """Where the trial starts and which evaluation setting applies (paper Sec. IV-C)."""

    perturbation: Literal["none", "small", "large", "far"] = "large"
    seed: int = 0  # seeds the start pose and disturbances: the same seed gives the same trial
    setting: str = "none"  # "none" | "occlusion_25" | "occlusion_50" | "dynamic" (scene-dependent)


class RecordConfig(Strict):
    """What the run leaves behind besides result.json / steps.csv."""

    rerun: str | None = None  # write a rerun recording (.rrd) to this path
    rerun_live: bool | str = False  # stream to a viewer: True for the default address, or "host:port"
    plot: bool = True  # write plot.png of increments and errors over the steps


class RunConfig(Strict):
    scene: ComponentSection
    robot: ComponentSection
    estimator: ComponentSection
    adapter: ComponentSection | None = None
    controller: ComponentSection = ComponentSection(type="pbvs")
    loop: LoopConfig = LoopConfig()
    trial: TrialConfig = TrialConfig()
    record: RecordConfig = RecordConfig()
    safety: SafetyConfig = SafetyConfig()  # hard limits, stops and dry run (vgmvs/safety.py, docs/safety.md)


@dataclass
class ResolvedComponent:
    entry: Entry
    config: BaseModel


def format_validation_error(source: str, prefix: str, err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        path = ".".join(str(p) for p in (prefix, *e["loc"]) if p != "")
        where = f"{source}: {path}" if path else source
        if e["type"] == "extra_forbidden":
            lines.append(f"{where}: unknown field")
            continue
        msg = e["msg"].removeprefix("Value error, ")  # a validator's own message says what is wrong
        got = repr(e.get("input"))
        lines.append(f"{where}: {msg}" + (f" (got {got})" if len(got) <= 80 else ""))  # not a whole section
    return "\n".join(lines)


_format_validation_error = format_validation_error  # older private name, still imported by some modules


def set_path(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``data['a']['b'] = value`` for ``dotted='a.b'``, creating dicts on the way."""
    keys = dotted.split(".")
    node = data
    for key in keys[:-1]:
        child = node.get(key)
        if child is None:
            child = node[key] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"--set {dotted}: {key!r} is not a section (it holds {child!r})")
        node = child
    node[keys[-1]] = value


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` strings; values are parsed as YAML (so 0.5, true, [1, 2] work)."""
    data = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected key.path=value")
        key, raw = item.split("=", 1)
        set_path(data, key.strip(), yaml.safe_load(raw))
    return data


def load_yaml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or " ".join(str(exc).split())
        raise ConfigError(f"{path}: not valid YAML{where}: {what}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of sections")
    return data


def parse_run_config(data: dict[str, Any], source: str = "<config>") -> RunConfig:
    try:
        return RunConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(source, "", err)) from None


def load_run_config(path: str | Path, overrides: list[str] | None = None) -> RunConfig:
    data = apply_overrides(load_yaml(path), overrides or [])
    return parse_run_config(data, str(path))


def resolve_component(kind: str, section: ComponentSection, registry: Registry, source: str,
                      prefix: str | None = None) -> ResolvedComponent:
    """Look the section's ``type`` up and validate its options with the component's config class."""
    prefix = prefix or kind
    try:
        entry = registry.get(kind, section.type)
    except RegistryError as exc:
        raise ConfigError(f"{source}: {prefix}.type: {exc}") from None
    try:
        config = entry.config_cls.model_validate(section.options())
    except ValidationError as err:
        raise ConfigError(format_validation_error(source, prefix, err)) from None
    for name in type(config).model_fields:  # nested components (robot.camera) are checked with their parent
        value = getattr(config, name)
        if isinstance(value, NestedComponent):
            value._resolved = resolve_component(value.kind, value, registry, source, f"{prefix}.{name}")
    return ResolvedComponent(entry, config)


def resolve_run_config(cfg: RunConfig, registry: Registry, source: str = "<config>") -> dict[str, ResolvedComponent]:
    """Validate every component section; raise one ConfigError that lists all problems."""
    resolved: dict[str, ResolvedComponent] = {}
    problems: list[str] = []
    for kind in COMPONENT_SECTIONS:
        section = getattr(cfg, kind)
        if section is None:
            continue
        try:
            resolved[kind] = resolve_component(kind, section, registry, source)
        except ConfigError as exc:
            problems.append(str(exc))
    if problems:
        raise ConfigError("\n".join(problems))
    return resolved
