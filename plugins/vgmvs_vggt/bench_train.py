"""Pre-training throughput of a preset (pairs/s): the model side of one ``vgmvs pretrain`` step, timed.

One step is what ``vgmvs_pretrain.train`` does per batch, on random pairs instead of rendered ones: the whole model
in train mode, ``predict_pose_enc(aggregate(x, pose_only=True))`` on ``[B, 2, 3, H, W]``, an L1 pose loss,
backward, gradient clipping and an AdamW step. Data loading and rendering are not included (they run on the CPU
in the pre-training's own processes), so this is the ceiling the model sets on a device.
"""

from __future__ import annotations

import platform
import time
from typing import Any

import numpy as np


def train_bench(
    preset: str = "vggt_omega_small",
    height: int = 128,
    width: int = 160,
    batch: int = 16,
    iters: int = 20,
    warmup: int = 3,
    device: str = "auto",
    threads: int | None = None,
    autocast: str = "none",
    seed: int = 0,
) -> dict[str, Any]:
    """Time ``iters`` training steps after ``warmup``; returns a JSON-friendly dict (``format_train_report``)."""
    from contextlib import nullcontext

    import torch

    from .bench import _peak_rss_mib, _stats
    from .config import preset as get_preset
    from .model import build_model, init_random_weights

    if threads is not None:
        torch.set_num_threads(threads)
    dev = torch.device("cuda" if device == "auto" and torch.cuda.is_available() else
                       ("cpu" if device == "auto" else device))
    model = init_random_weights(build_model(get_preset(preset)), seed=seed).to(dev).train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=0.05)
    gen = torch.Generator(device="cpu").manual_seed(seed)
    x = torch.rand(batch, 2, 3, height, width, generator=gen).to(dev)
    target = torch.randn(batch, 2, 9, generator=gen).to(dev)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
    amp = (torch.autocast(device_type="cuda", dtype=torch.bfloat16 if autocast == "bf16" else torch.float16)
           if dev.type == "cuda" and autocast != "none" else nullcontext())

    def step() -> float:
        with amp:
            tokens = model.aggregate(x, pose_only=True)
        pred = model.predict_pose_enc(tokens)
        loss = (pred - target).abs().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        return float(loss.detach())

    wall, cpu, losses = [], [], []
    for i in range(warmup + iters):
        sync()
        t0, c0 = time.perf_counter(), time.process_time()
        losses.append(step())
        sync()
        if i >= warmup:
            wall.append((time.perf_counter() - t0) * 1000.0)
            cpu.append((time.process_time() - c0) * 1000.0)
    s = _stats(wall, cpu)
    out: dict[str, Any] = {
        "preset": preset,
        "input_hw": [height, width],
        "batch_pairs": batch,
        "iters": iters,
        "parameters": sum(p.numel() for p in model.parameters()),
        "step": s,
        "pairs_per_s": batch * 1000.0 / s["median_ms"],
        "loss_finite": bool(np.isfinite(losses).all()),
        "torch": torch.__version__,
        "device": str(dev) + (f" ({torch.cuda.get_device_name(dev)})" if dev.type == "cuda" else
                              f" ({platform.processor() or platform.machine()})"),
        "threads": torch.get_num_threads(),
        "autocast": autocast if dev.type == "cuda" else "none",
        "peak_rss_mib": _peak_rss_mib(),
    }
    if dev.type == "cuda":
        out["peak_gpu_mib"] = torch.cuda.max_memory_allocated(dev) / 2**20
    return out


def format_train_report(r: dict[str, Any]) -> str:
    s = r["step"]
    return "\n".join([
        f"pre-training step of {r['preset']} ({r['parameters'] / 1e6:.2f} M params), {r['batch_pairs']} pairs of "
        f"{r['input_hw'][0]}x{r['input_hw'][1]}, {r['iters']} iters",
        f"  step: median {s['median_ms']:.1f} ms  p90 {s['p90_ms']:.1f} ms  cpu {s['cpu_median_ms']:.1f} ms  -> "
        f"{r['pairs_per_s']:.1f} pairs/s (model only: no data loading)",
        f"  torch {r['torch']}, device {r['device']}, threads {r['threads']}, autocast {r['autocast']}, "
        f"peak RSS {r['peak_rss_mib']:.0f} MiB" + (f", peak GPU {r['peak_gpu_mib']:.0f} MiB"
                                                   if "peak_gpu_mib" in r else ""),
    ])
