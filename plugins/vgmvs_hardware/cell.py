"""``real_cell``: the scene of a real robot cell for ``vgmvs teach``: no simulated bodies and no target of its own.

On hardware the world is the real one and the target is taught (``vgmvs teach``, then ``scene: {type: taught}``).
This scene gives teach nothing to build and no look-at point, so the taught scene looks along the taught camera's
optical axis (``look_at_distance_m``) instead of at a point made up for a simulated scene.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict

from vgmvs.config import ConfigError
from vgmvs.interfaces import Scene


class RealCellConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RealCell(Scene):
    name = "real_cell"

    def __init__(self, config: RealCellConfig) -> None:
        self.config = config

    def target_ee_pose(self) -> np.ndarray:
        raise ConfigError("scene real_cell has no target of its own: teach one (`vgmvs teach CONFIG --out DIR`, "
                          "without --goto-target) and run with scene: {type: taught, path: DIR}")
