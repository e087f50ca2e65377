"""The ``vgmvs calibrate hand-eye`` config: robot (+ optional simulated scene), board, pose plan, solver.

Pydantic only (no cv2 import), so a config validates fast. Lengths the user types are in millimetres and
angles in degrees (the field names say so); the code works in metres and radians.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from vgmvs.config import ComponentSection, ConfigError, format_validation_error
from vgmvs.safety import SafetyConfig

METHODS = ("tsai", "park", "horaud", "andreff", "daniilidis")  # cv2.CALIB_HAND_EYE_<NAME>


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class BoardConfig(Strict):
    """A ChArUco board: a chessboard whose white squares carry ArUco markers (OpenCV's layout)."""

    squares: tuple[int, int] = (7, 5)  # (columns, rows) of chessboard squares
    square_mm: float = Field(30.0, gt=0)  # side of one chessboard square, as printed
    marker_mm: float = Field(22.0, gt=0)  # side of one ArUco marker, as printed
    dictionary: str = "DICT_5X5_100"  # cv2.aruco predefined dictionary name
    margin_mm: float = Field(10.0, ge=0)  # white border around the pattern (board image and mesh)
    legacy_pattern: bool = False  # OpenCV < 4.6 layout of boards with an even number of rows

    @model_validator(mode="after")
    def _check(self) -> BoardConfig:
        if min(self.squares) < 2:
            raise ValueError(f"board.squares needs at least 2 columns and 2 rows, got {list(self.squares)}")
        if self.marker_mm >= self.square_mm:
            raise ValueError(f"board.marker_mm ({self.marker_mm}) must be smaller than board.square_mm "
                             f"({self.square_mm})")
        return self


class DetectConfig(Strict):
    """When a board detection counts."""

    min_corners: int = Field(8, ge=4)  # ChArUco corners needed for a board pose
    max_reprojection_px: float = Field(2.0, gt=0)  # a pose whose PnP reprojection RMS is above this is dropped


class PlanConfig(Strict):
    """Camera poses on a spherical cap around the board centre, all looking at it (docs/hand_eye.md)."""

    poses: int = Field(20, ge=3, le=100)  # poses to use (the start pose is the first)
    spares: int = Field(5, ge=0, le=50)  # extra planned poses, visited only in place of poses that fail
    start: Literal["scene", "current"] = "scene"  # scene: the scene's target pose; current: where the arm is
    distance_mm: float | None = Field(None, gt=0)  # camera to board centre; None: as seen from the start pose
    tilt_deg: tuple[float, float] = (12.0, 35.0)  # optical axis vs board normal, smallest and largest ring
    rings: int = Field(4, ge=1, le=10)  # tilt rings between tilt_deg[0] and tilt_deg[1]
    per_ring: int = Field(12, ge=3, le=36)  # azimuths per ring
    roll_deg: float = Field(25.0, ge=0, le=90)  # rotation about the optical axis: each view at -roll, 0, +roll
    # Where the board must lie in the image, as shares of (width, height): ((u0, v0), (u1, v1)). The camera aims
    # the region's centre at the board centre. Keep the gripper's fingers out of it (they hide corners).
    image_region: tuple[tuple[float, float], tuple[float, float]] = ((0.05, 0.05), (0.95, 0.95))
    settle_s: float = Field(0.3, ge=0)  # robot time to wait at each pose before the image

    @model_validator(mode="after")
    def _check(self) -> PlanConfig:
        (u0, v0), (u1, v1) = self.image_region
        if not (0 <= u0 < u1 <= 1 and 0 <= v0 < v1 <= 1):
            raise ValueError(f"plan.image_region must be ((u0, v0), (u1, v1)) with 0 <= u0 < u1 <= 1 and "
                             f"0 <= v0 < v1 <= 1, got {self.image_region}")
        lo, hi = self.tilt_deg
        if not 0 <= lo <= hi < 80:
            raise ValueError(f"plan.tilt_deg must be 0 <= low <= high < 80, got {list(self.tilt_deg)}")
        return self


class HandEyeConfig(Strict):
    """The whole ``vgmvs calibrate hand-eye`` config."""

    robot: ComponentSection
    scene: ComponentSection | None = None  # a simulator builds the board from it; omit on hardware
    board: BoardConfig = BoardConfig()
    detect: DetectConfig = DetectConfig()
    plan: PlanConfig = PlanConfig()
    method: Literal["tsai", "park", "horaud", "andreff", "daniilidis"] = "tsai"  # cv2.calibrateHandEye
    # then refine T_e_c and the board pose together on the reprojection error of every corner (beyond
    # cv2.calibrateHandEye, which sees only the per-image board poses); false: the method's answer as it is
    refine: bool = True
    min_poses: int = Field(6, ge=3)  # fewer usable poses than this is an error
    # the limits every move is checked against, around the start pose (vgmvs/safety.py, docs/safety.md): a
    # planned pose outside them is never visited
    safety: SafetyConfig = SafetyConfig()

    @model_validator(mode="after")
    def _check(self) -> HandEyeConfig:
        if self.plan.start == "scene" and self.scene is None:
            raise ValueError("plan.start 'scene' needs a scene section; on hardware set plan.start: current "
                             "and move the arm so the board is in view")
        if self.safety.dry_run:
            raise ValueError("safety.dry_run: a calibration needs the arm to move to every pose; remove it")
        if self.min_poses > self.plan.poses:
            raise ValueError(f"min_poses ({self.min_poses}) is more than plan.poses ({self.plan.poses})")
        return self


def parse_hand_eye_config(data: Any, source: str = "<config>") -> HandEyeConfig:
    """Validate a config dict; a problem is a ConfigError naming ``source`` and the field path."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a hand-eye config is a mapping with robot, board, plan, ...; got "
                          f"{type(data).__name__}")
    try:
        return HandEyeConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(source, "", err)) from None
