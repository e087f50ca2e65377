"""Plain data that flows through the servo loop: images in, estimates out, one record per tick.

Frames follow DESIGN.md: poses are (4, 4) float64 ``T_a_b`` (pose of b in a), metres and radians inside,
OpenCV camera axes, quaternions XYZW.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np


class EstimationError(RuntimeError):
    """An estimator could not produce an estimate for this frame (too few features, NaN, ...).

    The loop counts these; ``reason`` is a short machine-readable word (e.g. "few_features").
    """

    def __init__(self, message: str, reason: str = "estimator_failed") -> None:
        super().__init__(message)
        self.reason = reason


class RobotError(RuntimeError):
    """A robot refused or could not follow a command. ``reason`` is one of REASONS' robot words."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason

    def describe(self) -> str:
        """``reason: message``, without the reason twice when the message already starts with it."""
        text = str(self)
        return text if text.startswith(f"{self.reason}:") or text == self.reason else f"{self.reason}: {text}"


class FrameError(RuntimeError):
    """No usable camera frame for this tick (none arrived in time, or a stale one). Cameras raise it from
    ``capture()``; the loop skips the tick and the safety layer stops the trial after a few in a row."""

    def __init__(self, message: str, reason: str = "frame_missing") -> None:
        super().__init__(message)
        self.reason = reason


# Why a run ended. "converged" is the only success; the others are non-convergence as data.
REASONS = ("converged", "timeout", "estimator_failed", "unreachable", "collision", "workspace", "joint_limit",
           # hardware arms (plugins/vgmvs_hardware): a vendor reflex / protective or emergency stop, a lost link
           "reflex", "protective_stop", "emergency_stop", "connection_lost", "robot_error", "camera")


@dataclass
class Frame:
    """One camera image and what is known about it at exposure time."""

    rgb: np.ndarray  # (H, W, 3) uint8 RGB
    K: np.ndarray  # (3, 3) intrinsics in pixels; pixel (0, 0) is the centre of the top-left pixel
    timestamp: float  # seconds, exposure midpoint, same clock as robot states
    depth: np.ndarray | None = None  # (H, W) float metric z-depth (m), when the camera has it
    T_w_c: np.ndarray | None = None  # ground-truth camera pose at exposure (simulation only)
    T_w_e: np.ndarray | None = None  # robot TCP pose at exposure, when known
    # ground-truth pose of the task's target object at exposure (simulation only): an oracle anchors on it, so
    # its truth stays right when a dynamic disturbance moves the object after the reference was captured
    T_w_o: np.ndarray | None = None
    # lens distortion of the image as delivered, OpenCV order (k1, k2, p1, p2, k3[, ...]); None: no distortion
    # model known (simulated cameras render an ideal pinhole)
    dist: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.rgb.ndim != 3 or self.rgb.shape[2] != 3 or self.rgb.dtype != np.uint8:
            raise ValueError(f"Frame.rgb must be (H, W, 3) uint8, got {self.rgb.shape} {self.rgb.dtype}")
        if np.asarray(self.K).shape != (3, 3):
            raise ValueError(f"Frame.K must be (3, 3), got {np.asarray(self.K).shape}")

    @property
    def hw(self) -> tuple[int, int]:
        return int(self.rgb.shape[0]), int(self.rgb.shape[1])


@dataclass
class RelativePose:
    """A PBVS estimate: the reference camera c0 expressed in the current camera c (paper eq:relative_pose).

    ``metric`` is False for scale-ambiguous models (raw VGGT-Ω); a metric adapter makes it True.
    """

    T_c_c0: np.ndarray  # (4, 4)
    metric: bool = True
    info: dict[str, Any] = field(default_factory=dict)  # estimator-specific diagnostics (JSON-friendly)


@dataclass
class PointFeatures:
    """An IBVS estimate: matched points in normalized image coordinates (x = (u - cx) / fx, ...)."""

    s: np.ndarray  # (N, 2) current normalized points
    s_star: np.ndarray  # (N, 2) desired (reference) normalized points
    Z: np.ndarray | None = None  # (N,) current depths (m), from the depth image when available
    Z_star: np.ndarray | None = None  # (N,) desired depths (m)
    uv: np.ndarray | None = None  # (N, 2) current pixels, for recordings
    uv_star: np.ndarray | None = None  # (N, 2) reference pixels, for recordings
    info: dict[str, Any] = field(default_factory=dict)


