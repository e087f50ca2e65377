"""Latency of one servo step (reference cached) and of an uncached pair, for a preset with random weights or a
checkpoint.

``symmetric`` also times the step of ``symmetric: true`` (both frame orders), and ``vs_modules`` the plain step
through the model's modules (``fused_step: false``, the reference implementation) against the default fused step,
each interleaved call by call with the plain step so both see the same machine load.

Latency does not depend on the weights, so no checkpoint is needed (``checkpoint`` times a shipped model). A
"step" is exactly what the servo loop calls: ``estimator.estimate(frame)`` on a uint8 image of the given size
(preprocessing included).

``compile_mode`` wraps the model's per-step calls (``aggregate``, ``predict_pose_enc``) in ``torch.compile``:
``default``, ``reduce-overhead`` (on CUDA, CUDA graphs through inductor's cudagraph trees) or ``max-autotune``;
the first compiled call's time (the compile) is reported apart, the warm-up calls absorb the recompiles. It
compiles the module path, so the step runs with ``fused_step: false`` then.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path
from typing import Any

import numpy as np


def _peak_rss_mib() -> float:
    """Peak resident set size of this process so far (Linux reports KiB, macOS bytes)."""
    import resource
    import sys

    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0


COMPILE_MODES = ("none", "default", "reduce-overhead", "max-autotune")


def compile_step(est, mode: str, sync, backend: str = "inductor") -> dict[str, Any] | None:
    """Replace ``est.model.aggregate`` / ``predict_pose_enc`` by ``torch.compile``d versions (``mode`` one of
    COMPILE_MODES); returns the dict the report shows (``first_call_ms`` is filled in by the first call) and,
    under ``"_restore"``, a function that puts the eager methods back. ``backend="eager"`` (tests) only traces."""
    if mode == "none":
        return None
    if mode not in COMPILE_MODES:
        raise ValueError(f"compile mode {mode!r}: use one of {', '.join(COMPILE_MODES)}")
    import torch

    kwargs = {} if mode == "default" or backend != "inductor" else {"mode": mode}
    model = est.model
    eager = (model.aggregate, model.predict_pose_enc)
    aggregate = torch.compile(eager[0], dynamic=False, backend=backend, **kwargs)
    head = torch.compile(eager[1], dynamic=False, backend=backend, **kwargs)
    info: dict[str, Any] = {"mode": mode, "backend": backend, "first_call_ms": None}

    def restore() -> None:
        model.aggregate, model.predict_pose_enc = eager

    def first_timed(fn):
        def call(*args, **kw):
            if info["first_call_ms"] is not None:
                return fn(*args, **kw)
            t0 = time.perf_counter()
            out = fn(*args, **kw)
            sync()
            info["first_call_ms"] = (time.perf_counter() - t0) * 1000.0
            return out
        return call

    model.aggregate = first_timed(aggregate)
    model.predict_pose_enc = head
    info["_restore"] = restore
    return info


def _stats(ms: list[float], cpu_ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms)
    return {
        "median_ms": float(np.median(a)),
        "p90_ms": float(np.percentile(a, 90)),
        "min_ms": float(a.min()),
        # process CPU time per call (all threads): robust to other processes sharing the cores
        "cpu_median_ms": float(np.median(cpu_ms)),
    }


def bench(
    preset: str = "vggt_omega_small",
    height: int = 240,
    width: int = 320,
    iters: int = 20,
    warmup: int = 3,
    device: str = "auto",
    threads: int | None = None,
    dtype: str = "float32",
    autocast: str = "bf16",
    compile_mode: str = "none",
    compile_backend: str = "inductor",
    pair: bool = True,
    long_side: int | None = None,
    symmetric: bool = False,
    checkpoint: str | None = None,
    vs_modules: bool = False,
    images: str | None = None,
    anchored: bool = False,
) -> dict[str, Any]:
    """Run the benchmark; returns a JSON-friendly dict (see ``format_report``)."""
    import torch

    from vgmvs.types import Frame

    from .config import preset as get_preset
    from .estimator import VggtEstimator, VggtOmegaEstimator
    from .estimator_config import VggtOmegaConfig

    if checkpoint is not None:
        from .checkpoint import detect_variant, read_state_dict
        from .hub import local_checkpoint

        preset, variant = None, detect_variant(read_state_dict(local_checkpoint(checkpoint)))
    else:
        variant = get_preset(preset).variant
    cls = VggtOmegaEstimator if variant == "vggt_omega" else VggtEstimator
    cfg = VggtOmegaConfig(
        preset=preset, checkpoint=checkpoint, allow_random_weights=checkpoint is None, device=device, threads=threads,
        dtype=dtype, autocast=autocast, long_side=long_side, fused_step=compile_mode == "none",
    )
    est = cls(cfg)
    # same weights; their steps are timed interleaved with the plain one (same load)
    sym = cls(cfg.model_copy(update={"symmetric": True})) if symmetric else None
    mod = cls(cfg.model_copy(update={"fused_step": False})) if vs_modules else None
    rng = np.random.default_rng(0)
    K = np.array([[width, 0, width / 2], [0, width, height / 2], [0, 0, 1.0]])
    frames = [
        Frame(rgb=rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8), K=K, timestamp=float(i))
        for i in range(4)
    ]
    views = frames[1:]  # the images the two step paths' poses are compared on
    if images is not None:  # real views: a reference-set shard (`reference` and `images` arrays, uint8 RGB)
        with np.load(images) as shard:
            ref_rgb, view_rgbs = shard["reference"], shard["images"]
        height, width = ref_rgb.shape[:2]
        K = np.array([[width, 0, width / 2], [0, width, height / 2], [0, 0, 1.0]])
        views = [Frame(rgb=v, K=K, timestamp=float(i)) for i, v in enumerate(view_rgbs)]
        frames = [Frame(rgb=ref_rgb, K=K, timestamp=0.0), *views[:3]]
    anc = None
    if anchored:  # the anchored step (anchor.py): an anchor of the frames' camera; its content does not matter
        import tempfile

        from .anchor import Anchor, write_anchor

        anchor_rgb = rng.integers(0, 256, size=frames[0].rgb.shape, dtype=np.uint8)
        with tempfile.TemporaryDirectory() as tmp:  # the estimator reads the anchor's file at construction
            path = write_anchor(Path(tmp), Anchor(name="bench", rgb=anchor_rgb, K=K, input_hw=None))
            anc = cls(cfg.model_copy(update={"anchored": True, "anchor": str(path)}))
    sync = torch.cuda.synchronize if est.device.type == "cuda" else (lambda: None)
    compiled = compile_step(est, compile_mode, sync, compile_backend)

    def timed(fn) -> dict[str, float]:
        wall, cpu = [], []
        for i in range(warmup + iters):
            sync()
            t0, c0 = time.perf_counter(), time.process_time()
            fn(i)
            sync()
            if i >= warmup:
                wall.append((time.perf_counter() - t0) * 1000.0)
                cpu.append((time.process_time() - c0) * 1000.0)
        return _stats(wall, cpu)

    def timed_interleaved(fns) -> list[dict[str, float]]:
        wall: list[list[float]] = [[] for _ in fns]
        cpu: list[list[float]] = [[] for _ in fns]
        for i in range(warmup + iters):
            for j, fn in enumerate(fns):
                sync()
                t0, c0 = time.perf_counter(), time.process_time()
                fn(i)
                sync()
                if i >= warmup:
                    wall[j].append((time.perf_counter() - t0) * 1000.0)
                    cpu[j].append((time.process_time() - c0) * 1000.0)
        return [_stats(w, c) for w, c in zip(wall, cpu)]

    t0 = time.perf_counter()
    est.set_reference(frames[0])
    sync()
    ref_ms = (time.perf_counter() - t0) * 1000.0
    others = [e for e in (sym, mod, anc) if e is not None]
    for e in others:
        e.set_reference(frames[0])
    stats = timed_interleaved([(lambda i, e=e: e.estimate(frames[1 + i % 3])) for e in (est, *others)])
    c = stats[0]
    named = dict(zip([k for k, e in (("sym", sym), ("mod", mod), ("anc", anc)) if e is not None], stats[1:]))
    s, m, a = named.get("sym"), named.get("mod"), named.get("anc")
    modules_diff = None
    if mod is not None:  # the fused step must give the module path's pose (to float rounding)
        modules_diff = max(float(np.abs(est.estimate(f).T_c_c0 - mod.estimate(f).T_c_c0).max()) for f in views)
    u = timed(lambda i: est.estimate_pair(frames[0].rgb, frames[1 + i % 3].rgb)) if pair else None
    if compiled is not None:  # the compiled step must give the eager step's pose (bf16: to its rounding)
        T_compiled = est.estimate(frames[1]).T_c_c0
        compiled.pop("_restore")()
        compiled["max_abs_diff_vs_eager"] = float(np.abs(T_compiled - est.estimate(frames[1]).T_c_c0).max())
    return {
        "preset": preset or est.model.checkpoint_info["preset"],
        "checkpoint": checkpoint,
        "variant": variant,
        "step_path": "fused" if est._fused is not None else "modules",
        "input_hw": [height, width],
        "images": images,
        "compared_views": len(views) if mod is not None else None,
        "model_hw": list(est.input_hw),
        "parameters": sum(p.numel() for p in est.model.parameters()),
        "iters": iters,
        "step_cached": c,
        "step_symmetric": s,
        "symmetric_over_plain": s["median_ms"] / c["median_ms"] if s else None,
        "step_anchored": a,
        "anchored_over_plain": {"median_ms": a["median_ms"] / c["median_ms"],
                                "cpu_median_ms": a["cpu_median_ms"] / c["cpu_median_ms"]} if a else None,
        "step_modules": m,
        "plain_over_modules": {"median_ms": c["median_ms"] / m["median_ms"],
                               "cpu_median_ms": c["cpu_median_ms"] / m["cpu_median_ms"]} if m else None,
        "max_abs_diff_vs_modules": modules_diff,
        "pair_uncached": u,
        "cached_over_uncached": c["median_ms"] / u["median_ms"] if u else None,
        "set_reference_ms": ref_ms,
        "torch": torch.__version__,
        "device": str(est.device) + (f" ({torch.cuda.get_device_name(est.device)})" if est.device.type == "cuda" else
                                     f" ({platform.processor() or platform.machine()})"),
        "threads": torch.get_num_threads(),
        "dtype": dtype,
        "autocast": autocast if est.device.type == "cuda" else "none",
        "compile": compiled,
        "peak_rss_mib": _peak_rss_mib(),
        **({"peak_gpu_mib": torch.cuda.max_memory_allocated(est.device) / 2**20} if est.device.type == "cuda" else {}),
    }


def _step_line(label: str, t: dict[str, float], note: str) -> str:
    """One timed step path of the report: its label, latency figures and a note in brackets."""
    return (f"  servo step, {label:<17} median {t['median_ms']:.2f} ms  p90 {t['p90_ms']:.2f} ms "
            f"({1000.0 / t['median_ms']:.1f} Hz)  min {t['min_ms']:.2f}  cpu {t['cpu_median_ms']:.2f} ms  ({note})")


def format_report(r: dict[str, Any]) -> str:
    c, u = r["step_cached"], r["pair_uncached"]
    weights = f", {r['checkpoint']}" if r.get("checkpoint") else ", random weights"
    lines = [
        f"preset {r['preset']} ({r['variant']}, {r['parameters'] / 1e6:.2f} M params{weights}), input "
        f"{r['input_hw'][0]}x{r['input_hw'][1]} -> model {r['model_hw'][0]}x{r['model_hw'][1]}, {r['iters']} iters",
        _step_line("reference cached:", c, f"{r.get('step_path', 'modules')} step"),
    ]
    m = r.get("step_modules")
    if m is not None:
        ratio = r["plain_over_modules"]
        lines.append(_step_line("module path:", m, "fused_step: false, timed interleaved"))
        on = f"{r['compared_views']} views of {r['images']}" if r.get("images") else "random images"
        lines.append(f"  step / module-path step: median x{ratio['median_ms']:.3f}, cpu x{ratio['cpu_median_ms']:.3f}; "
                     f"pose (T_c_c0 entries) differs by {r['max_abs_diff_vs_modules']:.2e} at most on {on}")
    s = r.get("step_symmetric")
    if s is not None:
        lines.append(_step_line("symmetric:", s, f"x{r['symmetric_over_plain']:.2f} the plain step, timed "
                                "interleaved with it"))
    a = r.get("step_anchored")
    if a is not None:
        ratio = r["anchored_over_plain"]
        lines.append(_step_line("anchored:", a, f"x{ratio['median_ms']:.3f} the plain step, cpu "
                                f"x{ratio['cpu_median_ms']:.3f}; timed interleaved"))
    if u is not None:
        lines += [
            f"  uncached pair:                median {u['median_ms']:.2f} ms  p90 {u['p90_ms']:.2f} ms  "
            f"min {u['min_ms']:.2f}  cpu {u['cpu_median_ms']:.2f} ms",
            f"  cached / uncached: {r['cached_over_uncached']:.3f}   set_reference: {r['set_reference_ms']:.1f} ms",
        ]
    else:
        lines.append(f"  set_reference: {r['set_reference_ms']:.1f} ms (uncached pair not measured)")
    comp = r.get("compile")
    if comp:
        first = comp["first_call_ms"]
        lines.append(f"  torch.compile mode {comp['mode']}: first call (compiling) "
                     + (f"{first / 1000.0:.1f} s" if first is not None else "not timed")
                     + f", pose differs from the eager step's by {comp['max_abs_diff_vs_eager']:.2e} at most")
    lines += [
        f"  torch {r['torch']}, device {r['device']}, threads {r['threads']}, dtype {r['dtype']}, "
        f"autocast {r['autocast']}, peak RSS {r['peak_rss_mib']:.0f} MiB",
    ]
    return "\n".join(lines)
