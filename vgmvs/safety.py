"""The safety layer every robot runs behind (``safety:`` in a run config; docs/safety.md).

:class:`SafeRobot` wraps the robot for a trial: every goal passes its checks before it reaches the robot's
``command`` (the workspace box, the distance and angle from the target pose, the step from the current TCP
pose), every ``advance`` is followed by a check of the measured TCP speed, and every ``capture`` by a check that
a frame arrived and is newer than the last one. A violation stops the arm (``Robot.stop``) and raises
:class:`SafetyViolation`, a ``RobotError`` whose one-line ``describe()`` the loop returns as the trial's reason
(``safety: command leaves the workspace box (x=0.930 > 0.800)``). With ``dry_run`` the checks run as usual but no
goal is sent: the arm stays where it is.

The per-tick clamp of the loop (``loop.max_step_t_mm``) shrinks a large increment; the safety step limit is the
hard bound behind it, so it must not be below the clamp (:func:`check_loop_limits`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from vgmvs import se3
from vgmvs.interfaces import Robot
from vgmvs.types import Frame, FrameError, RobotError

Vec3 = tuple[float, float, float]


class SafetyConfig(BaseModel):
    """Hard limits of a trial; a violation ends it with ``safety: ...`` and stops the arm.

    The defaults bound a runaway without getting in the way of the paper's starts (up to 30 cm and 30 deg from
    the target, plus the look-at rotation); on hardware set ``workspace_min`` / ``workspace_max`` to the cell.
    """

    model_config = ConfigDict(extra="forbid")
    # world-frame box (metres) every commanded TCP position must stay inside; None: the target +- workspace_margin_m
    workspace_min: Vec3 | None = None
    workspace_max: Vec3 | None = None
    workspace_margin_m: float = Field(0.5, gt=0)  # half size of the default box around the target TCP position
    max_distance_m: float = Field(0.45, gt=0)  # of any commanded TCP position from the target (taught) TCP pose
    max_angle_deg: float = Field(90.0, gt=0, le=180)  # of any commanded TCP orientation from the target's
    # one command against the TCP pose at the time it is sent (the loop's clamp, loop.max_step_*, is below these)
    max_step_t_mm: float = Field(25.0, gt=0)
    max_step_R_deg: float = Field(12.0, gt=0)
    # measured TCP speed between two advance() calls on the robot's clock (the simulated arms limit their goals
    # to 0.25 m/s and 57 deg/s; their large starts peak at 0.18 m/s and 53 deg/s, docs/safety.md)
    max_linear_speed: float = Field(0.3, gt=0)  # m/s
    max_angular_speed_deg: float = Field(90.0, gt=0)  # deg/s
    # camera frames in a row that are missing (capture raised FrameError or RobotError "camera") or stale
    # (timestamp not newer than the last one) before the trial stops; fewer are skipped ticks (no estimate, no
    # command)
    max_missing_frames: int = Field(3, ge=1)
    dry_run: bool = False  # run the loop on live images and report the goals, but never send one

    @model_validator(mode="after")
    def _box(self) -> SafetyConfig:
        if (self.workspace_min is None) != (self.workspace_max is None):
            raise ValueError("set both workspace_min and workspace_max, or neither (then the box is the target "
                             "+- workspace_margin_m)")
        if self.workspace_min is not None and not all(a < b for a, b in zip(self.workspace_min, self.workspace_max)):
            raise ValueError(f"workspace_min {list(self.workspace_min)} must be below workspace_max "
                             f"{list(self.workspace_max)} on every axis")
        return self

    def box(self, T_w_e0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) of the workspace box in the world frame (m) for a trial whose target TCP pose is T_w_e0."""
        if self.workspace_min is not None:
            return np.array(self.workspace_min, dtype=np.float64), np.array(self.workspace_max, dtype=np.float64)
        p0 = np.asarray(T_w_e0, dtype=np.float64)[:3, 3]
        return p0 - self.workspace_margin_m, p0 + self.workspace_margin_m


class SafetyViolation(RobotError):
    """A limit of :class:`SafetyConfig` was hit; the arm has been stopped. ``describe()`` is the one-line reason."""

    def __init__(self, message: str) -> None:
        super().__init__(message, reason="safety")


def check_loop_limits(safety: SafetyConfig, loop: Any, source: str = "<config>") -> None:
    """Raise ConfigError when the loop's clamp lets through steps the safety layer refuses (every full step
    would then stop the trial)."""
    from vgmvs.config import ConfigError

    for field, unit in (("max_step_t_mm", "mm"), ("max_step_R_deg", "deg")):
        if getattr(loop, field) > getattr(safety, field):
            raise ConfigError(f"{source}: loop.{field}: the per-tick clamp ({getattr(loop, field)} {unit}) is above "
                              f"safety.{field} ({getattr(safety, field)} {unit}); lower the clamp or raise the limit")


