"""A quick closed-loop check of a stand-in without the arm: a free camera servoed by the model alone.

Each iteration renders the current view with the free-camera rig (tool composited), predicts T_c_c0 and moves
the camera by it: ``T_w_c <- T_w_c @ T̂_c_c0`` (gain 1, clamped like the loop: 20 mm / 10 deg per step). The
prediction is made metric with the reference's true scene scale — a perfect Sim(3) — so this measures the
model, not the adaptation. It stops when the predicted step is below the paper's 0.3 mm / 0.3 deg, or after
``max_iterations``. This is a development tool; the product's numbers come from ``vgmvs bench``.
"""

from __future__ import annotations

import math

import numpy as np

from vgmvs import se3


def servo_free(rig, predict, T_w_c_start: np.ndarray, scale: float, max_iterations: int = 40,
               tau_t_m: float = 0.0003, tau_R_rad: float = math.radians(0.3), T_w_c0: np.ndarray | None = None) -> dict:
    """Run one start; ``predict(rgb) -> (R, t_normalised)`` of T_c_c0. Returns terminal errors and iterations,
    measured against ``T_w_c0`` (default: the rig's own reference), and the end pose in the reference camera's
    frame (``T_c0_c_end``, nested lists)."""
    T_w_c0 = rig.T_w_c0 if T_w_c0 is None else T_w_c0
    from vgmvs.loop import clamp_increment

    T_w_c = T_w_c_start.copy()
    converged = False
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        rgb, _ = rig.render(T_w_c)
        R, t = predict(rgb)
        step = se3.make(R, t * scale)
        if se3.translation_norm(step) < tau_t_m and se3.angle(step) < tau_R_rad:
            converged = True
            break
        T_w_c = T_w_c @ clamp_increment(step, 0.02, math.radians(10.0))
    err = se3.inv(T_w_c0) @ T_w_c
    start = se3.inv(T_w_c0) @ T_w_c_start
    return {"converged": converged, "iterations": iterations, "e_t_mm": se3.translation_norm(err) * 1e3,
            "e_R_deg": math.degrees(se3.angle(err)), "start_t_mm": se3.translation_norm(start) * 1e3,
            "start_R_deg": math.degrees(se3.angle(start)), "T_c0_c_end": err.tolist()}


def sample_start(T_w_c0: np.ndarray, look_at_w: np.ndarray, kind: str, rng: np.random.Generator) -> np.ndarray:
    """A start camera pose: ``near`` — 10-40 mm (behind the reference) and 1-4 deg, the probe's starts; ``small``
    / ``large`` — the benchmark's construction (``vgmvs.perturbation``)."""
    from vgmvs.perturbation import sample_start_camera
    from vgmvs_pretrain.offsets import random_unit

    if kind != "near":
        return sample_start_camera(T_w_c0, look_at_w, kind, rng)
    t = random_unit(rng) * rng.uniform(0.01, 0.04)
    t[2] = -abs(t[2])
    R = se3.rotvec_to_matrix(random_unit(rng) * math.radians(rng.uniform(1.0, 4.0)))
    return T_w_c0 @ se3.make(R, t)


def run(run_config: str, weights: str, starts: int = 20, kind: str = "near", seed: int = 0,
        symmetric: bool = False, model_hw: tuple[int, int] = (128, 160)) -> dict:
    """``kind``: ``near`` (10-40 mm, 1-4 deg, the probe's starts) or ``small`` / ``large`` (the benchmark's)."""
    import torch
    from vgmvs_vggt import load_checkpoint

    from vgmvs_pretrain.datagen import mean_point_distance, resize_like_estimator
    from vgmvs_pretrain.scene_rig import TaskSceneRig
    from vgmvs_pretrain.scene_train import predict_T_c_c0

    torch.set_num_threads(2)
    model = load_checkpoint(weights).eval()
    rig = TaskSceneRig(run_config)
    rng = np.random.default_rng(seed)
    rgb0, depth0 = rig.render(rig.T_w_c0)
    reference = resize_like_estimator(rgb0, model_hw)
    scale = mean_point_distance(depth0, rig.K, rig.camera.config.far)

    def predict(rgb):
        with torch.inference_mode():
            R, t = predict_T_c_c0(torch, model, reference, resize_like_estimator(rgb, model_hw)[None], symmetric)
        return R[0], t[0]

    rows = [servo_free(rig, predict, sample_start(rig.T_w_c0, rig.look_at, kind, rng), scale) for _ in range(starts)]
    rig.close()
    e_t = np.array([r["e_t_mm"] for r in rows])
    e_R = np.array([r["e_R_deg"] for r in rows])
    return {"starts": len(rows), "kind": kind, "symmetric": symmetric,
            "converged": int(sum(r["converged"] for r in rows)),
            "below_1mm": int(np.sum(e_t < 1.0)), "below_1mm_0.5deg": int(np.sum((e_t < 1.0) & (e_R < 0.5))),
            "median_e_t_mm": float(np.median(e_t)), "median_e_R_deg": float(np.median(e_R)),
            "median_iterations": float(np.median([r["iterations"] for r in rows])), "trials": rows}
