"""``vgmvs vggt inspect CHECKPOINT``, ``vgmvs vggt fetch hf://OWNER/REPO/FILE[@REV]`` and
``vgmvs vggt bench --preset P --height H --width W``."""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict


def add_commands(subparsers) -> None:
    p = subparsers.add_parser("vggt", help="VGGT-Ω / VGGT: inspect checkpoints, benchmark latency")
    sub = p.add_subparsers(dest="vggt_command", required=True)

    ins = sub.add_parser("inspect", help="variant, preset, parameter counts per module and dtypes of a checkpoint")
    ins.add_argument("checkpoint", help="local .safetensors / .pt / .pth file, or hf://OWNER/REPO/FILE[@REVISION]")
    ins.add_argument("--json", action="store_true", help="print JSON instead of text")
    ins.set_defaults(func=cmd_inspect)

    fe = sub.add_parser("fetch", help="download a checkpoint from the Hugging Face hub into its cache, then inspect it",
                        description="Download hf://OWNER/REPO/FILE[@REVISION] into the standard hub cache (HF_HOME) "
                        "with a progress bar, print its local path and the `vgmvs vggt inspect` summary. Needs "
                        "pip install \"vgmvs[hub]\"; gated repositories need HF_TOKEN or `hf auth login`.")
    fe.add_argument("uri", help="hf://OWNER/REPO/FILE[@REVISION], e.g. hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt")
    fe.add_argument("--json", action="store_true", help="print JSON (path and inspect summary) instead of text")
    fe.set_defaults(func=cmd_fetch)

    an = sub.add_parser("anchor", help="record a scene's anchor view (anchored readings) beside a model",
                        description="Capture the reference view of RUN_CONFIG's scene with its robot (the view a run "
                        "would use as its reference) and write OUT/NAME.png and OUT/NAME.json: the anchor that "
                        "`estimator: {anchored: true}` reads every image against. A stand-in's anchor is the view it "
                        "was trained against: record it with the config the model was trained for, into the "
                        "model's anchors/ folder.")
    an.add_argument("config", help="a run config (file or bundled name): its scene, robot and estimator")
    an.add_argument("--out", required=True, help="the folder, usually <model folder>/anchors")
    an.add_argument("--name", default=None, help="the anchor's name (default: the scene's name)")
    an.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field")
    an.set_defaults(func=cmd_anchor)

    b = sub.add_parser("bench", help="latency of a servo step (reference cached) and of an uncached pair")
    b.add_argument("--preset", default="vggt_omega_small")
    b.add_argument("--height", type=int, default=None, help="input height (default 240; --train: 128)")
    b.add_argument("--width", type=int, default=None, help="input width (default 320; --train: 160)")
    b.add_argument("--iters", type=int, default=20)
    b.add_argument("--warmup", type=int, default=3)
    b.add_argument("--device", default="auto")
    b.add_argument("--threads", type=int, default=None)
    b.add_argument("--dtype", default="float32", choices=["float32", "bfloat16", "float16"])
    b.add_argument("--autocast", default="bf16", choices=["none", "bf16", "fp16"])
    b.add_argument("--compile", default="none", choices=["none", "default", "reduce-overhead", "max-autotune"],
                   help="torch.compile the step (reduce-overhead: CUDA graphs on CUDA); the first call is timed apart")
    b.add_argument("--no-pair", action="store_true", help="skip the uncached pair (halves the time of a big model)")
    b.add_argument("--train", action="store_true",
                   help="instead: pre-training throughput (pairs/s) of the preset, one vgmvs pretrain step on random "
                   "pairs (default size 128x160, --batch 16; no data loading)")
    b.add_argument("--batch", type=int, default=16, help="--train: pairs per step")
    b.add_argument("--long-side", type=int, default=None, help="the estimator's long_side (resize before the model)")
    b.add_argument("--symmetric", action="store_true",
                   help="also time the symmetric step (symmetric: true), interleaved with the plain one")
    b.add_argument("--checkpoint", default=None,
                   help="time this model (file or hf:// URI; its preset is detected) instead of random weights")
    b.add_argument("--vs-modules", action="store_true",
                   help="also time the step through the model's modules (fused_step: false), interleaved with the "
                   "default fused step, and compare their poses")
    b.add_argument("--images", default=None,
                   help="a reference-set shard (.npz with uint8 `reference` and `images`): time and compare on "
                   "these views instead of random images (sets the input size)")
    b.add_argument("--anchored", action="store_true",
                   help="also time the anchored step (anchored: true: the current image read against an anchor, "
                   "composed with the reference's cached reading), interleaved with the plain one")
    b.add_argument("--json", action="store_true", help="print JSON instead of text")
    b.set_defaults(func=cmd_bench)


def inspect_checkpoint(path: str) -> dict:
    """Variant, preset (or the mismatch), parameter counts per module, dtypes, and which published checkpoint
    it is (by file name, checked against the architecture and the text-alignment keys)."""
    from .checkpoint import CheckpointError, detect_preset, detect_variant, read_state_dict, text_alignment_keys
    from .hub import local_checkpoint, published

    local = local_checkpoint(path)
    if local.suffix == ".safetensors" and local.is_file():  # safetensors' own error on a broken file is a traceback
        from vgmvs.config import ConfigError
        from vgmvs.resources import safetensors_problem

        why = safetensors_problem(local)
        if why:
            raise ConfigError(f"{local}: {why}; point it at a complete .safetensors file")
    sd = read_state_dict(local)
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
    text = text_alignment_keys(sd)
    return {
        "path": str(local),
        "source": str(path),
        "published": _published_info(published(path), preset, bool(text)),
        "text_alignment": {"keys": len(text), "parameters": sum(sd[k].numel() for k in text),
                           "skipped": bool(text)},
        "variant": variant,
        "preset": preset,
        "preset_error": None if preset else error,
        "keys": len(sd),
        "parameters": sum(top.values()),
        "parameters_per_module": dict(top),
        "parameters_per_submodule": dict(second),
        "dtypes": dict(dtypes),
    }


