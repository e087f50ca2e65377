"""A third-party estimator plugin, exactly as CONTRIBUTING.md shows it.

`translation_oracle` knows where the reference camera is but not how it is turned: it returns the true
translation of T_c_c0 and no rotation.
"""

from pydantic import BaseModel, ConfigDict

from vgmvs import se3
from vgmvs.hookspecs import hookimpl
from vgmvs.interfaces import Estimator
from vgmvs.types import EstimationError, Frame, RelativePose


class TranslationOracleConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    gain: float = 1.0  # multiplies the returned translation


class TranslationOracle(Estimator):
    def __init__(self, config: TranslationOracleConfig) -> None:
        self.config = config
        self.T_w_c0 = None

    def set_reference(self, frame: Frame) -> None:
        self.T_w_c0 = frame.T_w_c

    def estimate(self, frame: Frame) -> RelativePose:
        if frame.T_w_c is None:
            raise EstimationError("needs ground truth", reason="no_ground_truth")
        T_c_c0 = se3.inv(frame.T_w_c) @ self.T_w_c0
        return RelativePose(se3.make(t=self.config.gain * T_c_c0[:3, 3]), metric=True)


@hookimpl
def vgmvs_register(registry):
    registry.add_estimator("translation_oracle", TranslationOracle, TranslationOracleConfig)
