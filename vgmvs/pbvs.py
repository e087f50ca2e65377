"""Pose-based visual servoing: the paper's control law (Sec. III-B, eq:cam_to_ee)."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from vgmvs import se3
from vgmvs.interfaces import Controller
from vgmvs.types import Estimate, EstimationError, RelativePose


class PbvsConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    gain: float = Field(1.0, gt=0, le=1)  # fraction of the predicted increment taken per tick (paper: 1)


class PbvsController(Controller):
    """T_e_e0 = T_e_c @ T_c_c0 @ inv(T_e_c), optionally shortened by ``gain`` along its geodesic."""

    name = "pbvs"

    def increment(self, estimate: Estimate) -> np.ndarray:
        if not isinstance(estimate, RelativePose):
            raise EstimationError(f"pbvs needs a RelativePose, got {type(estimate).__name__}", "wrong_estimate")
        T_e_e0 = self.T_e_c @ estimate.T_c_c0 @ se3.inv(self.T_e_c)  # eq:cam_to_ee
        gain = self.config.gain
        return T_e_e0 if gain == 1.0 else se3.exp(gain * se3.log(T_e_e0))
