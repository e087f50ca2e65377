"""``vgmvs vggt inspect CHECKPOINT`` and ``vgmvs vggt bench --preset P --height H --width W``."""

from __future__ import annotations

import argparse
import json
from collections import defaultdict


def add_commands(subparsers) -> None:
    p = subparsers.add_parser("vggt", help="VGGT-Ω / VGGT: inspect checkpoints, benchmark latency")
    sub = p.add_subparsers(dest="vggt_command", required=True)

    ins = sub.add_parser("inspect", help="variant, preset, parameter counts per module and dtypes of a checkpoint")
    ins.add_argument("checkpoint", help="local .safetensors / .pt / .pth file")
    ins.add_argument("--json", action="store_true", help="print JSON instead of text")
    ins.set_defaults(func=cmd_inspect)

    b = sub.add_parser("bench", help="latency of a servo step (reference cached) and of an uncached pair")
    b.add_argument("--preset", default="vggt_omega_small")
    b.add_argument("--height", type=int, default=240)
    b.add_argument("--width", type=int, default=320)
    b.add_argument("--iters", type=int, default=20)
    b.add_argument("--warmup", type=int, default=3)
    b.add_argument("--device", default="auto")
    b.add_argument("--threads", type=int, default=None)
    b.add_argument("--dtype", default="float32", choices=["float32", "bfloat16", "float16"])
    b.add_argument("--autocast", default="bf16", choices=["none", "bf16", "fp16"])
    b.add_argument("--json", action="store_true", help="print JSON instead of text")
    b.set_defaults(func=cmd_bench)


def inspect_checkpoint(path: str) -> dict:
    """Variant, preset (or the mismatch), parameter counts per module, dtypes of a checkpoint file."""
    from .checkpoint import CheckpointError, detect_preset, detect_variant, read_state_dict

    sd = read_state_dict(path)
    variant = detect_variant(sd)
    preset, error = None, None
    for depth in (True, False):
        try:
            preset = detect_preset(sd, enable_depth=depth)
            break
        except CheckpointError as exc:
            error = str(exc)
    buffers = ("bias_mask", "periods")
    top: dict[str, int] = defaultdict(int)
    second: dict[str, int] = defaultdict(int)
    dtypes: dict[str, int] = defaultdict(int)
    for k, v in sd.items():
        dtypes[str(v.dtype).replace("torch.", "")] += v.numel()
        if k.rsplit(".", 1)[-1] in buffers:
            continue
        parts = k.split(".")
        top[parts[0]] += v.numel()
        second[".".join(parts[:2])] += v.numel()
    return {
        "path": str(path),
        "variant": variant,
        "preset": preset,
        "preset_error": None if preset else error,
        "keys": len(sd),
        "parameters": sum(top.values()),
        "parameters_per_module": dict(top),
        "parameters_per_submodule": dict(second),
        "dtypes": dict(dtypes),
    }


def cmd_inspect(args: argparse.Namespace) -> int:
    info = inspect_checkpoint(args.checkpoint)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{info['path']}: {info['variant']}, preset {info['preset'] or '(none matches)'}, {info['keys']} keys, "
          f"{info['parameters']:,} parameters")
    if info["preset_error"]:
        print(info["preset_error"])
    print("dtypes (elements): " + ", ".join(f"{k} {v:,}" for k, v in info["dtypes"].items()))
    for name, n in info["parameters_per_module"].items():
        print(f"  {name:<34} {n:>15,}")
        for sub, m in info["parameters_per_submodule"].items():
            if sub.startswith(name + "."):
                print(f"    {sub:<32} {m:>15,}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import bench, format_report

    r = bench(preset=args.preset, height=args.height, width=args.width, iters=args.iters, warmup=args.warmup,
              device=args.device, threads=args.threads, dtype=args.dtype, autocast=args.autocast)
    print(json.dumps(r, indent=2) if args.json else format_report(r))
    return 0
