"""Pre-training data: rendered random scenes, one compressed shard per scene, written atomically.

A shard ``scene_000042.npz`` holds the views of one scene at the model's input size: ``images`` (V, h, w, 3)
uint8, ``T_w_c`` (V, 4, 4), ``scale`` (V,) — the mean distance of the view's visible 3-D points to its camera,
the VGGT normalisation of translations — and ``K`` of the rendered camera. Shard k depends only on
(seed, k), so generation resumes by skipping shards that exist, and more data is more shards.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from vgmvs_pretrain.config import DataConfig
from vgmvs_pretrain.random_scene import build_random_scene
from vgmvs_pretrain.views import sample_views


def shard_path(root: Path, index: int) -> Path:
    return root / f"scene_{index:06d}.npz"


def saw_scene(depth: np.ndarray, far: float) -> np.ndarray:
    """Pixels whose ray hit a surface; the rest read the far plane (sky: no scene point there)."""
    return depth < far * 0.999


def mean_point_distance(depth: np.ndarray, K: np.ndarray, far: float, valid: np.ndarray | None = None) -> float:
    """Mean Euclidean distance of the back-projected pixels to the camera centre (VGGT's scene scale): the pixels
    that saw the scene, or those of ``valid`` when given."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    valid = saw_scene(depth, far) if valid is None else valid
    if not valid.any():
        return float("nan")
    x = (u[valid] - K[0, 2]) / K[0, 0]
    y = (v[valid] - K[1, 2]) / K[1, 1]
    z = depth[valid]
    return float(np.mean(z * np.sqrt(x * x + y * y + 1.0)))


def resize_like_estimator(rgb: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """The estimator's resize (bicubic, antialiased, in torch), so training sees what servoing sees."""
    import torch

    x = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None].float() / 255.0
    x = torch.nn.functional.interpolate(x, size=hw, mode="bicubic", antialias=True, align_corners=False)
    return (x.clamp(0, 1)[0].permute(1, 2, 0).numpy() * 255.0 + 0.5).astype(np.uint8)


def generate_shard(client: int, renderer_factory, cfg: DataConfig, index: int, out: Path) -> Path:
    """Render scene ``index`` and write its shard (skipped when it already exists)."""
    path = shard_path(out, index)
    if path.exists():
        return path
    rng = np.random.default_rng([cfg.seed, index])
    info = build_random_scene(client, rng, texture_dir=out / ".textures")
    renderer = renderer_factory(info.light_direction)
    views, look_at = sample_views(rng, cfg.views_per_scene)
    images, scales = [], []
    for T_w_c in views:
        rgb, depth = renderer.render([T_w_c])
        scales.append(mean_point_distance(depth, renderer.K, renderer.config.far))
        images.append(resize_like_estimator(rgb, tuple(cfg.model_hw)))
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, images=np.stack(images), T_w_c=np.stack(views), scale=np.array(scales),
                        K=renderer.K, render_hw=np.array(rgb.shape[:2]), look_at=look_at,
                        table_texture=info.table_texture)
    os.replace(tmp, path)  # atomic: an interrupted run never leaves half a shard
    return path


def generate(cfg: DataConfig, out: Path, first: int, count: int, progress: bool = True) -> list[Path]:
    """Shards first .. first+count-1 in one PyBullet client."""
    import pybullet as p
    import torch
    from tqdm import tqdm
    from vgmvs_pybullet.camera import Renderer
    from vgmvs_pybullet.config import CameraConfig

    torch.set_num_threads(1)  # one process per core renders; resizing is tiny
    out.mkdir(parents=True, exist_ok=True)
    client = p.connect(p.DIRECT)
    camera = cfg.camera

    def renderer_factory(light):
        return Renderer(client, CameraConfig(**{**camera.model_dump(), "light_direction": light}))

    try:
        paths = []
        for i in tqdm(range(first, first + count), desc=f"render scenes {first}-{first + count - 1}",
                      disable=not progress, unit="scene"):
            paths.append(generate_shard(client, renderer_factory, cfg, i, out))
        return paths
    finally:
        p.disconnect(client)
