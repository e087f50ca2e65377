"""Fine-tuning throughput: time the parts of one training step on random images.

    python -m vgmvs_adapters.bench_finetune --preset vggt_omega_small --hw 128 160 --batch 16 --steps 5

Parts: ``augment`` (photometric augmentation of both images of each pair), ``aggregator`` (frozen forward,
no grad), ``head`` (camera head forward + loss + backward + AdamW step). Prints wall and process-CPU seconds
per step and pairs/s, so a busy shared machine (CPU time << wall time) can be recognised.
"""

from __future__ import annotations

import argparse
import json
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0], allow_abbrev=False)
    ap.add_argument("--preset", default="vggt_omega_small")
    ap.add_argument("--hw", type=int, nargs=2, default=(128, 160), metavar=("H", "W"), help="model input size")
    ap.add_argument("--batch", type=int, default=16, help="pairs per step")
    ap.add_argument("--steps", type=int, default=5, help="timed steps (after one warm-up step)")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--autocast", choices=["none", "bf16"], default="bf16", help="aggregator autocast on CUDA")
    args = ap.parse_args(argv)

    import numpy as np
    import torch
    from vgmvs_vggt.model import build_model, init_random_weights

    from vgmvs_adapters import augment as aug
    from vgmvs_adapters.finetune_config import AugmentConfig
    from vgmvs_adapters.losses import HandEye, camera_to_ee, pose_enc_to_q_t, pose_loss, quat_exp

    if args.threads:
        torch.set_num_threads(args.threads)
    dev = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available() else
                       ("cpu" if args.device == "auto" else args.device))
    model = init_random_weights(build_model(args.preset)).to(dev).eval()
    for p in model.parameters():
        p.requires_grad_(False)
    for p in model.camera_head.parameters():
        p.requires_grad_(True)
    he = HandEye().to(dev)
    opt = torch.optim.AdamW([*model.camera_head.parameters(), *he.parameters()], lr=1e-4)
    rng = np.random.default_rng(0)
    B, (H, W) = args.batch, args.hw
    imgs = torch.rand(B, 2, 3, H, W, device=dev)
    q_lab = quat_exp(torch.randn(B, 3, device=dev) * 0.1)
    t_lab = torch.randn(B, 3, device=dev) * 0.05
    acfg = AugmentConfig()

    def sync():
        if dev.type == "cuda":
            torch.cuda.synchronize()

    def autocast():
        if dev.type == "cuda" and args.autocast == "bf16":
            return torch.autocast("cuda", dtype=torch.bfloat16)
        from contextlib import nullcontext

        return nullcontext()

    parts = {"augment": [0.0, 0.0], "aggregator": [0.0, 0.0], "head": [0.0, 0.0]}

    def timed(name, fn, record):
        sync()
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        sync()
        if record:
            parts[name][0] += time.perf_counter() - w
            parts[name][1] += time.process_time() - c
        return out

    for step in range(args.steps + 1):
        rec = step > 0
        x = timed("augment", lambda: aug.apply(imgs.reshape(2 * B, 3, H, W),
                                                aug.draw_params(acfg, 2 * B, rng)).reshape(B, 2, 3, H, W), rec)

        def agg(x=x):
            with torch.no_grad(), autocast():
                return model.aggregate(x, pose_only=True)

        tokens = timed("aggregator", agg, rec)

        def head(tokens=tokens):
            enc = model.predict_pose_enc(tokens)
            q, t = pose_enc_to_q_t(enc.float())
            q_ec, t_ec = he()
            q, t = camera_to_ee(q, t, q_ec, t_ec)
            loss, *_ = pose_loss(q, t, q_lab, t_lab, lambda_t=1, lambda_R=1, d_max=0.3, theta_max=0.5)
            opt.zero_grad()
            loss.backward()
            opt.step()

        timed("head", head, rec)
    n = args.steps
    total = sum(v[0] for v in parts.values())
    doc = {"preset": args.preset, "input_hw": [H, W], "batch": B, "device": str(dev),
           "threads": torch.get_num_threads(), "steps": n, "pairs_per_s": B * n / total,
           "per_step": {k: {"wall_s": v[0] / n, "cpu_s": v[1] / n, "share": v[0] / total} for k, v in parts.items()}}
    print(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
