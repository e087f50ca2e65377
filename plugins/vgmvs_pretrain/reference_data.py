"""Reference sets: many references per task, each with a cluster of views, every view with its depth.

Layout of ``OUT/<task>/ref_000042.npz`` (shard k = reference k of the task):

* ``reference`` (h, w, 3) uint8 at the model input, ``reference_depth`` (h, w) float16 m (nearest-neighbour,
  0 where unknown: sky), ``T_w_c0``, ``look_at``, ``scale`` (the reference's mean visible-point distance), ``kind``;
* ``images`` (V, h, w, 3) uint8, ``depths`` (V, h, w) float16, ``T_w_c`` (V, 4, 4) where each view was rendered;
* ``D`` (V, 4, 4): the world motion of the task's dynamic body in that view (identity unless the shard is a
  *moved-target* shard). A view's camera relative to the object is ``inv(D) @ T_w_c``: that is where the loop
  must go, and what its label is made from;
* ``tool_mask`` (h, w) bool (the robot's own pixels, the same in every view), ``K`` of the model input.

Shard k depends only on (seed, task index, k): seeded, resumable (existing shards are skipped, a shard is written
atomically), and more references are more shards.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from vgmvs import se3
from vgmvs_pretrain.datagen import mean_point_distance, resize_like_estimator
from vgmvs_pretrain.offsets import sample_offset_view
from vgmvs_pretrain.references import approach_axis_w, other_parts, sample_reference
from vgmvs_pretrain.scene_data import _atomic_savez, depth_label, input_intrinsics, render_jobs


def reference_file(task_dir: Path, index: int) -> Path:
    return task_dir / f"ref_{index:06d}.npz"


def sample_motion(rng: np.random.Generator, cfg, origin: np.ndarray) -> np.ndarray:
    """A planar shift (uniform magnitude in ``moved_mm``, any direction) and a yaw (uniform ±``moved_yaw_deg``)
    about the body's origin: this project's own draw, not the benchmark's."""
    magnitude = rng.uniform(*cfg.moved_mm) / 1e3
    direction = rng.uniform(0.0, 2.0 * math.pi)
    shift = magnitude * np.array([math.cos(direction), math.sin(direction), 0.0])
    Rz = se3.rotvec_to_matrix(np.array([0.0, 0.0, math.radians(rng.uniform(-cfg.moved_yaw_deg, cfg.moved_yaw_deg))]))
    return se3.make(t=origin + shift) @ se3.make(Rz) @ se3.make(t=-origin)


def render_reference_shard(rig, cfg, model_hw: tuple[int, int], rng: np.random.Generator,
                           parts: list, axis_w: np.ndarray) -> dict:
    """One reference and its views, as arrays (see the module docstring)."""
    far = rig.camera.config.far
    can_move = rig.scene.spec.dynamic is not None
    moved = can_move and rng.random() < cfg.p_moved
    ref = sample_reference(rig.T_w_c0, rig.T_e_c, rig.look_at, axis_w, [] if moved else parts, cfg.spread, rng)
    rgb, depth = rig.render(ref.T_w_c0)
    scale = mean_point_distance(depth, rig.K, far)
    views, images, depths, motions = [], [], [], []
    origin = rig.scene._T_nominal[rig.scene.spec.dynamic.body][:3, 3] if can_move else None
    try:
        while len(views) < cfg.views_per_reference:
            T_o_c = sample_offset_view(ref.T_w_c0, ref.look_at, rng, cfg.views, scale)
            if T_o_c[2, 3] < cfg.views.min_camera_height_m:
                continue
            D = sample_motion(rng, cfg, origin) if moved else np.eye(4)
            if moved:
                rig.scene.move_dynamic_group(D)
            v_rgb, v_depth = rig.render(D @ T_o_c)
            views.append(D @ T_o_c)
            motions.append(D)
            images.append(resize_like_estimator(v_rgb, model_hw))
            depths.append(depth_label(v_depth, model_hw, far))
    finally:
        if moved:
            rig.scene.restore()
    import cv2

    tool = cv2.resize(rig.tool.mask.astype(np.float32), (model_hw[1], model_hw[0]), interpolation=cv2.INTER_AREA)
    return {"reference": resize_like_estimator(rgb, model_hw), "reference_depth": depth_label(depth, model_hw, far),
            "T_w_c0": ref.T_w_c0, "look_at": ref.look_at, "scale": scale, "kind": ref.kind,
            "images": np.stack(images), "depths": np.stack(depths), "T_w_c": np.stack(views), "D": np.stack(motions),
            "tool_mask": tool > 0.01, "K": input_intrinsics(rig.K, rgb.shape[:2], model_hw)}


