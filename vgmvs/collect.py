"""Scene data collection (paper Sec. III-E): a conical spiral around the target, synchronized image–pose pairs.

Starting at rest at the target pose (where the reference image, index 0, is taken), the camera sweeps a
conical spiral whose apex is the target and whose axis points away from the scene along the approach axis
(opposite to the task motion). At every point the camera looks at the target, with a smooth random rotation
of at most ``rotation_jitter_deg`` on top. The robot never stops: each control tick (``control_hz``) streams
the next point of the path to the non-blocking ``robot.command`` and lets ``robot.advance`` run. The camera
runs on its own schedule (``camera_fps``); every image is stamped at its exposure midpoint
(``Frame.timestamp``) and labelled with the TCP pose interpolated (SLERP + linear) between the two robot
states around that time, on the robot's clock. Robot states are sampled at the control ticks only, never at
the camera's instants, so the labels come from the state stream exactly as they would on hardware. A camera
frame that falls inside a tick splits it (advance to the frame time, capture, advance the rest); a robot that
rounds ``dt`` to whole physics steps captures at the first step at or after the due time instead, and the
timestamp it reports is what counts.

Everything is deterministic given the config (the jitter comes from ``spiral.seed``), which makes resuming
simple and exact: a rerun into the same folder replays the motion from the start without capturing and
writes from the first missing frame on. The folder is a :class:`vgmvs.dataset.DatasetWriter` dataset.

Geometry (camera centre ``c``, target camera centre ``c0``, unit approach axis ``a``, ``s`` in [0, 1]):
``c(s) = c0 + l s a + r_max s (cos(2 pi n s) u + sin(2 pi n s) v)`` with ``u, v`` orthonormal and
perpendicular to ``a``; ``s = t / duration_s``. The radius, length and turns are those of the camera centre
(the part that sweeps the viewpoints); the TCP follows it through the rigid mount ``T_e_c``.
"""

from __future__ import annotations

import bisect
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vgmvs import se3
from vgmvs.collect_safety import CollectSafetyConfig
from vgmvs.config import ComponentSection, ConfigError, _format_validation_error, apply_overrides, load_yaml

__all__ = [
    "SpiralConfig", "CaptureConfig", "CollectRecordConfig", "CollectConfig", "load_collect_config",
    "parse_collect_config", "ConicalSpiral", "approach_axis", "interpolate_pose", "StateBuffer",
    "CollectObserver", "RerunCollectRecorder", "CollectSummary", "collect", "collect_on", "REPRODUCIBILITY_EXCLUDED",
]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SpiralConfig(_Strict):
    """The sweep: cone geometry, orientation jitter, timing (paper Sec. IV-A values are the defaults)."""

    r_max_mm: float = Field(100.0, gt=0)  # spiral radius at the far end of the cone (mm, camera centre)
    length_mm: float = Field(300.0, gt=0)  # cone length along the approach axis, away from the target (mm)
    turns: float = Field(8.0, gt=0)  # number of turns of the spiral around the axis
    rotation_jitter_deg: float = Field(1.0, ge=0)  # max random rotation added to the look-at orientation (deg)
    waypoints_per_turn: int = Field(16, ge=1)  # jitter is drawn at these waypoints and blended linearly between
    duration_s: float = Field(120.0, gt=0)  # robot time from the apex to the far end (s)
    # How s runs in time. "linear" (the paper): s = t / duration_s. "geometric" (beyond the paper): the sweep
    # leaves the apex slowly and speeds up, so every decade of distance from the target gets about as many
    # frames, from near_mm on (what a loss relative to the motion, and a loop's last millimetre, need)
    pace: Literal["linear", "geometric"] = "linear"
    near_mm: float = Field(0.5, gt=0)  # geometric pace: the distance scale below which the sweep is ~linear
    camera_fps: float = Field(90.0, gt=0)  # camera frame rate during the sweep (Hz)
    seed: int = 0  # seeds the jitter: the same seed gives the same trajectory
    # Unit approach direction in the world frame, pointing away from the target; None: opposite to the
    # scene's task motion when it has one (a LinearTask), else the camera's -z at the target.
    axis_w: tuple[float, float, float] | None = None
    # Only when the scene defines no look-at point: the camera looks at the point this far along its
    # optical axis from the target pose (mm).
    look_at_distance_mm: float = Field(150.0, gt=0)


class CaptureConfig(_Strict):
    """How the sweep is executed and sampled (small settings make test and CI datasets)."""

    control_hz: float = Field(240.0, gt=0)  # command/advance rate; robot states are recorded at this rate (Hz)
    thin: int = Field(1, ge=1)  # keep every thin-th camera frame (the camera then runs at camera_fps / thin)
    max_frames: int | None = Field(None, ge=1)  # stop once the dataset holds this many frames (reference incl.)
    # Stop ("tracking_error") when the measured TCP strays this far from the planned spiral: the arm is not
    # following it (joint limits, IK jumps between configurations). None: never stop for that.
    max_path_error_mm: float | None = Field(10.0, gt=0)
    max_path_error_deg: float | None = Field(5.0, gt=0)
    progress: bool = True  # show a tqdm progress bar


