"""Task-scene pre-training data: the reference view and many offset views, rendered by the free-camera rig.

Layout of ``OUT/<task>/``:

* ``reference.npz`` — ``image`` (h, w, 3) uint8 at the model input, ``depth`` (h, w) m, ``tool_mask`` (h, w)
  (pixels the tool touches), ``T_w_c0``, ``K`` (of the model input), ``scale`` (the reference's mean
  visible-point distance: the label normalisation);
* ``shard_000042.npz`` — ``images`` (V, h, w, 3) uint8, ``T_w_c`` (V, 4, 4).

Shard k of a task depends only on (seed, task index, k), so generation is seeded, resumable (existing shards are
skipped; a shard is written atomically) and more data is more shards. Images go through the estimator's own
resize, so training sees exactly the pixels servoing sees.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from vgmvs_pretrain.datagen import mean_point_distance, resize_like_estimator, saw_scene
from vgmvs_pretrain.offsets import sample_offset_view


def shard_file(task_dir: Path, index: int) -> Path:
    return task_dir / f"shard_{index:06d}.npz"


def _atomic_savez(path: Path, **arrays) -> None:
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")  # per process: two workers may write the same reference
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def depth_label(depth: np.ndarray, model_hw: tuple[int, int], far: float) -> np.ndarray:
    """A render's depth at the model input (float16 metres; 0 where the ray hit nothing). Nearest-neighbour:
    an averaged silhouette pixel would be a depth no surface has."""
    import cv2

    small = cv2.resize(depth, (model_hw[1], model_hw[0]), interpolation=cv2.INTER_NEAREST)
    return np.where(saw_scene(small, far), small, 0.0).astype(np.float16)


def write_reference(rig, task_dir: Path, model_hw: tuple[int, int]) -> None:
    path = task_dir / "reference.npz"
    if path.exists():
        return
    rgb, depth = rig.render(rig.T_w_c0)
    import cv2
    from vgmvs_vggt.correspondence import input_intrinsics

    size = (model_hw[1], model_hw[0])
    depth_in = cv2.resize(depth, size, interpolation=cv2.INTER_AREA)
    tool_in = cv2.resize(rig.tool.mask.astype(np.float32), size, interpolation=cv2.INTER_AREA) > 0.01
    K_in = input_intrinsics(rig.K, rgb.shape[:2], model_hw)
    far = rig.camera.config.far  # pixels at the far plane saw nothing (sky): no scene point there
    _atomic_savez(path, image=resize_like_estimator(rgb, model_hw), depth=depth_in, tool_mask=tool_in,
                  T_w_c0=rig.T_w_c0, K=K_in, scale=mean_point_distance(depth, rig.K, far), look_at=rig.look_at,
                  far=far, depth_label=depth_label(depth, model_hw, far))


def generate_task_shards(task_index: int, run_config: str, cfg, task_dir: Path, shards: list[int],
                         progress: bool = True) -> int:
    """Render the listed shards of one task (skipping those on disk); return how many views were rendered."""
    import torch
    from tqdm import tqdm

    from vgmvs_pretrain.scene_rig import TaskSceneRig

    torch.set_num_threads(1)  # one process per core renders; the resize is tiny
    todo = [k for k in shards if not shard_file(task_dir, k).exists()]
    if cfg.store_depth:  # a shard on disk is skipped, so one rendered without depth would stay without it
        for k in sorted(set(shards) - set(todo)):
            with np.load(shard_file(task_dir, k)) as z:
                if "depths" not in z.files:
                    raise ValueError(f"{shard_file(task_dir, k)} was rendered without depth labels; render the "
                                     "store_depth views into another --out")
    if not todo:
        return 0
    task_dir.mkdir(parents=True, exist_ok=True)
    rig = TaskSceneRig(run_config)
    try:
        write_reference(rig, task_dir, tuple(cfg.model_hw))
        with np.load(task_dir / "reference.npz") as z:
            scale = float(z["scale"])
        bar = tqdm(total=len(todo) * cfg.views_per_shard, desc=f"{task_dir.name} views", unit="view",
                   disable=not progress, smoothing=0.05)
        for k in todo:
            rng = np.random.default_rng([cfg.seed, task_index, k])
            poses, images, depths = [], [], []
            while len(poses) < cfg.views_per_shard:
                T_w_c = sample_offset_view(rig.T_w_c0, rig.look_at, rng, cfg, scale)
                if T_w_c[2, 3] < cfg.min_camera_height_m:
                    continue  # below the table top: no robot goes there
                rgb, depth = rig.render(T_w_c)
                poses.append(T_w_c)
                images.append(resize_like_estimator(rgb, tuple(cfg.model_hw)))
                if cfg.store_depth:
                    depths.append(depth_label(depth, tuple(cfg.model_hw), rig.camera.config.far))
                bar.update(1)
            extra = {"depths": np.stack(depths)} if cfg.store_depth else {}
            _atomic_savez(shard_file(task_dir, k), images=np.stack(images), T_w_c=np.stack(poses), **extra)
        bar.close()
    finally:
        rig.close()
    return len(todo) * cfg.views_per_shard


def _job(args: tuple) -> int:
    task_index, run_config, cfg_json, task_dir, shards, progress = args
    from vgmvs_pretrain.config import SceneDataConfig

    cfg = SceneDataConfig.model_validate_json(cfg_json)
    return generate_task_shards(task_index, run_config, cfg, Path(task_dir), shards, progress)


def generate(cfg, out: Path, workers: int = 2, progress: bool = True) -> dict:
    """Every missing shard of every task, spread over ``workers`` processes; returns views and wall time."""
    t0 = time.perf_counter()
    jobs = []
    for i, (task, run_config) in enumerate(cfg.tasks.items()):
        for w in range(workers):
            shards = list(range(w, cfg.shards_per_task, workers))
            jobs.append((i, run_config, cfg.model_dump_json(), str(out / task), shards, progress and w == 0))
    return render_jobs(_job, jobs, workers, t0)


def render_jobs(job, jobs: list, workers: int, t0: float) -> dict:
    """Run rendering jobs (each returns the views it rendered) in this process or over ``workers`` spawned ones;
    the views and the wall time since ``t0``."""
    import multiprocessing as mp

    if workers == 1:
        views = sum(job(j) for j in jobs)
    else:
        with mp.get_context("spawn").Pool(workers) as pool:
            views = sum(pool.map(job, jobs, chunksize=1))
    seconds = time.perf_counter() - t0
    return {"views_rendered": views, "seconds": seconds, "views_per_s": views / seconds if seconds > 0 else 0.0}
