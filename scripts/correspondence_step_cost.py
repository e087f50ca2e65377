"""One anchored step, camera-head reading against correspondence reading (median ms, 1 thread).

The shipped RAM-insertion stand-in reads its own anchor with the camera head; a model trained with
``train.objective: correspondences`` (e.g. ``vgmvs learn ... --recipe learn/correspondences``) reads its anchor by
correspondences and PnP. The two are interleaved on their anchors' images, so both see the same machine load.

    python scripts/correspondence_step_cost.py DIR/model.safetensors ANCHOR_NAME [--iters 100]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", help="a model with a correspondence head (its anchors/ beside it)")
    ap.add_argument("anchor", help="the anchor's name in the model's anchors/ folder")
    ap.add_argument("--iters", type=int, default=100)
    args = ap.parse_args()
    import torch
    from vgmvs_vggt.estimator import VggtOmegaEstimator
    from vgmvs_vggt.estimator_config import VggtOmegaConfig

    torch.set_num_threads(1)
    plain = VggtOmegaEstimator(VggtOmegaConfig(checkpoint="models/vggt_omega_small_scenes/model.safetensors",
                                               long_side=160, threads=1, anchored=True))
    corr = VggtOmegaEstimator(VggtOmegaConfig(checkpoint=args.checkpoint, long_side=160, threads=1, anchored=True,
                                              anchor=args.anchor, reading="correspondences"))
    frames = {plain: plain.anchor.frame(), corr: corr.anchor.frame()}
    times: dict = {plain: [], corr: []}
    for est, frame in frames.items():
        est.set_reference(frame)
    for k in range(args.iters + 20):
        for est, frame in frames.items():
            t0 = time.perf_counter()
            est.estimate(frame)
            if k >= 20:  # the first calls warm the allocator up
                times[est].append((time.perf_counter() - t0) * 1000.0)
    a, b = np.median(times[plain]), np.median(times[corr])
    print(f"camera-head reading {a:.2f} ms, correspondence reading {b:.2f} ms (median of {args.iters}), x{b / a:.2f}")


if __name__ == "__main__":
    main()
