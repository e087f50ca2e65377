"""The scene YAML schema (pydantic). A scene is data: a user adds one with a YAML file, no Python.

Frames: world z up, the robot base at the world origin unless the robot config moves it. Every pose is a
``position`` (m) and ``rpy_deg`` (roll, pitch, yaw in degrees, fixed axes: R = Rz(yaw) Ry(pitch) Rx(roll))
relative to ``parent`` / ``relative_to`` (a body name) or to the world when that is empty. Sizes are full
extents in metres. See docs/simulation.md for a walk-through.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from vgmvs import se3
from vgmvs.config import ConfigError, format_validation_error, load_yaml
from vgmvs.task import LinearTask
from vgmvs_pybullet.contact_spec import ContactSpec

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]
SETTINGS = ("none", "occlusion_25", "occlusion_50", "dynamic")


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def rpy_matrix(rpy_deg: Vec3) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", np.radians(rpy_deg)).as_matrix()


class Placement(Strict):
    position: Vec3 = (0.0, 0.0, 0.0)  # m, in the parent's frame
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)  # deg, fixed-axis roll/pitch/yaw in the parent's frame

    def matrix(self) -> np.ndarray:
        return se3.make(rpy_matrix(self.rpy_deg), self.position)


class TextureSpec(Strict):
    """A procedural texture (or an image file). Colours are 0-255 RGB."""

    kind: Literal["flat", "noise", "brushed", "checker", "pcb", "image"] = "noise"
    color: Vec3 = (180.0, 180.0, 180.0)
    color2: Vec3 | None = None  # checker: second colour; pcb: trace colour
    contrast: float = Field(0.2, ge=0, le=2)  # relative brightness variation
    scale_px: float = Field(16.0, gt=0)  # feature size in texture pixels
    density: int = Field(40, ge=0)  # pcb: number of traces
    size: int = Field(256, ge=8, le=2048)  # texture side in pixels
    seed: int = 0
    path: str | None = None  # kind "image": PNG/JPG, relative to the scene file


class BodySpec(Placement):
    """One static body. ``parent`` makes its pose relative to another body (it moves with it)."""

    name: str
    shape: Literal["box", "cylinder", "sphere", "mesh"] = "box"
    size: Vec3 | None = None  # box: full extents (m)
    radius: float | None = Field(None, gt=0)  # cylinder / sphere (m)
    length: float | None = Field(None, gt=0)  # cylinder along its z (m)
    mesh: str | None = None  # OBJ file relative to the scene file
    mesh_scale: Vec3 = (1.0, 1.0, 1.0)
    parent: str | None = None
    color: RGBA = (0.7, 0.7, 0.7, 1.0)  # 0-1 RGBA (multiplies the texture)
    texture: str | None = None  # name in the scene's ``textures``
    collision: bool = True  # False: visual only (the arm passes through it, e.g. an occluding sheet)
    specular: float = Field(0.0, ge=0)  # specular coefficient (shiny plastics, metal)

    @model_validator(mode="after")
    def _geometry(self) -> BodySpec:
        need = {"box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",), "mesh": ("mesh",)}
        missing = [f for f in need[self.shape] if getattr(self, f) is None]
        if missing:
            raise ValueError(f"body {self.name!r}: shape {self.shape} needs {', '.join(missing)}")
        return self


class ScatterSpec(Strict):
    """Many small boxes (or cylinders) on a parent's top face: a dense arrangement of components, seeded."""

    name: str  # prefix of the generated body names
    parent: str
    count: int = Field(40, ge=0)
    top_z: float  # height of the parent's top face in its frame (m)
    region: tuple[tuple[float, float], tuple[float, float]]  # ((x_min, y_min), (x_max, y_max)) in the parent
    keepout: list[tuple[float, float, float, float]] = []  # (x_min, y_min, x_max, y_max) rectangles to avoid
    size_min: Vec3 = (0.003, 0.003, 0.001)
    size_max: Vec3 = (0.02, 0.02, 0.008)
    cylinder_fraction: float = Field(0.2, ge=0, le=1)  # share of round parts (capacitors)
    colors: list[RGBA] = [(0.1, 0.1, 0.1, 1.0)]
    collision: bool = True
    seed: int = 0


class FrameRef(Placement):
    """A pose (or point) relative to a body: it follows the body when the dynamic setting moves it."""

    relative_to: str | None = None


class DynamicSpec(Strict):
    """The object moved after the reference capture: a planar shift of several cm plus a small yaw."""

    body: str  # the root moved (its children follow)
    translation_mm: tuple[float, float] = (30.0, 50.0)  # magnitude range of the shift in the world xy plane
    direction_deg: tuple[float, float] = (0.0, 360.0)  # range of the shift's direction (world, from +x)
    yaw_deg: float = Field(5.0, ge=0)  # rotation about the world z axis through the body origin, |yaw| <= this
    nominal_mm: tuple[float, float] = (40.0, 0.0)  # shift used when the scene config is not seeded
    nominal_yaw_deg: float = 0.0


