"""Per-step latency of the feature estimators (and the IBVS law) on this machine: `vgmvs ibvs-bench`.

Images are the textured plane of ``vgmvs_ibvs.synthetic`` at the requested sizes (a perturbed view against
the reference), so the numbers measure the estimators, not a renderer. One warm-up call, then ``--repeats``
timed calls of ``estimator.estimate`` + ``controller.increment``; the wall-clock median and 90th percentile are
printed with the median process CPU time (all threads), which a loaded machine inflates less than wall time.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vgmvs import se3

DEFAULT_SIZES = ("480x640", "256x256")


def _parse_size(text: str) -> tuple[int, int]:
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r} must be HxW, e.g. 480x640") from None
    return h, w


def bench_estimator(name: str, estimator, hw: tuple[int, int], repeats: int, tiled: bool = False) -> dict:
    """Time ``repeats`` steps on one image pair of size hw; ``tiled`` puts an ART-VS estimator in its tiled phase."""
    from vgmvs_ibvs.config import IbvsConfig
    from vgmvs_ibvs.controller import IbvsController
    from vgmvs_ibvs.synthetic import PlaneCamera, looking_down

    h, w = hw
    camera = PlaneCamera(hw, fx=0.9 * w)
    T_w_c0 = looking_down(0.2)
    estimator.set_reference(camera.render(T_w_c0))
    if tiled:
        estimator.switch.tiled = True  # time the tiled phase directly
    frame = camera.render(T_w_c0 @ se3.make(se3.rotvec_to_matrix(np.radians([2, -1, 4])), [0.01, 0.005, -0.015]))
    ctrl = IbvsController(IbvsConfig(), T_e_c=np.eye(4), dt=1 / 30)
    ctrl.increment(estimator.estimate(frame))  # warm-up
    ms, cpu, n = [], [], 0
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        f = estimator.estimate(frame)
        ctrl.increment(f)
        ms.append((time.perf_counter() - t0) * 1000.0)
        cpu.append((time.process_time() - c0) * 1000.0)
        n = len(f.s)
    info = f.info
    return {"estimator": name, "hw": f"{h}x{w}", "median_ms": float(np.median(ms)),
            "p90_ms": float(np.percentile(ms, 90)), "cpu_ms": float(np.median(cpu)),
            "hz": 1000.0 / float(np.median(ms)), "n_points": n,
            "phase": info.get("phase"), "label": getattr(estimator, "label", name)}


def random_dinov2_backend(arch: str = "vits14", device: str = "cpu"):
    """A DINOv2 backend with random weights: its latency equals the real model's; its matches mean nothing."""
    import torch

    from vgmvs_ibvs.config import Dinov2Config
    from vgmvs_ibvs.descriptors import Dinov2Dense
    from vgmvs_ibvs.dinov2_backbone import build_dinov2

    model = build_dinov2(arch)
    backend = Dinov2Dense(Dinov2Config(arch=arch, checkpoint="<random>", device=device), model=model)
    backend.label = f"dinov2_{arch} RANDOM weights on {device} (latency only)"
    torch.manual_seed(0)
    return backend


def run_bench(sizes: list[tuple[int, int]], repeats: int, which: list[str], threads: int | None,
              device: str = "cpu") -> list[dict]:
    import cv2

    from vgmvs_ibvs.artvs import ArtVsEstimator
    from vgmvs_ibvs.config import ArtVsConfig, OrbIbvsConfig
    from vgmvs_ibvs.orb import OrbIbvsEstimator

    if threads:
        cv2.setNumThreads(threads)
        if any("dinov2" in w for w in which):
            import torch

            torch.set_num_threads(threads)
    rows = []
    for hw in sizes:
        if "orb_ibvs" in which:
            rows.append(bench_estimator("orb_ibvs", OrbIbvsEstimator(OrbIbvsConfig()), hw, repeats))
        for phase in ("coarse", "tiled"):
            if f"artvs_{phase}" not in which:
                continue
            est = ArtVsEstimator(ArtVsConfig(descriptor={"type": "dense_sift"}))
            rows.append(bench_estimator(f"artvs_{phase}", est, hw, repeats, tiled=phase == "tiled"))
        for phase in ("coarse", "tiled"):
            if f"artvs_dinov2_{phase}" not in which:
                continue
            est = ArtVsEstimator(ArtVsConfig(descriptor={"type": "dinov2", "checkpoint": "<random>"}),
                                 descriptor=random_dinov2_backend(device=device))
            rows.append(bench_estimator(f"artvs_dinov2_{phase}", est, hw, repeats, tiled=phase == "tiled"))
    return rows


def cmd_bench(args: argparse.Namespace) -> int:
    rows = run_bench(args.size or [_parse_size(s) for s in DEFAULT_SIZES], args.repeats, args.estimators,
                     args.threads, args.device)
    for r in rows:
        print(f"{r['estimator']:20s} {r['hw']:>8s}  wall median {r['median_ms']:7.1f} ms  p90 {r['p90_ms']:7.1f} ms  "
              f"({r['hz']:6.1f} Hz)  CPU {r['cpu_ms']:7.1f} ms  {r['n_points']:4d} points  [{r['label']}]")
    if args.json:
        print(json.dumps(rows, indent=2))
    return 0


def register_command(subparsers) -> None:
    p = subparsers.add_parser("ibvs-bench", help="per-step latency of orb_ibvs / artvs (weight-free) on this machine")
    p.add_argument("--size", type=_parse_size, action="append", help="HxW (repeatable; default 480x640, 256x256)")
    p.add_argument("--repeats", type=int, default=20, help="timed calls per estimator and size")
    p.add_argument("--estimators", nargs="+", default=["orb_ibvs", "artvs_coarse", "artvs_tiled"],
                   choices=["orb_ibvs", "artvs_coarse", "artvs_tiled", "artvs_dinov2_coarse", "artvs_dinov2_tiled"])
    p.add_argument("--device", default="cpu", help="torch device for the random-weight DINOv2 timing")
    p.add_argument("--threads", type=int, default=None, help="cv2/torch threads (default: their choice)")
    p.add_argument("--json", action="store_true", help="also print the rows as JSON")
    p.set_defaults(func=cmd_bench)
