"""``vgmvs pretrain engine-bench``: the data-engine candidates timed and compared in one run.

Candidates, each producing the model input (128x160 after the estimator's resize) of a near-goal view of a
task scene, tool composited: the free-camera rig with TinyRenderer (what the loop's camera uses), the same rig
with EGL, keyframe synthesis (``synth.py``) from 2x TinyRenderer keyframes, and — for pure rotations only —
the homography views of ``rotation_views.py``. Image differences are measured against the direct TinyRenderer
render of the same pose, on the same poses for every candidate.
"""

from __future__ import annotations

import math
import time

import numpy as np

from vgmvs import se3


def near_goal_poses(T_w_c0: np.ndarray, n: int, seed: int) -> list[np.ndarray]:
    from vgmvs_pretrain.offsets import sample_local

    rng = np.random.default_rng(seed)
    return [sample_local(T_w_c0, rng, (0.0002, 0.02), (0.02, 3.0), 0.01) for _ in range(n)]


def keyframe_poses(T_w_c0: np.ndarray, step_m: float = 0.012) -> list[np.ndarray]:
    """The reference and six neighbours along its camera axes (z only backwards)."""
    offsets = [(0, 0, 0), (step_m, 0, 0), (-step_m, 0, 0), (0, step_m, 0), (0, -step_m, 0), (0, 0, -step_m),
               (0, 0, -2 * step_m)]
    return [T_w_c0 @ se3.make(None, np.array(o, dtype=np.float64)) for o in offsets]


def build_synth(rig):
    from vgmvs_pybullet.camera import Renderer

    from vgmvs_pretrain.synth import Keyframe, KeyframeSynth

    c = rig.camera.config
    hi = Renderer(rig.client, c.model_copy(update={"height": 2 * c.height, "width": 2 * c.width}))
    keyframes = []
    for T in keyframe_poses(rig.T_w_c0):
        rgb, depth, _ = hi.render_raw(T)
        keyframes.append(Keyframe(T, rgb.copy(), depth.astype(np.float32)))
    return KeyframeSynth(keyframes, hi.K_render, rig.camera.K_render, (c.height, c.width), far=c.far)


def _timed(fn, poses) -> tuple[list[np.ndarray], float]:
    out, times = [], []
    for T in poses:
        t0 = time.perf_counter()
        out.append(fn(T))
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times) * 1000.0)


def compare(a: list[np.ndarray], b: list[np.ndarray], tool_mask: np.ndarray | None = None) -> dict:
    """Mean absolute difference (grey levels), PSNR (dB) and the share of pixels off by > 16, medians."""
    mad, psnr, big = [], [], []
    for x, y in zip(a, b):
        d = np.abs(x.astype(np.float64) - y.astype(np.float64)).mean(-1)
        mad.append(d.mean())
        mse = ((x.astype(np.float64) - y.astype(np.float64)) ** 2).mean()
        psnr.append(10 * math.log10(255.0**2 / max(mse, 1e-12)))
        big.append((d > 16).mean())
    return {"mean_abs_diff": float(np.median(mad)), "psnr_db": float(np.median(psnr)),
            "share_off_by_16": float(np.median(big))}


def run(run_config: str, n_views: int = 200, seed: int = 0) -> dict:
    import torch

    from vgmvs_pretrain.datagen import resize_like_estimator
    from vgmvs_pretrain.scene_rig import TaskSceneRig

    torch.set_num_threads(1)
    hw = (128, 160)
    report: dict = {"views": n_views}
    rig = TaskSceneRig(run_config, ["robot.camera.renderer=tiny"])
    poses = near_goal_poses(rig.T_w_c0, n_views, seed)

    def direct(T):
        return resize_like_estimator(rig.render(T)[0], hw)

    tiny, report["tiny_ms"] = _timed(direct, poses)
    t0 = time.perf_counter()
    synth = build_synth(rig)
    report["synth_setup_s"] = time.perf_counter() - t0

    def synthesised(T):
        rgb, depth = synth.render(T)
        return resize_like_estimator(rig.composite(rgb, depth)[0], hw)

    synthetic, report["synth_ms"] = _timed(synthesised, poses)
    report["synth_vs_tiny"] = compare(synthetic, tiny)

    from vgmvs_pretrain.rotation_views import RotationViews, sample_rotation

    rotations = RotationViews(rig)
    rng = np.random.default_rng(seed)
    turns = [sample_rotation(rng, (0.02, 20.0)) for _ in range(n_views)]
    turned, report["rotation_synth_ms"] = _timed(lambda R: resize_like_estimator(rotations.image(R), hw), turns)
    turned_direct, report["rotation_tiny_ms"] = _timed(direct, [rig.T_w_c0 @ se3.make(R) for R in turns])
    report["rotation_synth_vs_tiny"] = compare(turned, turned_direct)
    rig.close()
    egl_rig = TaskSceneRig(run_config, ["robot.camera.renderer=egl"])
    report["egl_active"] = egl_rig.camera.renderer == "egl"

    def direct_egl(T):
        return resize_like_estimator(egl_rig.render(T)[0], hw)

    egl, report["egl_ms"] = _timed(direct_egl, poses)
    report["egl_vs_tiny"] = compare(egl, tiny)
    egl_rig.close()
    return report