class CollectRecordConfig(_Strict):
    """Optional rerun recording of the collection."""

    rerun: str | None = None  # write a rerun recording (.rrd) to this path
    rerun_live: bool | str = False  # stream to a viewer: True for the default address, or "host:port"
    image_every: int = Field(10, ge=1)  # log one image in this many (the pose stream is logged in full)


class CollectConfig(_Strict):
    """``vgmvs collect`` config: scene and robot exactly as in a run config, plus the sweep."""

    scene: ComponentSection
    robot: ComponentSection
    spiral: SpiralConfig = SpiralConfig()
    capture: CaptureConfig = CaptureConfig()
    record: CollectRecordConfig = CollectRecordConfig()
    # the sweep runs behind the safety layer; limits left null fit the planned spiral (vgmvs/collect_safety.py)
    safety: CollectSafetyConfig = CollectSafetyConfig()

    def n_planned(self) -> int:
        """Frames of a complete dataset: the reference plus one per (thinned) camera period of the sweep."""
        period = self.capture.thin / self.spiral.camera_fps
        return 1 + int(math.floor(self.spiral.duration_s / period + 1e-9))


# Fields that may change between an interrupted run and its resumption (they do not change the content).
REPRODUCIBILITY_EXCLUDED = {"capture": {"max_frames", "progress", "max_path_error_mm", "max_path_error_deg"},
                            "record": True, "safety": True}


def parse_collect_config(data: dict[str, Any], source: str = "<config>") -> CollectConfig:
    try:
        return CollectConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_validation_error(source, "", err)) from None


def load_collect_config(path: str | Path, overrides: list[str] | None = None) -> CollectConfig:
    """YAML file + ``key.path=value`` overrides -> validated CollectConfig (ConfigError names the field)."""
    return parse_collect_config(apply_overrides(load_yaml(path), overrides or []), str(path))


# --------------------------------------------------------------------------------------------------------
# Geometry


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"{what} must be a non-zero 3-vector, got {v.tolist()}")
    return v / n


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _rodrigues(rotvec: np.ndarray) -> np.ndarray:
    """Rotation vector -> (3, 3) matrix; plain numpy (this runs several times per control tick)."""
    theta = math.sqrt(float(rotvec[0] ** 2 + rotvec[1] ** 2 + rotvec[2] ** 2))
    if theta < 1e-12:
        return np.eye(3)
    x, y, z = rotvec[0] / theta, rotvec[1] / theta, rotvec[2] / theta
    c, s = math.cos(theta), math.sin(theta)
    C = 1.0 - c
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