class SceneSpec(Strict):
    name: str
    description: str = ""
    robot: str | None = None  # the robot the scene is made for (a different one only warns)
    textures: dict[str, TextureSpec] = {}
    bodies: list[BodySpec] = []
    scatter: list[ScatterSpec] = []
    held: list[BodySpec] = []  # parts held in the gripper; poses relative to the TCP (no parent)
    target: FrameRef  # TCP pose at which the reference image is taken
    look_at: FrameRef  # the target point (position only) the start-pose sampler orients the camera to
    task: LinearTask = LinearTask()  # the predefined motion after convergence and its success tolerance
    target_object: list[str] = []  # bodies whose pixels count for occlusion (default: the dynamic group)
    occluders: dict[str, list[BodySpec]] = {}  # "occlusion_25" / "occlusion_50" -> bodies added
    dynamic: DynamicSpec | None = None
    occlusion_tolerance: float = Field(0.1, ge=0, le=0.5)  # tests: |hidden fraction - nominal| allowed
    contact: ContactSpec | None = None  # a held part that touches, the F/T reading, the force task (issue 26)

    @model_validator(mode="after")
    def _references(self) -> SceneSpec:
        names = [b.name for b in self.bodies]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"body names must be unique, repeated: {sorted(dup)}")
        known = set(names)
        for b in self.bodies:
            if b.parent is not None and b.parent not in known:
                raise ValueError(f"body {b.name!r}: parent {b.parent!r} is not a body (have {sorted(known)})")
            if b.texture is not None and b.texture not in self.textures:
                raise ValueError(f"body {b.name!r}: texture {b.texture!r} is not in textures "
                                 f"(have {sorted(self.textures)})")
        for s in self.scatter:
            if s.parent not in known:
                raise ValueError(f"scatter {s.name!r}: parent {s.parent!r} is not a body")
        for h in self.held:
            if h.parent is not None:
                raise ValueError(f"held part {h.name!r}: poses are relative to the TCP, remove parent")
        for label, ref in (("target", self.target), ("look_at", self.look_at)):
            if ref.relative_to is not None and ref.relative_to not in known:
                raise ValueError(f"{label}.relative_to {ref.relative_to!r} is not a body")
        for key, bodies in self.occluders.items():
            if key not in ("occlusion_25", "occlusion_50"):
                raise ValueError(f"occluders: key {key!r} unknown; use occlusion_25 or occlusion_50")
            for b in bodies:
                if b.parent is not None and b.parent not in known:
                    raise ValueError(f"occluder {b.name!r}: parent {b.parent!r} is not a body")
        if self.dynamic is not None and self.dynamic.body not in known:
            raise ValueError(f"dynamic.body {self.dynamic.body!r} is not a body")
        for n in self.target_object:
            if n not in known:
                raise ValueError(f"target_object: {n!r} is not a body")
        if self.contact is not None and self.contact.part not in [h.name for h in self.held]:
            raise ValueError(f"contact.part {self.contact.part!r} is not a held part (have "
                             f"{[h.name for h in self.held]})")
        return self

    def settings(self) -> list[str]:
        out = ["none", *sorted(self.occluders)]
        if self.dynamic is not None:
            out.append("dynamic")
        return out


def scenes_dir() -> Path:
    """The bundled scenes (``scenes/`` at the repository root; ``vgmvs_data/scenes`` in a wheel)."""
    from vgmvs.resources import folder

    return folder("scenes")


def bundled_scenes() -> list[str]:
    return sorted(p.stem for p in scenes_dir().glob("*.yaml"))


def load_scene_spec(name: str | None = None, path: str | Path | None = None) -> tuple[SceneSpec, Path]:
    """(spec, folder its relative paths resolve from) for a bundled scene name or a YAML path."""
    if path is None:
        if name is None:
            raise ValueError("give a scene name or a path")
        path = scenes_dir() / f"{name}.yaml"
        if not path.is_file():
            raise ValueError(f"no bundled scene {name!r}; bundled: {', '.join(bundled_scenes()) or '(none)'}; "
                             "or set scene.path to your own YAML")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scene file {path} not found")
    data = load_yaml(path)  # ConfigError (a ValueError) for bad YAML or a non-mapping top level
    try:
        return SceneSpec.model_validate(data), path.parent
    except ValidationError as err:
        raise ConfigError(format_validation_error(str(path), "", err)) from None
