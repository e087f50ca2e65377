"""Where do the free-camera loops to held-out references stop? (a diagnostic, issue 24)

Runs the ``vgmvs pretrain scene-loop`` starts (``near``, the same seed and spread over the references as
``--references DIR``) and prints each end state in the reference camera's frame: its rotation vector (deg), its
translation (mm), and the translation minus the one a pure orbit about the look-at point with that rotation would
have. A small remainder means the loop stopped on an orbit; a remainder along z, a forward/backward offset.

    python scripts/loop_end_states.py configs/ram_insertion.yaml --weights W --references DIR [--starts 16]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from vgmvs import se3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--weights", required=True)
    ap.add_argument("--references", required=True, help="folder of reference shards (ref_*.npz)")
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--seed", type=int, default=77)
    args = ap.parse_args()

    import torch
    from vgmvs_pretrain.datagen import mean_point_distance, resize_like_estimator
    from vgmvs_pretrain.free_loop import sample_start
    from vgmvs_pretrain.scene_rig import TaskSceneRig
    from vgmvs_pretrain.scene_train import predict_T_c_c0
    from vgmvs_vggt import load_checkpoint

    from vgmvs.loop import clamp_increment

    torch.set_num_threads(2)
    model = load_checkpoint(args.weights).eval()
    rig = TaskSceneRig(args.config)
    goals = []
    for path in sorted(Path(args.references).glob("ref_*.npz")):
        with np.load(path) as z:
            goals.append((z["T_w_c0"], z["look_at"]))
    rng = np.random.default_rng(args.seed)
    try:
        for g, (T_w_c0, look_at) in enumerate(goals):
            rgb0, depth0 = rig.render(T_w_c0)
            reference = resize_like_estimator(rgb0, (128, 160))
            scale = mean_point_distance(depth0, rig.K, rig.camera.config.far)
            p = (se3.inv(T_w_c0) @ np.append(look_at, 1.0))[:3]
            for _ in range(args.starts // len(goals) + (g < args.starts % len(goals))):
                T = sample_start(T_w_c0, look_at, "near", rng)
                for _ in range(40):  # servo_free's loop, keeping the end pose
                    rgb, _ = rig.render(T)
                    with torch.inference_mode():
                        R, t = predict_T_c_c0(torch, model, reference, resize_like_estimator(rgb, (128, 160))[None],
                                              False)
                    step = se3.make(np.asarray(R[0], dtype=np.float64), np.asarray(t[0], dtype=np.float64) * scale)
                    if se3.translation_norm(step) < 3e-4 and se3.angle(step) < math.radians(0.3):
                        break
                    T = T @ clamp_increment(step, 0.02, math.radians(10.0))
                E = se3.inv(T_w_c0) @ T
                rv = np.degrees(se3.matrix_to_rotvec(E[:3, :3]))
                t_mm = E[:3, 3] * 1e3
                rest = t_mm - (p - E[:3, :3] @ p) * 1e3
                print(f"reference {g} (look-at {p[2] * 1e3:.0f} mm): rotation x {rv[0]:+.2f} y {rv[1]:+.2f} "
                      f"z {rv[2]:+.2f} deg; translation {t_mm[0]:+.2f} {t_mm[1]:+.2f} {t_mm[2]:+.2f} mm; minus the "
                      f"orbit's {rest[0]:+.2f} {rest[1]:+.2f} {rest[2]:+.2f} mm")
    finally:
        rig.close()


if __name__ == "__main__":
    main()