Estimate = Union[RelativePose, PointFeatures]


@dataclass
class StepRecord:
    """What happened at one control tick. Results, plots and recordings are all computed from these."""

    k: int  # tick index from 0
    t_sim: float  # simulated time (s) at capture
    T_w_e: np.ndarray  # TCP pose at capture
    ok: bool  # the estimator produced an estimate
    T_e_e0: np.ndarray | None = None  # increment from the controller (paper eq:cam_to_ee), before clamping
    T_e_e0_cmd: np.ndarray | None = None  # increment actually commanded, after the per-tick clamp
    T_w_e_cmd: np.ndarray | None = None  # commanded TCP goal (paper eq:command)
    e_t_mm: float | None = None  # ground-truth TCP translation error to the target at capture
    e_R_deg: float | None = None  # ground-truth TCP rotation error to the target at capture
    estimate_ms: float = 0.0  # wall time of estimate + adapter + controller
    tick_ms: float = 0.0  # wall time of the whole tick (capture, estimate, command, advance)
    failure: str | None = None  # reason word when ok is False
    n_features: int | None = None  # IBVS: number of matched points
    # symmetric inference (vggt_omega `symmetric: true`): the two frame orders' disagreement and agreement score
    sym_dt: float | None = None  # translation, the estimate's units (m after a metric adapter)
    sym_dR_deg: float | None = None
    confidence: float | None = None

    @property
    def increment_t_mm(self) -> float | None:
        return None if self.T_e_e0 is None else float(np.linalg.norm(self.T_e_e0[:3, 3]) * 1000.0)

    @property
    def increment_R_deg(self) -> float | None:
        if self.T_e_e0 is None:
            return None
        from vgmvs.se3 import angle

        return float(np.degrees(angle(self.T_e_e0)))

    def as_row(self) -> dict[str, Any]:
        """Flat, CSV-friendly view (poses as position + XYZW quaternion)."""
        from vgmvs.se3 import to_pos_quat_xyzw

        row: dict[str, Any] = {"k": self.k, "t_sim": self.t_sim, "ok": self.ok, "failure": self.failure or ""}
        for name in ("T_w_e", "T_w_e_cmd"):
            T = getattr(self, name)
            p, q = to_pos_quat_xyzw(T) if T is not None else (np.full(3, np.nan), np.full(4, np.nan))
            row.update({f"{name}_{a}": v for a, v in zip(("x", "y", "z"), p)})
            row.update({f"{name}_q{a}": v for a, v in zip("xyzw", q)})
        row["increment_t_mm"] = self.increment_t_mm
        row["increment_R_deg"] = self.increment_R_deg
        row["e_t_mm"] = self.e_t_mm
        row["e_R_deg"] = self.e_R_deg
        row["n_features"] = self.n_features
        row["estimate_ms"] = self.estimate_ms
        row["tick_ms"] = self.tick_ms
        row["sym_dt"] = self.sym_dt
        row["sym_dR_deg"] = self.sym_dR_deg
        row["confidence"] = self.confidence
        return row


@dataclass
class RunResult:
    """The outcome of one servo trial, derived from its StepRecords (see ``from_records``)."""

    converged: bool
    reason: str
    iterations: int
    e_t_mm: float | None
    e_R_deg: float | None
    success: bool | None
    steps: list[StepRecord]
    T_w_e_final: np.ndarray
    T_w_e0: np.ndarray | None
    sim_time_s: float
    wall_time_s: float
    info: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-friendly headline numbers (no per-step data)."""
        ms = [s.tick_ms for s in self.steps]
        return {
            "converged": self.converged,
            "reason": self.reason,
            "iterations": self.iterations,
            "e_t_mm": self.e_t_mm,
            "e_R_deg": self.e_R_deg,
            "success": self.success,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "median_tick_ms": float(np.median(ms)) if ms else None,
            **self.info,
        }
