"""A pose as it is written in YAML: position in metres and an XYZW quaternion."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, model_validator

from vgmvs import se3


class PoseSpec(BaseModel):
    """``{position: [x, y, z], quat_xyzw: [x, y, z, w]}``; a robot's ``mount`` may instead name the YAML file
    ``vgmvs calibrate hand-eye`` wrote (``mount: runs/hand_eye/hand_eye.yaml``): its ``T_e_c`` is the pose."""

    model_config = ConfigDict(extra="forbid")
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # metres
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # normalised on use

    @model_validator(mode="before")
    @classmethod
    def _from_calibration_file(cls, data: Any) -> Any:
        if not isinstance(data, str):
            return data
        from vgmvs.calibration.procedure import load_hand_eye  # a ConfigError (ValueError) names the file

        position, quat = se3.to_pos_quat_xyzw(load_hand_eye(data))
        return {"position": position.tolist(), "quat_xyzw": quat.tolist()}

    def matrix(self) -> np.ndarray:
        return se3.from_pos_quat_xyzw(np.array(self.position), np.array(self.quat_xyzw))