def _align(d0: np.ndarray, d1: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking unit vector d0 onto unit vector d1."""
    axis = _cross(d0, d1)
    s = float(np.linalg.norm(axis))
    c = float(np.dot(d0, d1))
    if s < 1e-15:
        if c > 0:
            return np.eye(3)
        raise ValueError("the camera would have to turn 180 deg to keep looking at the target")
    return _rodrigues(axis / s * math.atan2(s, c))


def approach_axis(scene: Any, T_w_e0: np.ndarray, T_e_c: np.ndarray,
                  axis_w: Sequence[float] | None = None) -> tuple[np.ndarray, str]:
    """Unit world direction the sweep moves along (away from the target) and where it came from.

    Priority: an explicit ``axis_w``; the opposite of the scene's task motion (``scene.task`` or
    ``scene.config.task`` with an ``axis_e`` in the TCP frame, like :class:`vgmvs.task.LinearTask`); the
    camera's -z at the target (backing away from what it looks at). The task is looked for as ``scene.task``,
    ``scene.spec.task`` and ``scene.config.task``.
    """
    if axis_w is not None:
        return _unit(axis_w, "spiral.axis_w"), "spiral.axis_w"
    task = getattr(scene, "task", None)
    for holder in ("spec", "config"):  # PybulletScene keeps it in .spec, KinematicScene in .config
        if task is None:
            task = getattr(getattr(scene, holder, None), "task", None)
    axis_e = getattr(task, "axis_e", None)
    if axis_e is not None:
        return -(T_w_e0[:3, :3] @ _unit(axis_e, "task.axis_e")), "task"
    return -(T_w_e0 @ T_e_c)[:3, 2], "camera"


class ConicalSpiral:
    """The collection path as a function of time: ``T_w_e(t)`` and ``T_w_c(t)`` for t in [0, duration].

    ``T_w_e0`` is the apex (the TCP at the target, reached at t = 0 and held before), ``look_at_w`` the world
    point the camera keeps in view, ``axis_w`` the unit direction away from the target. Times outside
    [0, duration] give the end poses.
    """

    def __init__(self, T_w_e0: np.ndarray, T_e_c: np.ndarray, look_at_w: np.ndarray, axis_w: np.ndarray,
                 config: SpiralConfig) -> None:
        self.config = config
        self.T_w_e0 = se3.check_pose(T_w_e0, "T_w_e0")
        self.T_e_c = se3.check_pose(T_e_c, "T_e_c")
        self.T_c_e = se3.inv(self.T_e_c)
        self.T_w_c0 = self.T_w_e0 @ self.T_e_c
        self.look_at_w = np.asarray(look_at_w, dtype=np.float64).reshape(3)
        self.axis = _unit(axis_w, "approach axis")
        self.apex = self.T_w_c0[:3, 3].copy()  # camera centre at the target
        self.d0 = _unit(self.look_at_w - self.apex, "look-at point minus camera centre (they coincide?)")
        # u: the camera's x axis projected onto the plane perpendicular to the axis (phase 0 of the spiral)
        u = None
        for candidate in (self.T_w_c0[:3, 0], self.T_w_c0[:3, 1], np.eye(3)[0], np.eye(3)[1]):
            p = candidate - np.dot(candidate, self.axis) * self.axis
            if np.linalg.norm(p) > 1e-3:
                u = p / np.linalg.norm(p)
                break
        self.u = u
        self.v = np.cross(self.axis, self.u)
        # jitter rotation vectors (camera frame) at the waypoints; none at the apex so the path starts at rest
        n_way = max(2, int(math.ceil(config.turns * config.waypoints_per_turn)) + 1)
        rng = np.random.default_rng(config.seed)
        directions = rng.normal(size=(n_way, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        angles = rng.uniform(0.0, math.radians(config.rotation_jitter_deg), size=n_way)
        self.jitter = directions * angles[:, None]
        self.jitter[0] = 0.0
        self.waypoint_s = np.linspace(0.0, 1.0, n_way)

    @property
    def duration(self) -> float:
        return self.config.duration_s

    def progress(self, t: float) -> float:
        """s in [0, 1] at time t. Linear pace: uniform in time. Geometric pace: s = (e^(k tau) - 1) / (e^k - 1)
        with tau = t / duration_s and k = ln(length / near_mm), so s grows by a constant factor per unit of
        time once past near_mm / length (equal frames per decade of distance)."""
        tau = min(1.0, max(0.0, float(t) / self.config.duration_s))
        if self.config.pace == "linear":
            return tau
        k = math.log(max(self.config.length_mm / self.config.near_mm, 1.0 + 1e-9))
        return math.expm1(k * tau) / math.expm1(k)

    def camera_position(self, s: float) -> np.ndarray:
        c = self.config
        phi = 2.0 * math.pi * c.turns * s
        radial = (c.r_max_mm / 1000.0) * s * (math.cos(phi) * self.u + math.sin(phi) * self.v)
        return self.apex + (c.length_mm / 1000.0) * s * self.axis + radial

    def jitter_rotvec(self, s: float) -> np.ndarray:
        """Blended jitter (camera frame): a convex combination of two waypoint draws, so |.| <= the max."""
        i = min(len(self.waypoint_s) - 2, int(s * (len(self.waypoint_s) - 1)))
        a = (s - self.waypoint_s[i]) / (self.waypoint_s[i + 1] - self.waypoint_s[i])
        return (1.0 - a) * self.jitter[i] + a * self.jitter[i + 1]

    def look_at_T_w_c(self, s: float) -> np.ndarray:
        """Camera pose without jitter: the target's orientation turned by the least rotation that keeps the
        look-at point on the same sight line (so the target stays in view, with no spin about the view axis)."""
        p = self.camera_position(s)
        d = _unit(self.look_at_w - p, "look-at point minus camera centre")
        return se3.make(_align(self.d0, d) @ self.T_w_c0[:3, :3], p)

    def T_w_c(self, t: float) -> np.ndarray:
        s = self.progress(t)
        return self.look_at_T_w_c(s) @ se3.make(_rodrigues(self.jitter_rotvec(s)))

    def T_w_e(self, t: float) -> np.ndarray:
        return self.T_w_c(t) @ self.T_c_e

    def sample(self, n: int = 400) -> np.ndarray:
        """(n, 4, 4) TCP poses evenly spaced in time along the whole path (for plots and recordings)."""
        return np.stack([self.T_w_e(t) for t in np.linspace(0.0, self.duration, n)])

    def describe(self) -> dict[str, Any]:
        return {"apex_camera_w": self.apex, "axis_w": self.axis, "u_w": self.u, "v_w": self.v,
                "look_at_w": self.look_at_w, "n_waypoints": len(self.waypoint_s)}


# --------------------------------------------------------------------------------------------------------
# Timestamp pairing


def interpolate_pose(times: Sequence[float], poses: Sequence[np.ndarray], t: float, *,
                     hold_before: bool = False) -> np.ndarray:
    """TCP pose at time t from a state stream: SLERP + linear between the two states around t.

    ``times`` must increase strictly. A t exactly on a state returns it. Outside [times[0], times[-1]] this
    raises ValueError, except before the first state when ``hold_before`` says the robot was at rest there.
    """
    if len(times) == 0:
        raise ValueError("no robot states recorded yet")
    if t > times[-1]:
        raise ValueError(f"image time {t:.6f} s is after the last robot state ({times[-1]:.6f} s); "
                         "advance the robot before pairing")
    if t <= times[0]:
        if t == times[0] or hold_before:
            return np.array(poses[0], dtype=np.float64)
        raise ValueError(f"image time {t:.6f} s is before the first robot state ({times[0]:.6f} s)")
    j = bisect.bisect_left(times, t)  # times[j-1] < t <= times[j]
    if times[j] == t:
        return np.array(poses[j], dtype=np.float64)
    alpha = (t - times[j - 1]) / (times[j] - times[j - 1])
    return se3.interpolate(poses[j - 1], poses[j], alpha)


class StateBuffer:
    """Robot states (time, T_w_e) in time order, as recorded during the sweep."""

    def __init__(self, hold_before: bool = True) -> None:
        self.times: list[float] = []
        self.poses: list[np.ndarray] = []
        self.hold_before = hold_before  # the robot was at rest before the first state

    def __len__(self) -> int:
        return len(self.times)

    def append(self, t: float, T_w_e: np.ndarray) -> None:
        """Add a state; one at the same time as the last replaces it, an earlier one is an error."""
        t = float(t)
        if self.times and t <= self.times[-1]:
            if t == self.times[-1]:
                self.poses[-1] = np.array(T_w_e, dtype=np.float64)
                return
            raise ValueError(f"robot clock went backwards: {t:.6f} s after {self.times[-1]:.6f} s")
        self.times.append(t)
        self.poses.append(np.array(T_w_e, dtype=np.float64))

    @property
    def last_time(self) -> float:
        return self.times[-1] if self.times else -math.inf

    def pose_at(self, t: float) -> np.ndarray:
        return interpolate_pose(self.times, self.poses, t, hold_before=self.hold_before)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.times, dtype=np.float64), np.asarray(self.poses, dtype=np.float64).reshape(-1, 4, 4)


# --------------------------------------------------------------------------------------------------------
# The driver


class CollectObserver:
    """Receives the collection as it happens (rerun recording). All methods are optional."""

    def on_start(self, spiral: ConicalSpiral, meta: dict[str, Any]) -> None:
        pass

    def on_state(self, t: float, T_w_e: np.ndarray) -> None:
        pass

    def on_pair(self, index: int, frame: Any, T_w_e: np.ndarray) -> None:
        pass

    def on_end(self, summary: CollectSummary) -> None:
        pass

    def close(self) -> None:
        """Called last, also after an error or an interruption."""


class RerunCollectRecorder(CollectObserver):
    """Rerun recording of a collection: the planned spiral, the robot state stream, the labelled pairs and
    every ``image_every``-th image as a camera in the 3D view.

    Entities: ``world/spiral/tcp`` and ``world/spiral/camera`` (planned paths, static), ``world/target``,
    ``world/look_at``, ``world/tcp`` (robot states, timeline ``sim_time``), ``world/label`` (the interpolated
    pose of each pair, timelines ``sample`` and ``sim_time``), ``world/camera`` (pose + image),
    ``collect/pair_error_mm`` (when the robot reports its pose at exposure), ``events``.
    A resumed collection starts a new recording (the file is overwritten).
    """

    def __init__(self, rec: Any, image_every: int = 10) -> None:
        self.rec = rec
        self.image_every = int(image_every)
        self.T_e_c = np.eye(4)
        self._closed = False

    @classmethod
    def from_config(cls, record: CollectRecordConfig, run_name: str = "vgmvs collect") -> RerunCollectRecorder:
        from vgmvs import recording

        rec = recording.open_stream(path=record.rerun, live=record.rerun_live, recording_name=run_name)
        return cls(rec, record.image_every)

    def on_start(self, spiral: ConicalSpiral, meta: dict[str, Any]) -> None:
        from vgmvs import recording as r

        self.T_e_c = spiral.T_e_c
        r.log_world(self.rec)
        path = spiral.sample(800)
        r.log_path(self.rec, "world/spiral/tcp", path)
        r.log_path(self.rec, "world/spiral/camera", path @ spiral.T_e_c, color=(0, 180, 255))
        r.log_pose(self.rec, "world/target", spiral.T_w_e0, static=True)
        r.log_points3d(self.rec, "world/look_at", spiral.look_at_w[None], color=(255, 60, 60), radius=0.004,
                       static=True)
        r.log_text(self.rec, "events", f"collect: {meta.get('scene')} / {meta.get('robot')}, "
                   f"{meta.get('n_planned')} frames planned", static=True)

    def on_state(self, t: float, T_w_e: np.ndarray) -> None:
        from vgmvs import recording as r

        r.set_time(self.rec, sim_time=float(t))
        r.log_pose(self.rec, "world/tcp", T_w_e)

    def on_pair(self, index: int, frame: Any, T_w_e: np.ndarray) -> None:
        from vgmvs import recording as r

        r.set_time(self.rec, sample=int(index), sim_time=float(frame.timestamp))
        r.log_pose(self.rec, "world/label", T_w_e, axis_length=0.015)
        if frame.T_w_e is not None:
            d = se3.inv(np.asarray(frame.T_w_e, dtype=np.float64)) @ T_w_e
            r.log_scalar(self.rec, "collect/pair_error_mm", se3.translation_norm(d) * 1000.0)
        if index % self.image_every == 0:
            r.log_camera(self.rec, "world/camera", T_w_e @ self.T_e_c, frame.K, frame.rgb)

    def on_end(self, summary: CollectSummary) -> None:
        from vgmvs import recording as r

        r.log_text(self.rec, "events", f"{summary.status}: {summary.n_frames}/{summary.n_planned} frames")

    def close(self) -> None:
        if not self._closed:
            from vgmvs import recording

            recording.close_stream(self.rec)
            self._closed = True


@dataclass
class CollectSummary:
    """What a ``collect`` call did."""

    path: Path
    n_frames: int  # frames in the dataset now (reference included)
    n_new: int  # frames written by this call
    n_planned: int  # frames of the complete dataset
    complete: bool
    wall_s: float  # wall time of this call
    wall_s_replay: float  # part of it spent replaying the motion of frames written before (resume)
    sim_s: float  # robot time covered by this call
    status: str  # "complete" | "partial" | "robot_error: ..." | "interrupted"
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def wall_ms_per_pair(self) -> float | None:
        if self.n_new == 0:
            return None
        return 1000.0 * (self.wall_s - self.wall_s_replay) / self.n_new


def _reproducibility_key(cfg: CollectConfig) -> dict[str, Any]:
    return cfg.model_dump(mode="json", exclude=REPRODUCIBILITY_EXCLUDED)


def _check_resumable(out: Path, cfg: CollectConfig) -> int:
    """Frames already in ``out`` (0 for a new folder); ConfigError if they were made by another config."""
    meta_path = out / "meta.json"
    if not meta_path.exists():
        return 0
    from vgmvs.dataset import SceneDataset

    old = json.loads(meta_path.read_text())
    n = len(SceneDataset(out))
    if "collect" not in old:
        if n:
            raise ConfigError(f"{out}: holds a dataset not made by `vgmvs collect`; use a new --out folder")
        return 0
    old_cfg = parse_collect_config(old["collect"], f"{meta_path} (collect)")
    before, now = _reproducibility_key(old_cfg), _reproducibility_key(cfg)
    if before != now and n:
        diff = _diff(before, now)
        raise ConfigError(f"{out}: holds {n} frames collected with another config ({'; '.join(diff)}); "
                          "rerun with the same config to resume, or choose a new --out folder")
    return n


# what a resumed collection must share with the frames already written, besides the config (tolerance)
_SAME_BUILD = (("image_hw", 0.0), ("K", 1e-9), ("T_e_c", 1e-9), ("T_e_c_true", 1e-9), ("T_w_e0_target", 1e-9),
               ("T_w_e0", 1e-6))


def _check_same_build(out: Path, meta: dict[str, Any]) -> None:
    """ConfigError when the robot and scene built now are not those that made the frames in ``out``: another
    scene or robot fingerprint (a changed scene YAML, mesh, texture or robot model under the same config), or
    another reference pose, mount or intrinsics. Datasets written before fingerprints existed get the geometric
    checks only."""
    old = json.loads((out / "meta.json").read_text())
    problems = []
    for key in ("scene_fingerprint", "robot_fingerprint"):
        if key in old and key in meta and old[key] != meta[key]:
            problems.append(f"{key.split('_')[0]} fingerprint {old[key][:12]} -> {meta[key][:12]}")
    for key, tol in _SAME_BUILD:
        if key in old and key in meta:
            a, b = np.asarray(old[key], dtype=np.float64), np.asarray(meta[key], dtype=np.float64)
            if a.shape != b.shape:
                problems.append(f"{key} differs (shape {a.shape} -> {b.shape})")
            elif np.max(np.abs(a - b), initial=0.0) > tol:
                problems.append(f"{key} differs (max |diff| {np.max(np.abs(a - b)):.3g})")
    if problems:
        raise ConfigError(f"{out}: its frames were collected with another robot or scene build "
                          f"({'; '.join(problems)}) under the same config; choose a new --out folder")


def _diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for key in sorted(set(a) | set(b)):
            out += _diff(a.get(key), b.get(key), f"{prefix}.{key}" if prefix else key)
        return out
    return [] if a == b else [f"{prefix}: {a!r} -> {b!r}"]


def _make_observers(cfg: CollectConfig, run_name: str) -> list[CollectObserver]:
    if not (cfg.record.rerun or cfg.record.rerun_live):
        return []
    return [RerunCollectRecorder.from_config(cfg.record, run_name=run_name)]  # imports rerun only now


def collect(cfg: CollectConfig, out: str | Path, *, registry: Any = None, source: str = "<config>",
            observers: Sequence[CollectObserver] | None = None, extra_meta: dict[str, Any] | None = None,
            ) -> CollectSummary:
    """Collect (or resume) the dataset of ``cfg`` into the folder ``out``; see the module docstring.

    Robot refusals end the call with ``status = "robot_error: <reason>: <message>"`` and keep what was
    written; KeyboardInterrupt is re-raised after the dataset has been closed cleanly.
    """
    from vgmvs.config import resolve_component
    from vgmvs.plugins import default_registry

    wall_start = time.perf_counter()
    out = Path(out)
    registry = registry or default_registry()
    robot_r = resolve_component("robot", cfg.robot, registry, source)
    scene_r = resolve_component("scene", cfg.scene, registry, source)
    n_done = _check_resumable(out, cfg)
    n_planned = cfg.n_planned()
    if observers is None:
        observers = _make_observers(cfg, run_name=f"vgmvs collect {out.name}")

    robot = robot_r.entry.cls(robot_r.config)
    try:
        scene = scene_r.entry.cls(scene_r.config)
        scene.build(robot)
        return _Collector(cfg, robot, scene, out, n_done, n_planned, observers, wall_start,
                          {"scene": cfg.scene.type, "robot": cfg.robot.type, **(extra_meta or {})}).run()
    finally:
        robot.close()
        for obs in observers:
            obs.close()


def collect_on(cfg: CollectConfig, robot: Any, scene: Any, out: str | Path, *,
               observers: Sequence[CollectObserver] | None = None,
               extra_meta: dict[str, Any] | None = None) -> CollectSummary:
    """``collect`` with a robot and scene that are already built and stay open (``vgmvs teach --collect`` records
    the spiral with the arm it was just taught on); the caller closes them."""
    wall_start = time.perf_counter()
    out = Path(out)
    n_done = _check_resumable(out, cfg)
    observers = list(observers or [])
    try:
        return _Collector(cfg, robot, scene, out, n_done, cfg.n_planned(), observers, wall_start,
                          {"scene": cfg.scene.type, "robot": cfg.robot.type, **(extra_meta or {})}).run()
    finally:
        for obs in observers:
            obs.close()


def _git_commit() -> str | None:
    """The commit of the vgmvs checkout (with "+dirty" for local changes), or None outside a git checkout."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