def generate_reference_shards(task_index: int, run_config: str, cfg, model_hw: tuple[int, int], task_dir: Path,
                              shards: list[int], seed: int, progress: bool = True) -> int:
    """Render the listed reference shards of one task (skipping those on disk); return the views rendered."""
    import torch
    from tqdm import tqdm

    from vgmvs_pretrain.scene_rig import TaskSceneRig

    torch.set_num_threads(1)
    todo = [k for k in shards if not reference_file(task_dir, k).exists()]
    if not todo:
        return 0
    task_dir.mkdir(parents=True, exist_ok=True)
    rig = TaskSceneRig(run_config)
    try:
        parts = other_parts(rig.scene, rig.look_at, cfg.spread.other_part_max_m)
        axis_w = approach_axis_w(rig)
        bar = tqdm(total=len(todo) * (cfg.views_per_reference + 1), desc=f"{task_dir.name} references",
                   unit="view", disable=not progress, smoothing=0.05)
        for k in todo:
            rng = np.random.default_rng([seed, task_index, k])
            shard = render_reference_shard(rig, cfg, model_hw, rng, parts, axis_w)
            _atomic_savez(reference_file(task_dir, k), **shard)
            bar.update(cfg.views_per_reference + 1)
        bar.close()
    finally:
        rig.close()
    return len(todo) * (cfg.views_per_reference + 1)


def _job(args: tuple) -> int:
    task_index, run_config, cfg_json, model_hw, task_dir, shards, seed, progress = args
    from vgmvs_pretrain.config import ReferenceSetConfig

    cfg = ReferenceSetConfig.model_validate_json(cfg_json)
    return generate_reference_shards(task_index, run_config, cfg, tuple(model_hw), Path(task_dir), shards, seed,
                                     progress)


def check_recipe(task_dir: Path, recipe: dict) -> None:
    """Existing shards are skipped on a rerun, so a folder rendered with another recipe (spread, views, seed,
    run config) would silently mix two distributions: refuse it instead. The first call writes ``recipe.json``."""
    import json

    path = task_dir / "recipe.json"
    if path.exists():
        old = json.loads(path.read_text())
        if old != recipe:
            changed = sorted(k for k in set(old) | set(recipe) if old.get(k) != recipe.get(k))
            raise ValueError(f"{task_dir}: its shards were rendered with another {', '.join(changed)}; render this "
                             "recipe into another --out (or delete the folder)")
        return
    task_dir.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(recipe, indent=1, sort_keys=True) + "\n")


def generate(cfg, tasks: dict[str, str], model_hw: tuple[int, int], out: Path, shards_per_task: int, seed: int,
             workers: int = 2, progress: bool = True) -> dict:
    """Every missing reference shard of every task into ``out/<task>/``, over ``workers`` processes."""
    import json

    t0 = time.perf_counter()
    jobs = []
    recipe = json.loads(cfg.model_copy(update={"shards_per_task": 0, "val_shards_per_task": 0}).model_dump_json())
    for i, (task, run_config) in enumerate(tasks.items()):
        # the shard count may grow (more references are more shards); everything else fixes the distribution
        check_recipe(out / task, {"references": recipe, "seed": seed, "model_hw": list(model_hw),
                                  "run_config": str(run_config), "task_index": i})
        for w in range(workers):
            shards = list(range(w, shards_per_task, workers))
            jobs.append((i, run_config, cfg.model_dump_json(), list(model_hw), str(out / task), shards, seed,
                         progress and w == 0))
    return render_jobs(_job, jobs, workers, t0)
