"""Taught targets: a reference image and the TCP pose it was taken at, saved by ``vgmvs teach`` (docs/safety.md).

A taught folder holds::

    taught.yaml     format, the TCP pose T_w_e (the robot's own forward kinematics), K, image size, timestamp,
                    the nominal hand–eye T_e_c, the look-at point (when the teaching scene had one) and, in
                    simulation only, the ground-truth camera pose T_w_c_true (for the oracle and for checks)
    reference.png   the reference image (RGB)
    dataset/        the spiral around the target (`vgmvs teach --collect`), a vgmvs.dataset folder

The ``taught`` scene loads it: its target TCP pose is the taught pose and its reference is the taught image, so a
trial's errors are those of ``robot.ee_pose()`` against the taught pose, as in the paper's hardware experiments.
"""

from __future__ import annotations

import datetime
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field

from vgmvs import se3
from vgmvs.config import ComponentSection, ConfigError
from vgmvs.interfaces import Robot, Scene
from vgmvs.task import LinearTask, run_linear_task
from vgmvs.types import Frame

FORMAT = "vgmvs-taught"
VERSION = 1
TAUGHT_FILE = "taught.yaml"
REFERENCE_FILE = "reference.png"
DATASET_DIR = "dataset"


def _pose_doc(T: np.ndarray) -> dict[str, list[float]]:
    p, q = se3.to_pos_quat_xyzw(np.asarray(T, dtype=np.float64))
    return {"position": [float(v) for v in p], "quat_xyzw": [float(v) for v in q]}


def _pose(doc: Any, where: str) -> np.ndarray:
    try:
        return se3.from_pos_quat_xyzw(np.array(doc["position"], dtype=np.float64).reshape(3),
                                      np.array(doc["quat_xyzw"], dtype=np.float64).reshape(4))
    except (TypeError, KeyError, ValueError) as exc:
        raise ConfigError(f"{where}: expected {{position: [x, y, z], quat_xyzw: [x, y, z, w]}} ({exc})") from None


@dataclass
class Taught:
    """A loaded taught folder."""

    path: Path
    reference: Frame  # the taught image with its K and timestamp (T_w_e = the taught pose, T_w_c in simulation)
    T_w_e: np.ndarray  # taught TCP pose (world), from the robot's forward kinematics
    T_e_c: np.ndarray  # the robot's nominal hand–eye when it was taught
    look_at_w: np.ndarray | None
    meta: dict[str, Any]


def save_taught(out: str | Path, frame: Frame, T_w_e: np.ndarray, T_e_c: np.ndarray, *,
                look_at_w: np.ndarray | None = None, T_w_c_true: np.ndarray | None = None,
                extra: dict[str, Any] | None = None) -> Path:
    """Write ``taught.yaml`` and ``reference.png`` into ``out`` (created); return the yaml's path."""
    from vgmvs.dataset import _write_png

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_png(out / REFERENCE_FILE, np.ascontiguousarray(frame.rgb))
    dist = getattr(frame, "dist", None)
    doc: dict[str, Any] = {
        "format": FORMAT, "version": VERSION,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "reference": REFERENCE_FILE,
        "image_hw": list(frame.hw),
        "K": np.asarray(frame.K, dtype=np.float64).tolist(),
        "dist": None if dist is None else np.asarray(dist, dtype=np.float64).reshape(-1).tolist(),
        "timestamp": float(frame.timestamp),  # robot clock (s)
        "T_w_e": _pose_doc(T_w_e),
        "T_e_c": _pose_doc(T_e_c),
        "look_at_w": None if look_at_w is None else [float(v) for v in np.asarray(look_at_w).reshape(3)],
        "T_w_c_true": None if T_w_c_true is None else _pose_doc(T_w_c_true),
        **(extra or {}),
    }
    path = out / TAUGHT_FILE
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    tmp.replace(path)
    return path