def _published_info(pub, preset: str | None, has_text: bool) -> dict | None:
    """The published checkpoint a file name stands for, and whether the file's contents agree with it."""
    if pub is None:
        return None
    problems = []
    if preset != "vggt_omega_1b":
        problems.append(f"its architecture is {preset or 'no preset'}, not vggt_omega_1b")
    if has_text != pub.text_aligned:
        problems.append("it has text-alignment keys" if has_text else "it has no text-alignment keys")
    return {"name": pub.name, "uri": pub.uri, "resolution": pub.resolution, "text_aligned": pub.text_aligned,
            "note": pub.note, "matches": not problems, "problems": problems}


def summary_lines(info: dict) -> list[str]:
    """The text report of ``inspect_checkpoint`` (also printed by ``vgmvs vggt fetch``)."""
    lines = [f"{info['path']}: {info['variant']}, preset {info['preset'] or '(none matches)'}, {info['keys']} keys, "
             f"{info['parameters']:,} parameters"]
    pub = info["published"]
    if pub is not None:
        verdict = "" if pub["matches"] else " -- but the file does not fit it: " + "; ".join(pub["problems"])
        lines.append(f"published checkpoint {pub['name']} ({pub['resolution']} px, text-aligned "
                     f"{'yes' if pub['text_aligned'] else 'no'}): {pub['note']}; estimator.long_side: "
                     f"{pub['resolution']} matches its training resolution{verdict}")
    ta = info["text_alignment"]
    if ta["keys"]:
        lines.append(f"text-alignment head: {ta['keys']} keys, {ta['parameters']:,} parameters -- skipped when "
                     f"loaded (the pose estimator does not use it)")
    if info["preset_error"]:
        lines.append(info["preset_error"])
    lines.append("dtypes (elements): " + ", ".join(f"{k} {v:,}" for k, v in info["dtypes"].items()))
    for name, n in info["parameters_per_module"].items():
        lines.append(f"  {name:<34} {n:>15,}")
        for sub, m in info["parameters_per_submodule"].items():
            if sub.startswith(name + "."):
                lines.append(f"    {sub:<32} {m:>15,}")
    return lines


def _one_line_error(exc: Exception) -> int:
    print(f"error: {exc}", file=sys.stderr)
    return 2


def cmd_anchor(args: argparse.Namespace) -> int:
    from vgmvs.resources import find_config

    from .anchor_record import main_record

    args.config = str(find_config(args.config))
    return main_record(args)


def cmd_inspect(args: argparse.Namespace) -> int:
    from .checkpoint import CheckpointError
    from .hub import HubError

    try:
        info = inspect_checkpoint(args.checkpoint)
    except (HubError, CheckpointError) as exc:  # CheckpointError: not a checkpoint (an unknown suffix, a non-dict)
        return _one_line_error(exc)
    print(json.dumps(info, indent=2) if args.json else "\n".join(summary_lines(info)))
    return 0


def cmd_fetch(args: argparse.Namespace) -> int:
    from .hub import HubError, is_hub_uri, published, resolve

    if not is_hub_uri(args.uri):
        return _one_line_error(ValueError(f"{args.uri!r}: fetch takes hf://OWNER/REPO/FILE[@REVISION]; "
                                          f"a local file needs no fetching (`vgmvs vggt inspect FILE`)"))
    try:
        path = resolve(args.uri)  # huggingface_hub draws the progress bar on stderr
        info = inspect_checkpoint(str(path))
    except HubError as exc:
        return _one_line_error(exc)
    info["source"] = args.uri
    info["published"] = _published_info(published(args.uri), info["preset"], info["text_alignment"]["keys"] > 0)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(path)
    print("\n".join(summary_lines(info)))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import bench, format_report

    if args.train:
        from .bench_train import format_train_report, train_bench

        r = train_bench(preset=args.preset, height=args.height or 128, width=args.width or 160, batch=args.batch,
                        iters=args.iters, warmup=args.warmup, device=args.device, threads=args.threads,
                        autocast=args.autocast)
        print(json.dumps(r, indent=2) if args.json else format_train_report(r))
        return 0
    r = bench(preset=args.preset, height=args.height or 240, width=args.width or 320, iters=args.iters,
              warmup=args.warmup, device=args.device, threads=args.threads, dtype=args.dtype, autocast=args.autocast,
              compile_mode=args.compile, pair=not args.no_pair, long_side=args.long_side, symmetric=args.symmetric,
              checkpoint=args.checkpoint, vs_modules=args.vs_modules, images=args.images, anchored=args.anchored)
    print(json.dumps(r, indent=2) if args.json else format_report(r))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m vgmvs_vggt.cli vggt ...``: the same commands where vgmvs is importable but not installed
    (its entry points, which add ``vgmvs vggt``, are then missing), e.g. a bare GPU machine."""
    from vgmvs.cli import Parser  # no abbreviations, its subcommands' parsers included

    parser = Parser(prog="python -m vgmvs_vggt.cli")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
