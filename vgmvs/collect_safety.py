"""The safety limits of a collection (``safety:`` in a collect config): the run's limits, fitted to the spiral.

A run's defaults (docs/safety.md) bound a servo trial; a sweep is planned, so its limits follow from the plan: a
limit left ``null`` (the default) is the planned sweep's own maximum with a margin, so a collection that follows
its spiral never stops, and one that leaves it (a runaway, a jump between IK branches, a wrong axis) does. A
value set in YAML is kept as given; on hardware set the box to the cell.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field, model_validator

from vgmvs import se3
from vgmvs.safety import SafetyConfig

# margins over the planned maxima: relative for speeds, absolute for the pose limits
SPEED_FACTOR = 1.5
LINEAR_SPEED_MARGIN = 0.02  # m/s
ANGULAR_SPEED_MARGIN_DEG = 5.0  # deg/s
DISTANCE_MARGIN_M = 0.03
ANGLE_MARGIN_DEG = 10.0
STEP_FACTOR = 4.0  # commands are planned points; the TCP they are sent from lags by a tick or two


class CollectSafetyConfig(SafetyConfig):
    """``safety:`` of ``vgmvs collect`` / ``vgmvs teach --collect``; ``null`` limits are fitted to the spiral."""

    max_distance_m: float | None = Field(None, gt=0)  # null: the sweep's farthest point + 3 cm
    max_angle_deg: float | None = Field(None, gt=0, le=180)  # null: its largest turn from the target + 10 deg
    # null: the lag capture.max_path_error_* allows plus 4 x the largest planned step, at least the run's 25 mm /
    # 12 deg; without a path-error limit, the whole sweep (every goal is a point of the plan, bounded above)
    max_step_t_mm: float | None = Field(None, gt=0)
    max_step_R_deg: float | None = Field(None, gt=0)
    max_linear_speed: float | None = Field(None, gt=0)  # null: 1.5 x the planned peak + 0.02 m/s
    max_angular_speed_deg: float | None = Field(None, gt=0)  # null: 1.5 x the planned peak + 5 deg/s
    max_missing_frames: int = Field(1, ge=1)  # every frame of the sweep is a dataset row: the first gap stops it

    @model_validator(mode="after")
    def _moves(self) -> CollectSafetyConfig:
        if self.dry_run:
            raise ValueError("dry_run: a collection must move the arm along the spiral; unset it")
        return self

    def fit(self, spiral: Any, capture: Any) -> SafetyConfig:
        """The limits for this ``spiral`` (a ConicalSpiral) commanded as ``capture`` (a CaptureConfig) says."""
        plan = planned_maxima(spiral, capture.control_hz)
        distance = plan["distance_m"] + DISTANCE_MARGIN_M
        angle = min(180.0, plan["angle_deg"] + ANGLE_MARGIN_DEG)
        lag_mm = 2000.0 * distance if capture.max_path_error_mm is None else capture.max_path_error_mm
        lag_deg = 180.0 if capture.max_path_error_deg is None else capture.max_path_error_deg
        fitted = {
            "max_distance_m": distance,
            "max_angle_deg": angle,
            "max_step_t_mm": max(25.0, lag_mm + STEP_FACTOR * plan["step_mm"]),
            "max_step_R_deg": min(180.0, max(12.0, lag_deg + STEP_FACTOR * plan["step_deg"])),
            "max_linear_speed": SPEED_FACTOR * plan["linear_speed"] + LINEAR_SPEED_MARGIN,
            "max_angular_speed_deg": SPEED_FACTOR * plan["angular_speed_deg"] + ANGULAR_SPEED_MARGIN_DEG,
        }
        values = self.model_dump()
        for key, value in fitted.items():
            if values[key] is None:
                values[key] = value
        return SafetyConfig.model_validate(values)


def planned_maxima(spiral: Any, control_hz: float) -> dict[str, float]:
    """Farthest distance and turn from the apex, largest step between commands and peak speeds of the sweep."""
    n = max(2, min(int(math.ceil(spiral.duration * control_hz)) + 1, 20001))
    times = np.linspace(0.0, spiral.duration, n)
    poses = [spiral.T_w_e(t) for t in times]
    T_w_e0 = spiral.T_w_e(0.0)
    dist = max(se3.translation_norm(se3.inv(T_w_e0) @ T) for T in poses)
    angle = max(se3.angle(se3.inv(T_w_e0) @ T) for T in poses)
    steps = [se3.inv(a) @ b for a, b in zip(poses[:-1], poses[1:])]
    dt = times[1] - times[0]
    step_t = max(se3.translation_norm(d) for d in steps)
    step_R = max(se3.angle(d) for d in steps)
    per_command = max(1.0, dt * control_hz)  # the sampling may be coarser than the control rate (long sweeps)
    return {"distance_m": dist, "angle_deg": math.degrees(angle), "step_mm": step_t * 1000.0 / per_command,
            "step_deg": math.degrees(step_R) / per_command, "linear_speed": step_t / dt,
            "angular_speed_deg": math.degrees(step_R) / dt}
