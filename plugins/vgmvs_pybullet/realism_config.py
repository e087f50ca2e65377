"""The realism profile's YAML block, ``robot.realism`` (pydantic only: config.py reads it, realism.py applies it).

Each default says where it comes from: [D405] the Intel RealSense D405 datasheet, [Intel-RMS] Intel's depth RMS
error formula (RealSense "Tuning depth cameras for best performance"), [Franka] the Franka Emika Panda
datasheet, [paper] the paper's set-up (Sec. IV-A/B), [estimate] a value chosen here, with the reason
(docs/realism.md).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class SensorRealism(BaseModel):
    """The D405's colour image and depth (both from its global-shutter OV9782 stereo imagers [D405])."""

    model_config = ConfigDict(extra="forbid")
    shutter: Literal["global"] = "global"  # [D405] global shutter: the whole frame exposes at once (no skew)
    # fixed (manual) exposure, auto exposure off; replaces camera.exposure_ms (image stamp, blur length).
    # [estimate] 8 ms: a lit work cell at f/2; under a frame period (33 ms at 30 Hz [paper]) with margin
    exposure_ms: float = Field(8.0, gt=0, le=100)
    motion_blur: bool = True  # blur along each pixel's flow from the camera's motion over the exposure
    max_blur_taps: int = Field(12, ge=2, le=64)  # most resampled copies averaged (one per pixel of blur)
    # shot noise: variance in grey levels = signal (DN) / electrons_per_dn, i.e. Poisson in electrons.
    # [estimate] 16 e-/DN (a ~4 ke- full well of a 3 um pixel at a gain of ~1); the datasheet gives none
    electrons_per_dn: float = Field(16.0, gt=0)
    read_noise_dn: float = Field(1.0, ge=0)  # [estimate] read + quantisation noise, grey levels (std)
    # per-frame gain (std, %): mains flicker under a fixed exposure that is not a multiple of 10 ms [estimate]
    gain_jitter_pct: float = Field(1.0, ge=0)
    # depth noise std = z^2 * subpixel / (focal_px * baseline) [Intel-RMS]; baseline 18 mm and 87 deg depth
    # HFOV at 1280x720 (focal 674 px) [D405]; subpixel 0.08, Intel's figure for a textured scene [Intel-RMS]
    depth_subpixel: float = Field(0.08, ge=0)
    depth_baseline_mm: float = Field(18.0, gt=0)
    depth_focal_px: float = Field(674.0, gt=0)
    # [D405] nearer pixels have no depth (NaN): ideal range 7-50 cm; Min-Z 70 mm at 848x480 (55 mm at 640x360,
    # 100 mm at 1280x720)
    depth_min_m: float = Field(0.07, ge=0)


class TimingRealism(BaseModel):
    """Latency between the image and the arm."""

    model_config = ConfigDict(extra="forbid")
    # the frame the loop gets was captured this many capture() calls (= camera frames, the loop calling once a
    # tick at the camera's 30 Hz [paper]) before. [estimate] 1, the least the 1-2 allows: the paper's
    # loop applies each increment whole to the current pose (eq:command) and converges in ~27 ticks [paper];
    # with 2 frames that loop is unstable (x_k+1 = x_k - x_k-2) and limit-cycles here (docs/realism.md)
    frame_delay_frames: int = Field(1, ge=0, le=8)
    # a command reaches the arm's motion generator this much later, rounded up to a physics step. [estimate]
    # 8 ms: the Panda's FCI runs at 1 kHz and wants < 1 ms round trips [Franka]; a Cartesian controller and the
    # PC-side stack in between add a few ms
    control_latency_ms: float = Field(8.0, ge=0, le=200)


class ArmRealism(BaseModel):
    """Joint tracking: the motors follow their targets with an error that wanders (Ornstein-Uhlenbeck)."""

    model_config = ConfigDict(extra="forbid")
    # std per joint (deg). [estimate] from the Panda's pose repeatability of +-0.1 mm [Franka]: with ~1 m of
    # lever arm summed over the joints, 0.0025 deg per joint gives ~0.05 mm TCP std (2 sigma ~ 0.1 mm)
    joint_error_deg: float = Field(0.0025, ge=0)
    joint_error_tau_s: float = Field(0.1, gt=0)  # correlation time of the error (s) [estimate]


class CalibrationRealism(BaseModel):
    """The lens is not a pinhole, and the K the estimator is given is not the true one."""

    model_config = ConfigDict(extra="forbid")
    # Brown-Conrady (OpenCV order k1, k2, p1, p2, k3) of the true lens: the image is distorted by it and no
    # estimator here undistorts (Frame.dist carries it, as a RealSense frame does). [estimate] of the order of a
    # RealSense factory calibration of a wide (87 deg) lens; each D405 reports its own [D405]
    distortion: tuple[float, float, float, float, float] = (-0.05, 0.06, 0.0003, 0.0006, -0.02)
    focal_error_pct: float = 0.5  # Frame.K's fx, fy are this much too large [estimate: factory calibration]
    principal_point_error_px: tuple[float, float] = (0.8, -0.6)  # Frame.K's cx, cy offsets [estimate], pixels


class RealismConfig(BaseModel):
    """``robot.realism``: the realistic profile; each part may be null (off)."""

    model_config = ConfigDict(extra="forbid")
    sensor: SensorRealism | None = SensorRealism()
    timing: TimingRealism | None = TimingRealism()
    arm: ArmRealism | None = ArmRealism()
    calibration: CalibrationRealism | None = CalibrationRealism()
    seed: int = 0  # seeds the noise streams (with the pose of each reset)
