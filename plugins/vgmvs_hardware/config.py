"""Config classes of the hardware components. Pydantic only (no SDK import), so YAML validates fast.

Each class checks in a validator that its SDK is installed: without the extra, choosing the component is one
error line naming the ``pip install "vgmvs[...]"`` to run (``vgmvs.extras``).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from vgmvs.config import CameraSection
from vgmvs.extras import Extra
from vgmvs.poseconfig import PoseSpec

REALSENSE = Extra("realsense", ("pyrealsense2",), ("pyrealsense2",))
# franky wraps libfranka; pylibfranka must not be imported in the same process (both register the same types)
FRANKA = Extra("franka", ("franky",), ("franky-control",))
UR = Extra("ur", ("rtde_control", "rtde_receive", "dashboard_client"), ("ur_rtde",))

# Colour modes of the D405 this plugin offers (rows, columns) -> frame rates (Hz); the paper ran 480x640.
REALSENSE_MODES: dict[tuple[int, int], tuple[int, ...]] = {(480, 640): (5, 15, 30, 60, 90), (720, 1280): (5, 15, 30)}


class RealsenseConfig(BaseModel):
    """An Intel RealSense (D405 in the paper) colour stream, optionally with depth aligned to it."""

    model_config = ConfigDict(extra="forbid")
    serial: str | None = None  # the camera's serial number (`rs-enumerate-devices`); None: the only one connected
    image_hw: tuple[int, int] = (480, 640)  # colour resolution (rows, columns): 480x640 or 720x1280
    fps: int = 30  # colour frame rate (Hz): 5/15/30/60/90 at 480x640, up to 30 at 720x1280
    depth: bool = False  # also stream depth, aligned to the colour image, into Frame.depth (metres)
    # Auto exposure and white balance run for `settle_frames` frames at start, then their values are locked, so
    # the image does not change brightness or tint while servoing (the reference was taken with them).
    lock_exposure: bool = True
    settle_frames: int = Field(30, ge=0)
    exposure_us: float | None = Field(None, gt=0)  # fixed exposure (µs) instead of the settled one
    gain: float | None = Field(None, ge=0)  # fixed analogue gain with exposure_us
    white_balance_k: float | None = Field(None, gt=0)  # fixed white balance (K) instead of the settled one
    timeout_ms: int = Field(1000, gt=0)  # a frame that does not arrive within this is a camera error

    @model_validator(mode="after")
    def _check(self) -> RealsenseConfig:
        REALSENSE.require("camera type 'realsense'")
        rates = REALSENSE_MODES.get(tuple(self.image_hw))
        if rates is None:
            modes = ", ".join(f"{h}x{w}" for h, w in REALSENSE_MODES)
            raise ValueError(f"image_hw {list(self.image_hw)} is not a colour mode offered here; use one of {modes}")
        if self.fps not in rates:
            raise ValueError(f"fps {self.fps} is not offered at {self.image_hw[0]}x{self.image_hw[1]}; use one of "
                             f"{', '.join(map(str, rates))}")
        return self


class HardwareArmConfig(BaseModel):
    """What every real arm shares: where it is, its camera and mount, and conservative Cartesian speed limits.

    The world frame of a real arm is its base frame; poses are the TCP configured on the controller.
    """

    model_config = ConfigDict(extra="forbid")
    host: str  # controller host name or IP on the robot network (configs here use the placeholder 127.0.0.1)
    camera: CameraSection = CameraSection(type="realsense")  # any registered camera: {type: realsense, ...}
    # Camera pose in the TCP frame (T_e_c): the hand–eye calibration (`vgmvs calibrate hand-eye`). Required: a
    # wrong mount turns every increment of the loop (paper eq:cam_to_ee).
    mount: PoseSpec
    max_linear_speed: float = Field(0.05, gt=0, le=0.5)  # TCP speed limit while servoing (m/s)
    max_angular_speed: float = Field(0.25, gt=0, le=2.0)  # TCP angular speed limit while servoing (rad/s)
    reset_speed: float = Field(0.05, gt=0, le=0.25)  # TCP speed of the blocking moves of reset() (m/s)
    reset_timeout_s: float = Field(60.0, gt=0)  # a reset move that takes longer is a robot error
    reset_tol_mm: float = Field(1.0, gt=0)  # a reset that ends farther than this from its goal is an error
    # Frame.T_w_e is the TCP pose at the frame's exposure, interpolated in a history of measured poses this long
    # (s); false: the pose read when the frame arrived (a few ms later; loop.command_from: capture uses it)
    pose_at_exposure: bool = True
    pose_history_s: float = Field(0.5, gt=0)


class FrankaConfig(HardwareArmConfig):
    """A Franka Panda / FR3 through FCI with franky (franky-control)."""

    # scales franky's velocity, acceleration and jerk limits for every motion (0, 1]; small is safe
    relative_dynamics_factor: float = Field(0.1, gt=0, le=1)
    realtime: bool = True  # require a real-time kernel (libfranka's RealtimeConfig.Enforce); False: Ignore
    collision_torque_nm: float = Field(20.0, gt=0)  # joint torque that triggers a reflex (franky's default)
    collision_force_n: float = Field(30.0, gt=0)  # Cartesian force that triggers a reflex (franky's default)
    recover: bool = True  # reset() calls libfranka's automatic error recovery after a reflex

    @model_validator(mode="after")
    def _installed(self) -> FrankaConfig:
        FRANKA.require("robot type 'franka'")
        return self


class URConfig(HardwareArmConfig):
    """A Universal Robots arm (CB3 / e-Series) through RTDE with ur_rtde."""

    frequency_hz: float = Field(500.0, gt=0, le=500)  # RTDE and servo rate: 500 on e-Series, 125 on CB3
    servo_lookahead_s: float = Field(0.1, ge=0.03, le=0.2)  # servoL lookahead (smooths the target stream)
    servo_gain: float = Field(300.0, ge=100, le=2000)  # servoL proportional gain
    reset_acceleration: float = Field(0.5, gt=0, le=1.2)  # moveL acceleration of reset() (m/s^2)
    # reset() after a protective stop: unlock it through the dashboard server (the controller allows it 5 s
    # after the stop) and upload the control script again
    recover: bool = True

    @model_validator(mode="after")
    def _installed(self) -> URConfig:
        UR.require("robot type 'ur'")
        return self