class SafeRobot(Robot):
    """``inner`` behind the limits of ``config`` for a trial whose target TCP pose is ``T_w_e0``.

    Attributes the wrapper does not define (a simulator's ``client``, ``fingerprint``) are the inner robot's.
    ``echo`` receives one line per goal in a dry run. ``stats`` holds the largest step and speed seen.
    """

    name = "safe"

    def __init__(self, inner: Robot, config: SafetyConfig, T_w_e0: np.ndarray,
                 echo: Callable[[str], None] | None = None) -> None:
        self.inner = inner
        self.config = config
        self.T_w_e0 = se3.check_pose(T_w_e0, "T_w_e0").copy()
        self.box_min, self.box_max = config.box(self.T_w_e0)
        self.echo = echo
        self.violation: str | None = None  # the one-line reason of the first violation, once one happened
        self._bad_frames = 0
        self._last_stamp: float | None = None
        self._last_state: tuple[float, np.ndarray] | None = None  # (robot time, TCP pose) after the last advance
        self.stats: dict[str, float | int] = {"commands": 0, "max_step_mm": 0.0, "max_step_deg": 0.0,
                                              "max_linear_speed": 0.0, "max_angular_speed_deg": 0.0,
                                              "missing_frames": 0, "stale_frames": 0}

    def __getattr__(self, name: str) -> Any:  # only called for names not found on the wrapper
        inner = self.__dict__.get("inner")
        if inner is None:
            raise AttributeError(name)
        return getattr(inner, name)

    # --- forwarded as is -------------------------------------------------------------------------------------
    @property
    def T_e_c(self) -> np.ndarray:
        return self.inner.T_e_c

    def ee_pose(self) -> np.ndarray:
        return self.inner.ee_pose()

    def time(self) -> float:
        return self.inner.time()

    def check_start(self, T_w_e: np.ndarray, look_at_w: np.ndarray | None = None) -> str | None:
        return self.inner.check_start(T_w_e, look_at_w)

    def true_T_w_c(self) -> np.ndarray | None:
        return self.inner.true_T_w_c()

    def close(self) -> None:
        self.inner.close()

    def stop(self) -> None:
        self.inner.stop()

    # --- checked ---------------------------------------------------------------------------------------------
    def _violation(self, message: str) -> SafetyViolation:
        """Stop the arm, then return the exception to raise (a failing stop must not hide the violation)."""
        try:
            self.inner.stop()
        except Exception as exc:  # noqa: BLE001 - the violation is the reason that counts
            message += f" (and stop() failed: {type(exc).__name__}: {exc})"
        violation = SafetyViolation(message)
        if self.violation is None:
            self.violation = violation.describe()
        return violation

    def check_goal(self, T_w_e_goal: np.ndarray, *, step_from: np.ndarray | None = None,
                   what: str = "command") -> tuple[float, float]:
        """Raise SafetyViolation unless the goal is inside every limit; return its step (mm, deg) from
        ``step_from`` (not checked when None). ``what`` names the goal in the message."""
        problem, step = self.goal_problem(T_w_e_goal, step_from=step_from, what=what)
        if problem is not None:
            raise self._violation(problem)
        return step

    def goal_problem(self, T_w_e_goal: np.ndarray, *, step_from: np.ndarray | None = None,
                     what: str = "command") -> tuple[str | None, tuple[float, float]]:
        """(why the goal breaks a limit or None, its step (mm, deg) from ``step_from``), without stopping the arm:
        a caller that draws goals (the views of ``vgmvs learn`` on a cell) skips a refused one instead."""
        c = self.config
        T = np.asarray(T_w_e_goal, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            return f"{what} is not a finite (4, 4) pose", (0.0, 0.0)
        p = T[:3, 3]
        for axis, value, lo, hi in zip("xyz", p, self.box_min, self.box_max):
            if value < lo or value > hi:
                rel = f"{value:.3f} < {lo:.3f}" if value < lo else f"{value:.3f} > {hi:.3f}"
                return f"{what} leaves the workspace box ({axis}={rel})", (0.0, 0.0)
        T_e0_e = se3.inv(self.T_w_e0) @ T
        dist = se3.translation_norm(T_e0_e)
        if dist > c.max_distance_m:
            return (f"{what} is {dist:.3f} m from the target pose (limit safety.max_distance_m = "
                    f"{c.max_distance_m})"), (0.0, 0.0)
        ang = math.degrees(se3.angle(T_e0_e))
        if ang > c.max_angle_deg:
            return (f"{what} is turned {ang:.1f} deg from the target pose (limit safety.max_angle_deg = "
                    f"{c.max_angle_deg})"), (0.0, 0.0)
        if step_from is None:
            return None, (0.0, 0.0)
        step = se3.inv(step_from) @ T
        step_mm, step_deg = se3.translation_norm(step) * 1000.0, math.degrees(se3.angle(step))
        if step_mm > c.max_step_t_mm:
            return (f"command steps {step_mm:.1f} mm from the current TCP pose "
                    f"(limit safety.max_step_t_mm = {c.max_step_t_mm})"), (step_mm, step_deg)
        if step_deg > c.max_step_R_deg:
            return (f"command turns {step_deg:.2f} deg from the current TCP pose "
                    f"(limit safety.max_step_R_deg = {c.max_step_R_deg})"), (step_mm, step_deg)
        return None, (step_mm, step_deg)

    def command(self, T_w_e_goal: np.ndarray) -> None:
        step_mm, step_deg = self.check_goal(T_w_e_goal, step_from=self.inner.ee_pose())
        s = self.stats
        s["commands"] += 1
        s["max_step_mm"] = max(s["max_step_mm"], step_mm)
        s["max_step_deg"] = max(s["max_step_deg"], step_deg)
        if self.config.dry_run:
            if self.echo is not None:
                p, q = se3.to_pos_quat_xyzw(np.asarray(T_w_e_goal, dtype=np.float64))
                self.echo(f"dry run: t={self.inner.time():.3f} s would command p=[{p[0]:.4f}, {p[1]:.4f}, "
                          f"{p[2]:.4f}] m q_xyzw=[{q[0]:.4f}, {q[1]:.4f}, {q[2]:.4f}, {q[3]:.4f}] "
                          f"(step {step_mm:.2f} mm, {step_deg:.2f} deg)")
            return
        self.inner.command(T_w_e_goal)

    def advance(self, dt: float) -> None:
        if self._last_state is None:
            self._last_state = (self.inner.time(), self.inner.ee_pose())
        self.inner.advance(dt)
        t1, T1 = self.inner.time(), self.inner.ee_pose()
        t0, T0 = self._last_state
        self._last_state = (t1, T1)
        if t1 - t0 <= 1e-9:
            return
        d = se3.inv(T0) @ T1
        v = se3.translation_norm(d) / (t1 - t0)
        w = math.degrees(se3.angle(d)) / (t1 - t0)
        s = self.stats
        s["max_linear_speed"] = max(s["max_linear_speed"], v)
        s["max_angular_speed_deg"] = max(s["max_angular_speed_deg"], w)
        c = self.config
        if v > c.max_linear_speed:
            raise self._violation(f"the TCP moved at {v:.3f} m/s (limit safety.max_linear_speed = "
                                  f"{c.max_linear_speed})")
        if w > c.max_angular_speed_deg:
            raise self._violation(f"the TCP turned at {w:.1f} deg/s (limit safety.max_angular_speed_deg = "
                                  f"{c.max_angular_speed_deg})")

    def reset(self, T_w_e: np.ndarray) -> None:
        """Checked like a command (box, distance, angle; no step limit: a reset is a planned move). In a dry run
        only a simulator (a robot that knows its ground truth) is reset; hardware stays where it is."""
        self.check_goal(T_w_e, what="reset goal")
        if self.config.dry_run and self.inner.true_T_w_c() is None:
            if self.echo is not None:
                p = np.asarray(T_w_e, dtype=np.float64)[:3, 3]
                self.echo(f"dry run: would move to the start p=[{p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}] m; "
                          "the arm stays where it is")
            return
        self.inner.reset(T_w_e)
        self._last_state = None  # a reset is not motion to measure

    def capture(self) -> Frame:
        try:
            frame = self.inner.capture()
        except FrameError as exc:
            self._bad_frame("missing", str(exc))
        except RobotError as exc:
            if exc.reason != "camera":  # a camera that timed out (Camera.capture); other robot errors end the trial
                raise
            self._bad_frame("missing", exc.describe())
        if frame is None:
            self._bad_frame("missing", "capture() returned no frame")
        if self._last_stamp is not None and frame.timestamp <= self._last_stamp:
            self._bad_frame("stale", f"timestamp {frame.timestamp:.6f} s is not newer than the last frame's "
                                     f"{self._last_stamp:.6f} s")
        self._bad_frames = 0
        self._last_stamp = float(frame.timestamp)
        return frame

    def _bad_frame(self, kind: str, what: str) -> None:
        self._bad_frames += 1
        self.stats[f"{kind}_frames"] += 1
        k = self.config.max_missing_frames
        if self._bad_frames >= k:
            raise self._violation(f"{self._bad_frames} camera frames in a row missing or stale (last: {kind}, "
                                  f"{what}; limit safety.max_missing_frames = {k})")
        raise FrameError(f"{kind} frame: {what}", reason=f"frame_{kind}")
