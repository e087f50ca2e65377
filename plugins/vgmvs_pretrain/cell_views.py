"""The stand-in's training views recorded by the arm itself, on a real cell: no renderer, the ``Robot`` interface only.

The views are drawn exactly as ``scene_data.py`` draws them (``offsets.sample_offset_view`` about the reference
camera, shard k of a set seeded by (seed, task index, k)), and written in its format, so ``scene_train`` trains on them
unchanged: ``reference.npz`` (image, K, T_w_c0, scale, depth, tool_mask, ...) and ``shard_*.npz`` (images, T_w_c).

For each drawn camera pose the TCP goal is ``T_w_e = T_w_c · T_e_c⁻¹`` with the calibrated mount. A goal the safety
layer refuses (outside the workspace box, too far or too turned from the target; ``SafeRobot.goal_problem``) or one
the arm cannot stand at (``check_start``, an unreachable move) is skipped, counted by reason and redrawn, never
clamped. Otherwise the arm moves there behind the safety layer (``SafeRobot.reset``, a planned move), waits
``settle_s``, captures, and the view is labelled with the TCP pose at the exposure (``Frame.T_w_e``, the robot's
forward kinematics) and the calibrated mount: ``T_w_c = T_w_e · T_e_c``.

What a cell cannot give that the renderer gives, and what is used instead:

* **scale** (the reference's mean visible-point distance, the label normalisation): from the camera's depth when its
  frames carry one, else from a plane facing the camera at the standoff to the target's look-at point (the taught
  look-at point, or ``look_at_distance_m`` along the taught camera's axis). The scene points of the loss are that
  plane's: the loss weighs the rotation as a scene at that distance would;
* **tool mask**: none (every pixel counts as scene). The fingers in view move with the camera; their pixels
  add points that the relative loss treats as scene points at the standoff;
* **the wide render** behind synthetic pure rotations: none, so ``train.p_rotation`` must be 0 on a cell.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vgmvs import se3
from vgmvs.config import ConfigError
from vgmvs.types import FrameError, RobotError

FAR_M = 10.0  # the depth that stands for "no surface" in reference.npz (far beyond any cell)


class ViewsRefused(RuntimeError):
    """Too few of the drawn views are inside the limits for a shard (the box is small for the sampler's range)."""


@dataclass
class CellViewsReport:
    """What a recording did: views written and drawn views skipped, by reason."""

    recorded: int = 0
    refused: Counter = field(default_factory=Counter)  # reason -> count (safety limits, unreachable goals)
    below_min_height: int = 0  # camera below data.min_camera_height_m: redrawn, as scene_data does

    def to_json(self) -> dict:
        return {"recorded": self.recorded, "refused": sum(self.refused.values()), "refused_by_reason":
                dict(self.refused), "below_min_height": self.below_min_height}


def _reason_key(problem: str) -> str:
    """A refusal's kind without its numbers ("workspace box (x)", "safety.max_distance_m", ...), for counting."""
    if "workspace box" in problem:
        return f"workspace box ({problem.split('(')[-1][0]})"
    if "limit " in problem:
        return problem.split("limit ")[-1].split(" =")[0]
    return problem.split(":")[0]


def reference_arrays(frame, T_w_c0: np.ndarray, look_at_w: np.ndarray, model_hw: tuple[int, int]) -> dict:
    """``reference.npz``'s arrays for a captured reference frame (see the module docstring for the fallbacks)."""
    import cv2
    from vgmvs_vggt.correspondence import input_intrinsics

    from vgmvs_pretrain.datagen import mean_point_distance, resize_like_estimator

    h, w = model_hw
    K_in = input_intrinsics(np.asarray(frame.K, dtype=np.float64), frame.hw, model_hw)
    if frame.depth is not None:  # a depth camera: 0 (and NaN) are "no reading" there, the far plane here
        d = np.asarray(frame.depth, dtype=np.float64)
        d = np.where(np.isfinite(d) & (d > 0), d, FAR_M)
        depth = cv2.resize(d, (w, h), interpolation=cv2.INTER_NEAREST)
        scale_from = "depth"
    else:
        standoff = float((se3.inv(T_w_c0) @ np.append(look_at_w, 1.0))[2])
        if not standoff > 0:
            raise ConfigError(f"the look-at point is {standoff:.3f} m along the reference camera's axis (behind "
                              "it); teach the target with the camera facing it")
        depth = np.full((h, w), standoff)
        scale_from = "standoff"
    scale = mean_point_distance(depth, K_in, FAR_M)
    if not math.isfinite(scale):
        raise ConfigError("the reference frame's depth has no valid pixel; check the camera's depth stream")
    return {"image": resize_like_estimator(frame.rgb, model_hw), "depth": depth.astype(np.float32),
            "tool_mask": np.zeros((h, w), bool), "T_w_c0": T_w_c0, "K": K_in, "scale": scale,
            "look_at": np.asarray(look_at_w, dtype=np.float64), "far": FAR_M,
            "depth_label": np.where(depth < FAR_M, depth, 0.0).astype(np.float16), "scale_from": scale_from}


class CellRecorder:
    """Records view shards with ``robot`` (already built and connected) at ``scene``'s target, behind ``safety``.

    ``robot`` is wrapped in a ``SafeRobot`` here; ``model_hw`` is the estimator's input size for the camera."""

    def __init__(self, robot, scene, safety, model_hw: tuple[int, int], settle_s: float,
                 max_draws_per_view: int) -> None:
        from vgmvs.safety import SafeRobot

        self.T_w_e0 = np.asarray(scene.target_ee_pose(), dtype=np.float64)
        self.safe = SafeRobot(robot, safety, self.T_w_e0)
        self.scene = scene
        self.T_e_c = np.asarray(robot.T_e_c, dtype=np.float64)  # the calibrated mount: the labels' and the goals'
        self.T_w_c0 = self.T_w_e0 @ self.T_e_c
        self.look_at = np.asarray(scene.look_at_point(), dtype=np.float64)
        self.model_hw = tuple(model_hw)
        self.settle_s = settle_s
        self.max_draws_per_view = max_draws_per_view
        self.report = CellViewsReport()
        self._hw: tuple[int, int] | None = None

    # ------------------------------------------------------------------------------------------- one view
    def reference(self) -> dict:
        """The reference's arrays: the scene's reference image (a taught target's), else a capture at the target."""
        frame = self.scene.reference_frame()
        if frame is None:
            self.safe.reset(self.T_w_e0)
            frame = self._capture()
        self._hw = tuple(frame.hw)
        return reference_arrays(frame, self.T_w_c0, self.look_at, self.model_hw)

    def refusal(self, T_w_c: np.ndarray) -> str | None:
        """Why the arm must not (or cannot) take the camera to ``T_w_c``, or None."""
        T_w_e = T_w_c @ se3.inv(self.T_e_c)
        problem, _ = self.safe.goal_problem(T_w_e, what="view")
        if problem is None:
            problem = self.safe.check_start(T_w_e, self.look_at)  # a simulated arm's collision / IK check
        return problem

    def record(self, T_w_c: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Move to the view, settle, capture: (image at the model input, T_w_c label), or None when the arm could
        not get there (an unreachable goal: counted as refused). Faults (a safety stop, a reflex) raise."""
        from vgmvs_pretrain.datagen import resize_like_estimator

        try:
            self.safe.reset(T_w_c @ se3.inv(self.T_e_c))
        except RobotError as exc:
            if exc.reason != "unreachable":
                raise
            self.report.refused["unreachable"] += 1
            return None
        if self.settle_s > 0:
            self.safe.advance(self.settle_s)
        frame = self._capture()
        if self._hw is not None and tuple(frame.hw) != self._hw:
            raise ConfigError(f"a view is {frame.hw[0]}x{frame.hw[1]}, the reference {self._hw[0]}x{self._hw[1]}; "
                              "record the views with the camera that took the reference")
        T_w_e = frame.T_w_e if frame.T_w_e is not None else self.safe.ee_pose()  # the pose at exposure when known
        return resize_like_estimator(frame.rgb, self.model_hw), np.asarray(T_w_e, dtype=np.float64) @ self.T_e_c

    def _capture(self):
        for _ in range(self.safe.config.max_missing_frames + 1):  # SafeRobot stops the arm after too many in a row
            try:
                return self.safe.capture()
            except FrameError:
                continue
        raise RobotError("no camera frame", reason="camera")

    # ------------------------------------------------------------------------------------------- shards
    def shard(self, cfg, rng: np.random.Generator, scale: float, on_view=None) -> tuple[np.ndarray, np.ndarray]:
        """``cfg.views_per_shard`` views drawn by the scene-data sampler (``cfg``: a SceneDataConfig)."""
        from vgmvs_pretrain.offsets import sample_offset_view

        images, poses = [], []
        draws, limit = 0, self.max_draws_per_view * cfg.views_per_shard
        while len(images) < cfg.views_per_shard:
            if draws >= limit:
                raise ViewsRefused(f"{draws} views drawn, {len(images)} of {cfg.views_per_shard} recordable "
                                   f"(refused: {dict(self.report.refused)}); widen the safety box or draw nearer "
                                   "views (the recipe's cell.pretrain sampler ranges)")
            draws += 1
            T_w_c = sample_offset_view(self.T_w_c0, self.look_at, rng, cfg, scale)
            if T_w_c[2, 3] < cfg.min_camera_height_m:
                self.report.below_min_height += 1
                continue
            problem = self.refusal(T_w_c)
            if problem is not None:
                self.report.refused[_reason_key(problem)] += 1
                continue
            view = self.record(T_w_c)
            if view is None:
                continue
            images.append(view[0])
            poses.append(view[1])
            self.report.recorded += 1
            if on_view is not None:
                on_view(self.report)
        return np.stack(images), np.stack(poses)

    def home(self) -> None:
        """Back at the target (the pose the cell was taught at, inside every limit)."""
        self.safe.reset(self.T_w_e0)


def record_view_sets(robot, scene, safety, sets: dict, task: str, task_index: int, data_dir: Path,
                     model_hw: tuple[int, int], settle_s: float, max_draws_per_view: int,
                     progress: bool = True) -> CellViewsReport:
    """Record every missing shard of every view set (``sets``: name -> (SceneDataConfig, shards), as
    ``learn_recipe.view_sets`` gives them) into ``data_dir/<set>/<task>/``; shards on disk are skipped."""
    import shutil

    from tqdm import tqdm

    from vgmvs_pretrain.scene_data import _atomic_savez, shard_file

    rec = CellRecorder(robot, scene, safety, model_hw, settle_s, max_draws_per_view)
    todo = [(name, k) for name, (_, n) in sets.items() for k in range(n)
            if not shard_file(data_dir / name / task, k).exists()]
    if not todo:
        return rec.report
    first = data_dir / "train" / task / "reference.npz"
    first.parent.mkdir(parents=True, exist_ok=True)
    if not first.exists():  # one reference for every set: scene-train checks that the sets share it
        _atomic_savez(first, **rec.reference())
    with np.load(first) as z:
        scale = float(z["scale"])
    total = sum(sets[name][0].views_per_shard for name, _ in todo)
    bar = tqdm(total=total, desc=f"{task} views (arm)", unit="view", disable=not progress)
    try:
        for name, k in todo:
            task_dir = data_dir / name / task
            task_dir.mkdir(parents=True, exist_ok=True)
            if not (task_dir / "reference.npz").exists():
                shutil.copyfile(first, task_dir / "reference.npz")
            cfg = sets[name][0]
            rng = np.random.default_rng([cfg.seed, task_index, k])

            def tick(report, bar=bar) -> None:
                bar.update(1)
                bar.set_postfix(refused=sum(report.refused.values()))

            images, poses = rec.shard(cfg, rng, scale, on_view=tick)
            _atomic_savez(shard_file(task_dir, k), images=images, T_w_c=poses)
        rec.home()
    except BaseException:
        robot.stop()  # a fault, an interrupt: the arm stops where it is; the shards written are kept
        raise
    finally:
        bar.close()
    return rec.report
