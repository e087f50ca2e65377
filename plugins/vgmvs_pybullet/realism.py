"""The realism profile: what a RealSense D405 on a real arm adds to the ideal simulator (docs/realism.md).

One YAML block on the robot, ``robot.realism``; absent (the default) the arm and camera stay ideal and nothing
here runs, so Table I, the datasets and every fingerprint are what they were. ``realism: {}`` is the full
profile with the defaults of realism_config.py (each says where it comes from); a part set to ``null``
(``realism: {arm: null}``) is switched off.

Per tick, a capture goes: render (ideal pinhole) -> motion blur along each pixel's flow over the exposure ->
lens distortion -> per-frame gain -> shot + read noise -> 8-bit; depth gets the stereo noise of its distance
and loses what is nearer than the D405's minimum range. The frame the loop receives is the one captured
``frame_delay_frames`` captures before; a command reaches the arm ``control_latency_ms`` later; the joint motors
track their targets with a slowly varying error. ``Frame.K`` is the slightly wrong calibrated K.

Noise streams restart at every ``reset()``, seeded by ``seed`` and the pose reset to: each trial (its own start
pose) gets its own noise, the same on every run and worker, and the reference capture is the same for all.
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from vgmvs import se3
from vgmvs.types import Frame
from vgmvs_pybullet.config import CameraConfig
from vgmvs_pybullet.realism_config import ArmRealism, CalibrationRealism, RealismConfig, SensorRealism, TimingRealism

__all__ = ["ArmRealism", "CalibrationRealism", "RealismConfig", "Realism", "SensorRealism", "TimingRealism",
           "distortion_maps", "motion_blur", "pixel_flow", "stream_seed"]


class SensedArm(Protocol):
    """What a capture under the profile reads from the arm (PybulletArm has it; typed here so that this module
    does not import the arm that imports it)."""

    config: Any  # .camera.exposure_ms
    camera: Any  # the Renderer: .render([T_w_c]) -> (rgb, depth)
    T_e_c_true: np.ndarray
    target_pose_fn: Callable[[], np.ndarray] | None

    def time(self) -> float: ...

    def pose_at(self, t: float) -> np.ndarray: ...


# ----- image effects (pure functions on arrays) -----

def pixel_flow(depth: np.ndarray, K: np.ndarray, T_c_cs: np.ndarray, stride: int = 4) -> np.ndarray:
    """(H, W, 2) float32 pixel displacement of each pixel's 3-D point (from its z-depth in camera c) seen from
    camera cs, where T_c_cs is cs's pose in c. Pixels without depth do not move. Computed on every ``stride``-th
    pixel and resized (the flow of a short exposure is smooth but at depth edges)."""
    import cv2

    h, w = depth.shape
    z = np.asarray(depth[::stride, ::stride], dtype=np.float64)
    v, u = np.mgrid[0:h:stride, 0:w:stride].astype(np.float64)
    z = np.where(np.isfinite(z) & (z > 0), z, np.nan)
    x, y = (u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z
    T_cs_c = se3.inv(T_c_cs)
    R, t = T_cs_c[:3, :3], T_cs_c[:3, 3]
    xs = R[0, 0] * x + R[0, 1] * y + R[0, 2] * z + t[0]
    ys = R[1, 0] * x + R[1, 1] * y + R[1, 2] * z + t[1]
    zs = R[2, 0] * x + R[2, 1] * y + R[2, 2] * z + t[2]
    flow = np.stack([xs / zs * K[0, 0] + K[0, 2] - u, ys / zs * K[1, 1] + K[1, 2] - v], axis=-1)
    flow = np.where(np.isfinite(flow), flow, 0.0).astype(np.float32)
    # (the coarse samples land up to stride / 2 px from where they were taken: the flow barely changes there)
    return flow if stride == 1 else cv2.resize(flow, (w, h), interpolation=cv2.INTER_LINEAR)


def motion_blur(rgb: np.ndarray, flow_start: np.ndarray, flow_end: np.ndarray, max_taps: int) -> np.ndarray:
    """Average of the image resampled along each pixel's path from exposure start to end (float32 out).

    ``flow_*``: where each pixel of the mid-exposure image is at the start / end (pixel_flow). One tap per pixel
    of the longest path (at least 2, at most ``max_taps``); under 0.05 px the image is returned as it is."""
    import cv2

    img = rgb.astype(np.float32)
    longest = float(np.sqrt(np.max(np.sum((flow_end - flow_start) ** 2, axis=-1))))
    if longest < 0.05:
        return img
    taps = int(min(max_taps, max(2, math.ceil(longest) + 1)))
    h, w = rgb.shape[:2]
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    acc = np.zeros_like(img)
    for s in np.linspace(0.0, 1.0, taps).tolist():  # Python floats keep the maps float32
        d = (1.0 - s) * flow_start + s * flow_end
        # what the sensor sees at u at time s is, to first order, the mid image at u - d
        acc += cv2.remap(img, u - d[..., 0], v - d[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return acc / taps


def distortion_maps(K: np.ndarray, dist: np.ndarray, hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """cv2.remap maps that turn a pinhole image into the one the distorted lens forms: for each pixel of the
    distorted image, the pinhole pixel whose ray it shows."""
    import cv2

    h, w = hw
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    pts = np.stack([u.ravel(), v.ravel()], axis=-1)[:, None, :]
    ideal = cv2.undistortPoints(pts, K, np.asarray(dist, dtype=np.float64), P=K).reshape(h, w, 2)
    return ideal[..., 0].astype(np.float32), ideal[..., 1].astype(np.float32)


def stream_seed(seed: int, T_w_e: np.ndarray, salt: str) -> int:
    """A seed from ``seed``, a pose (rounded to 1 um / 1e-6: the last bits may differ between CPUs) and a name."""
    key = np.round(np.asarray(T_w_e, dtype=np.float64)[:3], 6).tobytes()
    return zlib.crc32(key + f"{seed}/{salt}".encode())


# ----- the profile applied to one arm -----

class Realism:
    """The running state of a profile on one arm: noise streams, the frame queue, pending commands, joint error."""

    def __init__(self, config: RealismConfig, camera: CameraConfig, K_true: np.ndarray, n_joints: int,
                 physics_dt: float) -> None:
        self.config = config
        s, cal = config.sensor, config.calibration
        if s is not None and s.motion_blur and not camera.depth:
            raise ValueError("robot.realism.sensor.motion_blur needs camera.depth: true (the blur follows each "
                             "pixel's depth); set camera.depth: true or motion_blur: false")
        if s is not None and (camera.rgb_noise_std > 0 or camera.depth_noise_mm > 0 or camera.blur_samples > 1):
            raise ValueError("robot.realism.sensor models noise and blur itself; leave camera.rgb_noise_std, "
                             "depth_noise_mm at 0 and blur_samples at 1, or set realism.sensor: null")
        hw = (camera.height, camera.width)
        self.K_true = np.asarray(K_true, dtype=np.float64).copy()
        self.K_given = self.K_true.copy()
        self.dist: np.ndarray | None = None
        self._maps = None
        if cal is not None:
            self.K_given[0, 0] *= 1.0 + cal.focal_error_pct / 100.0
            self.K_given[1, 1] *= 1.0 + cal.focal_error_pct / 100.0
            self.K_given[0, 2] += cal.principal_point_error_px[0]
            self.K_given[1, 2] += cal.principal_point_error_px[1]
            self.dist = np.asarray(cal.distortion, dtype=np.float64)
            if np.any(self.dist != 0):
                self._maps = distortion_maps(self.K_true, self.dist, hw)
        self._n = n_joints
        self._dt = physics_dt
        t = config.timing
        self.frame_delay = t.frame_delay_frames if t is not None else 0
        # a command is due after this many physics steps (rounded up: a step is the arm's smallest time)
        self.latency_steps = math.ceil(t.control_latency_ms / 1000.0 / physics_dt - 1e-9) if t is not None else 0
        self._frames: deque[Frame] = deque(maxlen=self.frame_delay + 1)
        self._pending: deque[tuple[int, np.ndarray]] = deque()
        self._step = 0
        self.joint_error = np.zeros(n_joints)
        self.reset(np.eye(4))

    @property
    def exposure_ms(self) -> float | None:
        """The fixed exposure, or None to keep the camera's own."""
        return self.config.sensor.exposure_ms if self.config.sensor is not None else None

    def reset(self, T_w_e: np.ndarray) -> None:
        """A new start (the arm was teleported): fresh noise streams, no queued frames or commands."""
        self._rng_image = np.random.default_rng(stream_seed(self.config.seed, T_w_e, "image"))
        self._rng_joints = np.random.default_rng(stream_seed(self.config.seed, T_w_e, "joints"))
        self._frames.clear()
        self._pending.clear()
        a = self.config.arm
        self.joint_error = (np.radians(a.joint_error_deg) * self._rng_joints.standard_normal(self._n)
                            if a is not None else np.zeros(self._n))

    # ----- camera -----
    def sense(self, rgb: np.ndarray, depth: np.ndarray | None, T_cmid_c0: np.ndarray,
              T_cmid_c1: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The ideal render (mid-exposure) as the D405 delivers it. T_cmid_c0 / T_cmid_c1: the camera at the
        start / end of the exposure, in the mid-exposure camera frame."""
        import cv2

        s = self.config.sensor
        img = rgb.astype(np.float32)
        moved = se3.translation_norm(T_cmid_c0) + se3.translation_norm(T_cmid_c1) > 0 or \
            se3.angle(T_cmid_c0) + se3.angle(T_cmid_c1) > 0
        if s is not None and s.motion_blur and depth is not None and moved:
            img = motion_blur(rgb, pixel_flow(depth, self.K_true, T_cmid_c0),
                              pixel_flow(depth, self.K_true, T_cmid_c1), s.max_blur_taps)
        if self._maps is not None:
            img = cv2.remap(img, *self._maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            if depth is not None:
                depth = cv2.remap(depth.astype(np.float32), *self._maps, cv2.INTER_NEAREST,
                                  borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
        if s is not None:
            rng = self._rng_image
            gain = 1.0 + s.gain_jitter_pct / 100.0 * rng.standard_normal()
            img = np.clip(img * np.float32(gain), 0.0, 255.0)
            sigma = np.sqrt(img * np.float32(1.0 / s.electrons_per_dn) + np.float32(s.read_noise_dn ** 2))
            img += sigma * rng.standard_normal(img.shape, dtype=np.float32)
            if depth is not None:
                depth = np.asarray(depth, dtype=np.float64)
                z_std = depth ** 2 * (s.depth_subpixel / (s.depth_focal_px * s.depth_baseline_mm / 1000.0))
                depth = depth + z_std * rng.standard_normal(depth.shape)
                depth[~(depth >= s.depth_min_m)] = np.nan
        return np.clip(np.rint(img), 0, 255).astype(np.uint8), depth

    def capture(self, arm: SensedArm) -> Frame:
        """The arm's capture() under the profile: render, sense, and hand back the frame of a few captures ago."""
        exposure = (self.exposure_ms if self.exposure_ms is not None else arm.config.camera.exposure_ms) / 1000.0
        t = arm.time()
        T_w_e_mid = arm.pose_at(t - exposure / 2.0)
        T_w_c_mid = T_w_e_mid @ arm.T_e_c_true
        rgb, depth = arm.camera.render([T_w_c_mid])
        T_cmid_w = se3.inv(T_w_c_mid)
        T_cmid_c0 = T_cmid_w @ arm.pose_at(t - exposure) @ arm.T_e_c_true
        T_cmid_c1 = T_cmid_w @ arm.pose_at(t) @ arm.T_e_c_true
        rgb, depth = self.sense(rgb, depth, T_cmid_c0, T_cmid_c1)
        T_w_o = arm.target_pose_fn() if arm.target_pose_fn is not None else None
        frame = Frame(rgb=rgb, K=self.K_given.copy(), timestamp=t - exposure / 2.0, depth=depth, T_w_c=T_w_c_mid,
                      T_w_e=T_w_e_mid, T_w_o=T_w_o, dist=None if self.dist is None else self.dist.copy())
        self._frames.append(frame)
        return self._frames[0]  # the oldest kept: frame_delay captures ago (fewer right after a reset)

    # ----- arm -----
    def schedule(self, T_w_e_goal: np.ndarray) -> np.ndarray | None:
        """Queue a command for when its latency has passed; returns it when it is due at once (no latency)."""
        if self.latency_steps == 0:
            return T_w_e_goal
        self._pending.append((self._step + self.latency_steps, T_w_e_goal.copy()))
        return None

    def step(self) -> np.ndarray | None:
        """Advance one physics step: the latest command now due (None if none), and the joint error's next value."""
        due = None
        while self._pending and self._pending[0][0] <= self._step:
            due = self._pending.popleft()[1]
        self._step += 1
        a = self.config.arm
        if a is not None and a.joint_error_deg > 0:
            rho = math.exp(-self._dt / a.joint_error_tau_s)
            sigma = math.radians(a.joint_error_deg)
            self.joint_error = rho * self.joint_error + sigma * math.sqrt(1.0 - rho * rho) * \
                self._rng_joints.standard_normal(self._n)
        return due
