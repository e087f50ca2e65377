"""A pose as it is written in YAML: position in metres and an XYZW quaternion."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict

from vgmvs import se3


class PoseSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # metres
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # normalised on use

    def matrix(self) -> np.ndarray:
        return se3.from_pos_quat_xyzw(np.array(self.position), np.array(self.quat_xyzw))
