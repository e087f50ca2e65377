"""The ``long_horizon`` run config: a run config (``run:``) plus the stages, the demonstration and the rule.

A file holds two sections: ``run`` (scene, robot, estimator, ... as in any run config; vgmvs/config.py) and
``long_horizon`` (``LongHorizon`` below). See docs/long_horizon.md for an annotated example.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from scipy.spatial.transform import Rotation

from vgmvs import se3
from vgmvs.config import ConfigError, RunConfig, apply_overrides, format_validation_error, load_yaml
from vgmvs.task import LinearTask


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Placed(_Strict):
    """A TCP pose relative to ``relative_to``: ``target`` (the stage's target TCP), ``start`` (where the stage
    starts: the previous stage's end after its task and retreat) or a scene body's name."""

    relative_to: str = "target"
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # fixed-axis roll, pitch, yaw (as in scene YAML)

    def matrix(self) -> np.ndarray:
        return se3.make(Rotation.from_euler("xyz", self.rpy_deg, degrees=True).as_matrix(), np.array(self.position))


class Grasp(_Strict):
    """What the pick leaves in the gripper. The paper's two scenes hold the plug differently (picked lying in the
    holder, inserted along the tool axis); the regrasp between them is not simulated: the named bodies jump to
    their ``hold`` poses in the TCP frame and ride with it, the ``hide`` bodies leave the scene."""

    hold: dict[str, Placed]  # body name -> pose in the TCP frame (relative_to is ignored)
    hide: list[str] = []
    gripper_opening: float | None = Field(None, gt=0)  # m; None: keep the robot's


class Stage(_Strict):
    name: str
    target: Placed | None = None  # None: the scene's target
    task: LinearTask | None = None  # None: the scene's task
    demo: list[Placed] = Field(min_length=1)  # the demonstration's waypoints; the last should be the target
    grasp: Grasp | None = None  # after a successful task motion
    retreat_mm: float = Field(0.0, ge=0)  # back along the task axis after the task (and grasp)


class SwitchingSpec(_Strict):
    level: float | None = Field(None, gt=0, lt=1)  # None: the selection level
    converged_t_mm: float = Field(5.0, gt=0)
    converged_R_deg: float = Field(2.0, gt=0)
    early: bool = True
    entry: Literal["first", "best"] = "first"  # where a start that sees no reference well enough enters the chain
    # keep an early switch only when the estimate against the new reference has this confidence or more
    # (info["confidence"]: vggt_omega with symmetric: true); None: covisibility alone decides
    min_confidence: float | None = Field(None, ge=0, le=1)


class LongHorizon(_Strict):
    stages: list[Stage] = Field(min_length=1)
    references: Literal["auto", "hand", "single"] = "auto"
    level: float = Field(0.5, gt=0, lt=1)  # the selection rule's covisibility level
    grid_px: int = Field(8, ge=1)
    step_mm: float = Field(10.0, gt=0)  # the demonstration's spacing
    step_deg: float = Field(3.0, gt=0)
    switching: SwitchingSpec = SwitchingSpec()
    # where stage 1 starts; None: run.trial.perturbation. ``far`` (vgmvs.perturbation) exists only here, since
    # the run config's trial section knows none/small/large
    perturbation: Literal["none", "small", "large", "far"] | None = None
    demo_path: str | None = None  # a folder `vgmvs long-horizon demo` wrote (demo_STAGE.npz): used, not recorded


class LongHorizonConfig(_Strict):
    run: RunConfig
    long_horizon: LongHorizon


def load_long_horizon(path: str | Path, overrides: list[str] | None = None) -> tuple[LongHorizonConfig, Path]:
    """A long-horizon config from a file or a bundled name (``long_horizon/cable_pick_insert_oracle``)."""
    from vgmvs.config import COMPONENT_SECTIONS
    from vgmvs.resources import find_config, resolve_config_paths

    file = find_config(str(path))
    data: dict[str, Any] = apply_overrides(load_yaml(file), overrides or [])
    if not isinstance(data, dict) or "run" not in data or "long_horizon" not in data:
        raise ConfigError(f"{file}: a long-horizon config has two sections, run: and long_horizon: "
                          "(docs/long_horizon.md)")
    data["run"] = resolve_config_paths(data["run"], file.parent, COMPONENT_SECTIONS)
    try:
        return LongHorizonConfig.model_validate(data), file
    except ValidationError as err:
        raise ConfigError(format_validation_error(str(file), "", err)) from None