def load_taught(folder: str | Path) -> Taught:
    """Read a taught folder; ConfigError (one line, naming the file) when it is missing or malformed."""
    from vgmvs.dataset import _read_png

    folder = Path(folder)
    path = folder / TAUGHT_FILE
    hint = f"make it with: vgmvs teach CONFIG --out {folder}"
    if not path.is_file():
        raise ConfigError(f"{path}: taught target not found; {hint}")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ConfigError(f"{path}: not a taught target (format is not {FORMAT!r}); {hint}")
    if doc.get("version") != VERSION:
        raise ConfigError(f"{path}: version {doc.get('version')!r} is not {VERSION}; teach it again ({hint})")
    image = folder / doc.get("reference", REFERENCE_FILE)
    try:
        rgb = _read_png(image)
    except FileNotFoundError:
        raise ConfigError(f"{image}: the taught reference image is missing or unreadable; {hint}") from None
    hw = tuple(doc.get("image_hw") or ())
    if rgb.shape[:2] != hw:
        raise ConfigError(f"{path}: image_hw {list(hw)} does not match {image.name} ({rgb.shape[0]}x{rgb.shape[1]})")
    T_w_e = _pose(doc.get("T_w_e"), f"{path}: T_w_e")
    T_w_c = None if doc.get("T_w_c_true") is None else _pose(doc["T_w_c_true"], f"{path}: T_w_c_true")
    dist = doc.get("dist")
    frame = Frame(rgb=rgb, K=np.array(doc["K"], dtype=np.float64), timestamp=float(doc["timestamp"]),
                  T_w_c=T_w_c, T_w_e=T_w_e.copy())
    if dist is not None and hasattr(frame, "dist"):
        frame.dist = np.array(dist, dtype=np.float64)
    look = doc.get("look_at_w")
    return Taught(path=folder, reference=frame, T_w_e=T_w_e, T_e_c=_pose(doc.get("T_e_c"), f"{path}: T_e_c"),
                  look_at_w=None if look is None else np.array(look, dtype=np.float64), meta=doc)


class TaughtSceneConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    path: str  # the folder `vgmvs teach --out` wrote
    # simulation only: the scene whose bodies make the robot's world (e.g. {type: pybullet_scene, name: ...});
    # None on hardware, where the world is the real one
    world: ComponentSection | None = None
    # the point the camera looks at from the target, for start poses: the taught one when teach saved it, else
    # this far (m) along the taught camera's optical axis
    look_at_distance_m: float = Field(0.15, gt=0)
    task: LinearTask | None = None  # the motion after convergence; None: no task motion


class TaughtScene(Scene):
    """The target is the taught TCP pose; the reference is the taught image (no capture at the target)."""

    name = "taught"

    def __init__(self, config: TaughtSceneConfig) -> None:
        self.config = config
        self.taught = load_taught(config.path)
        self.world: Scene | None = None
        if config.world is not None:
            from vgmvs.config import resolve_component
            from vgmvs.plugins import default_registry

            if config.world.type == self.name:
                raise ConfigError("scene.world.type: a taught scene cannot be its own world; name the simulated "
                                  "scene the target was taught in (e.g. pybullet_scene)")
            world = resolve_component("scene", config.world, default_registry(), "<config>", prefix="scene.world")
            self.world = world.entry.cls(world.config)
        self._robot: Robot | None = None

    def build(self, robot: Robot) -> None:
        self._robot = robot
        if self.world is not None:
            self.world.build(robot)
        err_t = se3.translation_norm(se3.inv(self.taught.T_e_c) @ np.asarray(robot.T_e_c)) * 1000.0
        if err_t > 1.0:  # the reference image was taken through another mount: estimates would be off by that much
            import warnings

            warnings.warn(f"{self.taught.path}: the robot's T_e_c differs from the taught one by {err_t:.1f} mm; "
                          "teach the target again after a new hand-eye calibration", stacklevel=2)

    @property
    def has_task(self) -> bool:
        return self.config.task is not None

    def target_ee_pose(self) -> np.ndarray:
        return self.taught.T_w_e.copy()

    def reference_frame(self) -> Frame:
        return self.taught.reference

    def look_at_point(self) -> np.ndarray:
        if self.taught.look_at_w is not None:
            return self.taught.look_at_w.copy()
        T_w_c0 = self.taught.T_w_e @ self.taught.T_e_c
        return T_w_c0[:3, 3] + self.config.look_at_distance_m * T_w_c0[:3, 2]

    def apply_disturbance(self, setting: str, rng: np.random.Generator) -> None:
        if self.world is not None and setting != "none":
            self.world.apply_disturbance(setting, rng)
        else:
            super().apply_disturbance(setting, rng)

    def run_task(self, robot: Robot, T_w_e_start: np.ndarray) -> bool | None:
        if self.config.task is None:
            return None
        return run_linear_task(robot, self.target_ee_pose(), self.config.task)


def taught_errors(T_w_e: np.ndarray, taught: Taught) -> tuple[float, float]:
    """(mm, deg) of a TCP pose from the taught one (forward kinematics against forward kinematics)."""
    d = se3.inv(taught.T_w_e) @ np.asarray(T_w_e, dtype=np.float64)
    return se3.translation_norm(d) * 1000.0, math.degrees(se3.angle(d))
