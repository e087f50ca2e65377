"""An estimator that knows the truth: T_c_c0 from the simulator's camera poses, plus configurable errors."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from vgmvs import se3
from vgmvs.interfaces import Estimator
from vgmvs.types import EstimationError, Frame, RelativePose


class OracleConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    translation_noise_mm: float = Field(0.0, ge=0)  # std of Gaussian noise per axis
    rotation_noise_deg: float = Field(0.0, ge=0)  # std of a Gaussian rotation vector per axis
    translation_bias_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)  # added in the camera frame
    scale: float = Field(1.0, gt=0)  # multiplies the translation (a wrong scale, like an up-to-scale model)
    metric: bool = True  # what the estimate claims about its scale
    failure_rate: float = Field(0.0, ge=0, le=1)  # probability that a call raises EstimationError
    seed: int = 0


class OracleEstimator(Estimator):
    """Needs Frame.T_w_c (ground truth) on the reference and on every frame.

    When both frames also carry the target object's pose (Frame.T_w_o, filled by simulated scenes), the truth
    is taken relative to the object: in the dynamic setting the oracle then leads to the moved target.
    """

    name = "oracle"
    reads_images = False  # only the frames' poses: the runner may capture them without rendering (vgmvs/runner.py)

    def __init__(self, config: OracleConfig) -> None:
        self.config = config
        self._rng = np.random.default_rng(config.seed)
        self._T_w_c0: np.ndarray | None = None
        self._T_w_o0: np.ndarray | None = None

    def set_reference(self, frame: Frame) -> None:
        if frame.T_w_c is None:
            raise ValueError("the oracle needs the reference frame's ground-truth pose (Frame.T_w_c)")
        self._T_w_c0 = frame.T_w_c.copy()
        self._T_w_o0 = None if frame.T_w_o is None else frame.T_w_o.copy()

    def estimate(self, frame: Frame) -> RelativePose:
        if self._T_w_c0 is None:
            raise RuntimeError("set_reference() must be called before estimate()")
        if frame.T_w_c is None:
            raise EstimationError("frame has no ground-truth pose", "no_ground_truth")
        c = self.config
        if c.failure_rate > 0 and self._rng.random() < c.failure_rate:
            raise EstimationError("simulated estimator failure", "simulated_failure")
        T_c_c0 = se3.inv(frame.T_w_c) @ self._T_w_c0
        if frame.T_w_o is not None and self._T_w_o0 is not None:
            # anchored on the target object: relative to it the reference camera stays where it was, also
            # after a dynamic disturbance moved the object (world-anchored truth would ignore the move)
            T_c_c0 = se3.inv(frame.T_w_c) @ frame.T_w_o @ se3.inv(self._T_w_o0) @ self._T_w_c0
        noise_t = self._rng.normal(0.0, c.translation_noise_mm / 1000.0, 3) if c.translation_noise_mm else 0.0
        noise_R = self._rng.normal(0.0, np.radians(c.rotation_noise_deg), 3) if c.rotation_noise_deg else None
        t = (T_c_c0[:3, 3] + np.array(c.translation_bias_mm) / 1000.0 + noise_t) * c.scale
        R = T_c_c0[:3, :3] if noise_R is None else se3.rotvec_to_matrix(noise_R) @ T_c_c0[:3, :3]
        return RelativePose(T_c_c0=se3.make(R, t), metric=c.metric)