class _TrackingError(RuntimeError):
    """The robot does not follow the planned path (see CaptureConfig.max_path_error_mm)."""


class _Collector:
    def __init__(self, cfg: CollectConfig, robot: Any, scene: Any, out: Path, n_done: int, n_planned: int,
                 observers: Sequence[CollectObserver], wall_start: float, extra_meta: dict[str, Any]) -> None:
        self.cfg, self.robot, self.scene, self.out = cfg, robot, scene, out
        self.n_done, self.n_planned = n_done, n_planned
        self.observers = list(observers)
        self.wall_start = wall_start
        self.extra_meta = extra_meta
        self.path_error_max = (0.0, 0.0)  # (mm, deg): largest distance of a robot state from the planned path
        self.limits = None  # the SafetyConfig the sweep ran behind (fitted to its spiral), once it started

    def _look_at(self, T_w_e0: np.ndarray) -> tuple[np.ndarray, str]:
        try:
            return np.asarray(self.scene.look_at_point(), dtype=np.float64).reshape(3), "scene"
        except NotImplementedError:
            T_w_c0 = T_w_e0 @ self.robot.T_e_c
            return T_w_c0[:3, 3] + self.cfg.spiral.look_at_distance_mm / 1000.0 * T_w_c0[:3, 2], "camera"

    def run(self) -> CollectSummary:
        from tqdm import tqdm

        from vgmvs.dataset import DatasetWriter

        cfg, robot = self.cfg, self.robot
        # 1. at rest at the target: the reference image and the apex
        T_w_e0_target = se3.check_pose(self.scene.target_ee_pose(), "scene.target_ee_pose()")
        robot.reset(T_w_e0_target)
        t_start = robot.time()
        T_w_e0 = robot.ee_pose()  # measured: a real (or IK-driven) robot lands close to, not on, the target
        T_e_c = np.asarray(robot.T_e_c, dtype=np.float64)
        look_at_w, look_at_source = self._look_at(T_w_e0)
        axis_w, axis_source = approach_axis(self.scene, T_w_e0, T_e_c, cfg.spiral.axis_w)
        spiral = ConicalSpiral(T_w_e0, T_e_c, look_at_w, axis_w, cfg.spiral)
        from vgmvs.safety import SafeRobot

        # from the reference on, every command, motion and frame is checked against the limits for this spiral
        robot = SafeRobot(self.robot, cfg.safety.fit(spiral, cfg.capture), T_w_e0)
        self.limits = robot.config
        reference = robot.capture()
        states = StateBuffer(hold_before=True)
        states.append(t_start, T_w_e0)
        t_reference = robot.time()  # a real camera may deliver a frame exposed after t_start (it waits for one)
        if t_reference > t_start:  # the arm is still at rest at the target: a state at that time labels it
            states.append(t_reference, robot.ee_pose())

        meta: dict[str, Any] = {
            "K": np.asarray(reference.K, dtype=np.float64),
            "image_hw": list(reference.hw),
            "T_e_c": T_e_c,
            "T_w_e0": T_w_e0,
            "T_w_e0_target": T_w_e0_target,
            "reference_index": 0,
            "seed": cfg.spiral.seed,
            "collect": cfg.model_dump(mode="json"),
            "n_planned": self.n_planned,
            "look_at_source": look_at_source,
            "axis_source": axis_source,
            "spiral": spiral.describe(),
            "clock": "robot time (s); timestamps are exposure midpoints, labels interpolated from robot states",
            "created_by": "vgmvs collect",
            **self.extra_meta,
        }
        true_T_w_c = robot.true_T_w_c()
        if true_T_w_c is not None:  # simulation: the mount the camera really has (hand–eye ground truth)
            meta["T_e_c_true"] = se3.inv(T_w_e0) @ true_T_w_c
        for key, component in (("scene_fingerprint", self.scene), ("robot_fingerprint", robot)):
            fingerprint = getattr(component, "fingerprint", None)  # optional: what the component was built from
            if callable(fingerprint):
                meta[key] = fingerprint()
        if self.n_done:
            _check_same_build(self.out, meta)
        from vgmvs import __version__

        meta["vgmvs_version"] = __version__
        meta["vgmvs_git_commit"] = _git_commit()

        writer = DatasetWriter(self.out, {**meta, "status": "collecting"})
        n_done = len(writer)
        if n_done != self.n_done:
            raise RuntimeError(f"{self.out}: frame count changed while opening ({self.n_done} -> {n_done})")
        for obs in self.observers:
            obs.on_start(spiral, meta)
        bar = tqdm(total=self.n_planned, initial=n_done, unit="pair", desc=f"collect {self.out.name}",
                   disable=not cfg.capture.progress, dynamic_ncols=True)
        status = "partial"
        n_new = 0
        replay_wall = 0.0
        max_frames = cfg.capture.max_frames
        try:
            if n_done == 0:
                self._write(writer, 0, reference, states.pose_at(reference.timestamp), spiral.T_w_e(0.0))
                n_new += 1
                bar.update(1)
            pending: list[tuple[int, Any]] = []
            dt_c = 1.0 / cfg.capture.control_hz
            period = cfg.capture.thin / cfg.spiral.camera_fps
            n_last = self.n_planned - 1  # index of the last frame
            eps = 1e-9
            tau = 0.0  # nominal trajectory time; the robot's own clock is what stamps images and states
            j = 0
            k = 1  # next frame index to come due
            replaying = n_done > 1

            def advance_to(tau_target: float) -> None:
                # dt from the robot's own clock, so a robot that rounds dt to whole physics steps stays in step
                dt = t_start + tau_target - robot.time()
                if dt > 0:
                    robot.advance(dt)

            replay_start = time.perf_counter()
            while k <= n_last or pending:
                if max_frames is not None and len(writer) >= max_frames:
                    break
                tau_next = (j + 1) * dt_c
                while k <= n_last and k * period <= tau_next + eps:
                    t_due = k * period
                    if t_due > tau + eps:
                        robot.command(spiral.T_w_e(t_due))
                        advance_to(t_due)
                        tau = t_due
                    if k >= len(writer) + len(pending):  # not written before: capture it
                        if replaying:
                            replaying = False
                            replay_wall = time.perf_counter() - replay_start
                        pending.append((k, robot.capture()))
                    k += 1
                if tau_next > tau + eps:
                    robot.command(spiral.T_w_e(tau_next))
                    advance_to(tau_next)
                tau = tau_next
                j += 1
                t_now = robot.time()
                if t_now > states.last_time:
                    T_w_e = robot.ee_pose()
                    states.append(t_now, T_w_e)
                    for obs in self.observers:
                        obs.on_state(t_now, T_w_e)
                    self._check_tracking(spiral, t_now - t_start, T_w_e)
                while pending and pending[0][1].timestamp <= states.last_time:
                    index, frame = pending.pop(0)
                    if max_frames is not None and len(writer) >= max_frames:
                        pending.clear()
                        break
                    self._write(writer, index, frame, states.pose_at(frame.timestamp),
                                spiral.T_w_e(frame.timestamp - t_start))
                    n_new += 1
                    bar.update(1)
                if j > (cfg.spiral.duration_s + 10.0) / dt_c:
                    raise RuntimeError("collection did not finish 10 s after the end of the sweep: the robot "
                                       "clock does not advance with robot.advance() or images are stamped late")
            if replaying:
                replay_wall = time.perf_counter() - replay_start
            status = "complete" if len(writer) >= self.n_planned else "partial"
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        except _TrackingError as exc:
            status = f"tracking_error: {exc}"
        except Exception as exc:
            from vgmvs.types import RobotError

            if not isinstance(exc, RobotError):
                status = f"error: {type(exc).__name__}: {exc}"
                raise
            status = f"robot_error: {exc.describe()} (at t = {tau:.3f} s of {cfg.spiral.duration_s} s)"
        finally:
            bar.close()
            n_frames = len(writer)
            writer.update_meta(status=status, n_frames=n_frames, path_error_max_mm=self.path_error_max[0],
                               path_error_max_deg=self.path_error_max[1])
            writer.close()
            times, poses = states.arrays()
            np.savez(self.out / "robot_states.npz", t=times, T_w_e=poses)
        summary = CollectSummary(
            path=self.out, n_frames=n_frames, n_new=n_new, n_planned=self.n_planned,
            complete=status == "complete", wall_s=time.perf_counter() - self.wall_start, wall_s_replay=replay_wall,
            sim_s=robot.time() - t_start, status=status,
            info={"look_at_w": look_at_w.tolist(), "axis_w": axis_w.tolist(), "axis_source": axis_source})
        for obs in self.observers:
            obs.on_end(summary)
        return summary

    def _check_tracking(self, spiral: ConicalSpiral, tau: float, T_w_e: np.ndarray) -> None:
        d = se3.inv(spiral.T_w_e(tau)) @ T_w_e
        e_t, e_R = se3.translation_norm(d) * 1000.0, math.degrees(se3.angle(d))
        self.path_error_max = (max(self.path_error_max[0], e_t), max(self.path_error_max[1], e_R))
        c = self.cfg.capture
        if (c.max_path_error_mm is not None and e_t > c.max_path_error_mm) or (
                c.max_path_error_deg is not None and e_R > c.max_path_error_deg):
            raise _TrackingError(f"the TCP is {e_t:.1f} mm / {e_R:.2f} deg off the planned spiral at t = {tau:.3f} s "
                                 f"(limits capture.max_path_error_mm = {c.max_path_error_mm}, max_path_error_deg = "
                                 f"{c.max_path_error_deg}): the arm does not follow the path there (a contact "
                                 "holding it back, joint limits, IK jumping to another configuration); shrink the "
                                 "spiral or move the scene")

    def _write(self, writer: Any, index: int, frame: Any, T_w_e: np.ndarray, T_w_e_planned: np.ndarray) -> None:
        if index != len(writer):
            raise RuntimeError(f"internal: frame {index} would be written at position {len(writer)}")
        d = se3.inv(T_w_e_planned) @ T_w_e  # how far the measured label is from the planned path
        extra: dict[str, Any] = {"path_error_mm": se3.translation_norm(d) * 1000.0,
                                 "path_error_deg": math.degrees(se3.angle(d))}
        if frame.T_w_c is not None:  # simulation ground truth of the camera at exposure
            extra["T_w_c"] = np.asarray(frame.T_w_c, dtype=np.float64).reshape(16)
        if frame.T_w_e is not None:  # the robot's own pose at exposure: measures the pairing error
            d = se3.inv(np.asarray(frame.T_w_e, dtype=np.float64)) @ T_w_e
            extra["pair_error_mm"] = se3.translation_norm(d) * 1000.0
            extra["pair_error_deg"] = math.degrees(se3.angle(d))
        writer.append(frame.rgb, frame.timestamp, T_w_e, **extra)
        for obs in self.observers:
            obs.on_pair(index, frame, T_w_e)
