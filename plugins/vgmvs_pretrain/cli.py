"""`vgmvs pretrain`: render random scenes, train a small VGGT-Ω, evaluate it on unseen scenes."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

VAL_SEED_OFFSET = 1_000_003  # held-out scenes come from another seed: never seen in training


def _split_cfg(cfg, split: str):
    if split == "train":
        return cfg.data
    return cfg.data.model_copy(update={"seed": cfg.data.seed + VAL_SEED_OFFSET})


def _generate_range(args: tuple) -> int:
    cfg_json, split, out, first, count, progress = args
    from vgmvs_pretrain.config import PretrainConfig
    from vgmvs_pretrain.datagen import generate

    cfg = PretrainConfig.model_validate_json(cfg_json)
    generate(_split_cfg(cfg, split), Path(out), first, count, progress=progress)
    return count


def generate_all(cfg, data_dir: Path, workers: int) -> float:
    """Render every missing train/val shard with ``workers`` processes; return wall seconds."""
    import multiprocessing as mp

    t0 = time.perf_counter()
    jobs = []
    for split, n in (("train", cfg.data.train_scenes), ("val", cfg.data.val_scenes)):
        per = -(-n // workers)
        for w in range(workers):
            first, count = w * per, min(per, n - w * per)
            if count > 0:
                jobs.append((cfg.model_dump_json(), split, str(data_dir / split), first, count, w == 0))
    if workers == 1:
        for job in jobs:
            _generate_range(job)
    else:
        with mp.get_context("spawn").Pool(workers) as pool:
            pool.map(_generate_range, jobs)
    return time.perf_counter() - t0


def cmd_data(args) -> int:
    from vgmvs_pretrain.config import load_pretrain_config

    cfg = load_pretrain_config(args.config, args.overrides)
    seconds = generate_all(cfg, Path(args.out) / "data", args.workers)
    print(f"shards ready in {Path(args.out) / 'data'} ({seconds:.0f} s)")
    return 0


def cmd_run(args) -> int:
    from vgmvs_pretrain.config import load_pretrain_config
    from vgmvs_pretrain.train import train

    cfg = load_pretrain_config(args.config, args.overrides)
    out = Path(args.out)
    seconds = generate_all(cfg, out / "data", args.workers)
    print(f"data: {cfg.data.train_scenes} train + {cfg.data.val_scenes} held-out scenes x "
          f"{cfg.data.views_per_scene} views ({seconds:.0f} s)")
    summary = train(cfg, out / "data", out)
    summary["data_seconds"] = seconds
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary["held_out"], indent=2))
    print(f"weights: {out / 'model.safetensors'}")
    return 0


def cmd_eval(args) -> int:
    import torch
    from vgmvs_vggt import load_checkpoint

    from vgmvs_pretrain.config import load_pretrain_config
    from vgmvs_pretrain.datagen import shard_path
    from vgmvs_pretrain.train import PairData, evaluate

    cfg = load_pretrain_config(args.config, args.overrides)
    data_dir = Path(args.data)
    generate_all(cfg.model_copy(update={"data": cfg.data.model_copy(update={"train_scenes": 1})}), data_dir,
                 args.workers)
    val = PairData([shard_path(data_dir / "val", i) for i in range(cfg.data.val_scenes)])
    model = load_checkpoint(args.weights)
    result = evaluate(torch, model, val)
    print(json.dumps(result, indent=2))
    return 0


def stand_in_data(cfg, data_dir: Path, workers: int, progress: bool = True) -> dict:
    from vgmvs_pretrain.scene_data import generate

    report = {}
    report["train"] = generate(cfg.data, data_dir / "train", workers, progress)
    val_cfg = cfg.data.model_copy(update={"seed": cfg.data.seed + VAL_SEED_OFFSET,
                                          "shards_per_task": cfg.val_shards_per_task})
    report["val"] = generate(val_cfg, data_dir / "val", workers, progress)
    for name, extra in cfg.extra_data.items():  # same tasks as the main set, their own sampler settings
        report[name] = generate(extra.model_copy(update={"tasks": cfg.data.tasks}), data_dir / name, workers, progress)
    return report


def cmd_scene_data(args) -> int:
    from vgmvs_pretrain.config import load_stand_in_config

    cfg = load_stand_in_config(args.config, args.overrides)
    report = stand_in_data(cfg, Path(args.out) / "data", args.workers)
    for split, r in report.items():
        print(f"{split}: {r['views_rendered']} views rendered in {r['seconds']:.0f} s ({r['views_per_s']:.1f}/s)")
    return 0


def _terminate_as_interrupt() -> None:
    """SIGTERM (``kill``, a job scheduler) stops training as Ctrl-C does: the steps since the last checkpoint are
    saved. A job started in the background by a script ignores SIGINT, so SIGTERM is how one stops it."""
    import signal

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)


def cmd_scene_train(args) -> int:
    from vgmvs_adapters.train import init_distributed

    from vgmvs_pretrain.config import load_stand_in_config
    from vgmvs_pretrain.scene_train import train

    cfg = load_stand_in_config(args.config, args.overrides)
    out = Path(args.out)
    _terminate_as_interrupt()
    dist = init_distributed(cfg.train.backend)  # under torchrun rank 0 renders, the others wait
    try:
        if dist.main:
            stand_in_data(cfg, out / "data", args.workers)
        dist.barrier()
        summary = train(cfg, out / "data", out)
        # rank 0 evaluates and saves after the last step; the others wait for it here, so no rank leaves
        # while the group is still up (a process that exits with a live gloo group aborts in its destructor)
        dist.barrier()
    finally:
        if dist.enabled:
            import torch.distributed

            torch.distributed.destroy_process_group()
    if not dist.main:
        return 0
    print(json.dumps(summary["held_out"], indent=2))
    print(f"weights: {out / 'model.safetensors'}")
    return 0


def cmd_scene_eval(args) -> int:
    import torch
    from vgmvs_vggt import load_checkpoint

    from vgmvs_pretrain.config import load_stand_in_config
    from vgmvs_pretrain.scene_train import TaskViews, evaluate

    cfg = load_stand_in_config(args.config, args.overrides)
    data_dir = Path(args.out) / "data"
    stand_in_data(cfg, data_dir, args.workers)
    val = [TaskViews(data_dir / "val" / name, cfg.val_shards_per_task, cfg.train.points) for name in cfg.data.tasks]
    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)
    model = load_checkpoint(args.weights)
    result = {"plain": evaluate(torch, model, val, cfg.train.eval_views),
              "symmetric": evaluate(torch, model, val, cfg.train.eval_views, symmetric=True)}
    print(json.dumps(result, indent=2))
    return 0


def cmd_scene_loop(args) -> int:
    from vgmvs_pretrain.free_loop import run

    report = run(args.run_config, args.weights, starts=args.starts, kind=args.kind, seed=args.seed,
                 symmetric=args.symmetric)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps({k: v for k, v in report.items() if k != "trials"}, indent=2))
    return 0


def cmd_scene_dagger(args) -> int:
    from vgmvs_pretrain.config import load_stand_in_config
    from vgmvs_pretrain.dagger import collect

    cfg = load_stand_in_config(args.config, args.overrides)
    if not Path(args.weights).exists():
        print(f"error: --weights {args.weights}: no such file")
        return 2
    if min(args.kind_probs) < 0 or abs(sum(args.kind_probs) - 1.0) > 1e-6:
        print(f"error: --kind-probs {' '.join(f'{p:g}' for p in args.kind_probs)}: shares must be >= 0 and sum to 1")
        return 2
    for task, run_config in cfg.data.tasks.items():
        task_dir = Path(args.out) / "data" / args.name / task
        report = collect(run_config, args.weights, task_dir, args.shards, seed=args.seed,
                         starts_per_shard=args.starts_per_shard, kind_probs=tuple(args.kind_probs),
                         model_hw=tuple(cfg.data.model_hw), workers=args.workers)
        print(f"{task}: " + json.dumps(report))
    print(f"add them to training with --set 'extra_views=[{args.name}]'")
    return 0


def cmd_scene_curve(args) -> int:
    """The learning curve of a stand-in run (its eval_log.jsonl) as a markdown table."""
    rows = [json.loads(line) for line in (Path(args.run) / "eval_log.jsonl").read_text().splitlines() if line]
    if not rows:
        print(f"error: {args.run}/eval_log.jsonl holds no evaluation yet")
        return 2
    t_bins, r_bins = rows[0]["t_bins_mm"], rows[0]["r_bins_deg"]
    if args.task:  # one scene's curve (evaluations of a multi-task run hold one per task)
        known = sorted(rows[-1].get("by_task", {}))
        if args.task not in known:
            print(f"error: no held-out errors of task {args.task!r} in {args.run}/eval_log.jsonl "
                  f"(per-task entries: {', '.join(known) or 'none, a single-task run'})")
            return 2
        rows = [{"step": r["step"], "minutes": r["minutes"], **r["by_task"][args.task]}
                for r in rows if args.task in r.get("by_task", {})]
    t_head = " / ".join(f"{a:g}-{b:g}" for a, b in zip(t_bins[:-1], t_bins[1:]))
    r_head = " / ".join(f"{a:g}-{b:g}" for a, b in zip(r_bins[:-1], r_bins[1:]))
    epe = "epe_px_median" in rows[0]  # train.objective correspondences: the end-point error, the poses by PnP
    print(f"| step | min | rel. t error by translation bin ({t_head} mm) | rel. R error by angle bin ({r_head} deg) "
          "| median e_t (mm) | median e_R (deg) | identity pair (mm / deg) |"
          + (" EPE median / p90 (px) |" if epe else ""))
    print("|---|---|---|---|---|---|---|" + ("---|" if epe else ""))
    for r in rows:
        t = " / ".join(f"{v:.2f}" for v in r["t_rel_by_bin"])
        q = " / ".join(f"{v:.2f}" for v in r["r_rel_by_bin"])
        e = f" {r['epe_px_median']:.2f} / {r['epe_px_p90']:.2f} |" if epe else ""
        print(f"| {r['step']} | {r['minutes']:.0f} | {t} | {q} | {r['t_err_mm_median']:.2f} | "
              f"{r['r_err_deg_median']:.2f} | {r['identity_t_mm']:.2f} / {r['identity_r_deg']:.2f} |{e}")
    return 0


def cmd_export(args) -> int:
    from vgmvs_pretrain.checkpoint import export_weights

    info = export_weights(Path(args.checkpoint), Path(args.out), args.preset)
    print(f"{args.out}: the model of {args.checkpoint} at step {info['step']} ({info['train_minutes']:.1f} min)")
    return 0


def cmd_engine_bench(args) -> int:
    from vgmvs_pretrain.engine_bench import run

    report = run(args.run_config, n_views=args.views, seed=args.seed)
    text = json.dumps(report, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("pretrain", help="pre-train the small VGGT-Ω stand-ins on renders of the task scenes "
                              "(scene-*; run/data/eval: the random-tabletop model, the lineage root)")
    sub = p.add_subparsers(dest="pretrain_command", required=True)

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("config", nargs="?", default=None, help="pretrain config YAML (default: built-in)")
        q.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
        q.add_argument("--workers", type=int, default=2, help="processes rendering scenes")

    q = sub.add_parser("run", help="render data (resumable) and train (resumable) into --out")
    common(q)
    q.add_argument("--out", required=True, help="output folder: data/, checkpoint.pt, model.safetensors, logs")
    q.set_defaults(func=cmd_run)
    q = sub.add_parser("data", help="only render the scenes")
    common(q)
    q.add_argument("--out", required=True)
    q.set_defaults(func=cmd_data)
    q = sub.add_parser("eval", help="held-out accuracy of a weights file on unseen random scenes")
    common(q)
    q.add_argument("--weights", required=True, help="model .safetensors")
    q.add_argument("--data", required=True, help="folder for the held-out shards (rendered if missing)")
    q.set_defaults(func=cmd_eval)
    # the task-scene stand-in (configs/pretrain/vggt_omega_small_scenes.yaml)
    q = sub.add_parser("scene-data", help="render the task-scene views (free-camera rig; seeded, resumable)")
    common(q)
    q.add_argument("--out", required=True, help="run folder; views go to OUT/data/{train,val}/<task>/")
    q.set_defaults(func=cmd_scene_data)
    q = sub.add_parser("scene-train", help="render missing views, then train the stand-in (resumable) into --out")
    common(q)
    q.add_argument("--out", required=True, help="run folder: data/, checkpoint.pt, model.safetensors, logs")
    q.set_defaults(func=cmd_scene_train)
    q = sub.add_parser("scene-eval", help="held-out error per magnitude bin of a weights file (plain, symmetric)")
    common(q)
    q.add_argument("--weights", required=True, help="model .safetensors")
    q.add_argument("--out", required=True, help="run folder whose data/val views are used (rendered if missing)")
    q.set_defaults(func=cmd_scene_eval)
    q = sub.add_parser("scene-loop", help="free-camera closed loop of a weights file in a task scene (no arm)")
    q.add_argument("run_config", help="run config whose scene and robot camera are used")
    q.add_argument("--weights", required=True, help="model .safetensors")
    q.add_argument("--starts", type=int, default=20)
    q.add_argument("--kind", choices=["near", "small", "large"], default="near",
                   help="near: 10-40 mm / 1-4 deg; small / large: the benchmark's start poses")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--symmetric", action="store_true", help="average f(I0, I) with f(I, I0)^-1")
    q.add_argument("--json", default=None, help="also write the report (with every trial) to this file")
    q.set_defaults(func=cmd_scene_loop)
    q = sub.add_parser("scene-dagger", help="servo a free camera with a model, keep the visited states as views")
    common(q)
    q.add_argument("--weights", required=True, help="the model that drives the loop (.safetensors)")
    q.add_argument("--out", required=True, help="run folder; views go to OUT/data/NAME/<task>/")
    q.add_argument("--name", default="dagger", help="the view set's folder name (train.extra_views)")
    q.add_argument("--shards", type=int, default=24, help="shards per task (missing ones are made)")
    q.add_argument("--starts-per-shard", type=int, default=10)
    q.add_argument("--seed", type=int, default=100, help="the starts' seed (never a benchmark seed)")
    q.add_argument("--kind-probs", type=float, nargs=3, default=[0.2, 0.45, 0.35],
                   metavar=("NEAR", "SMALL", "LARGE"),
                   help="shares of near / small / large starts (sum 1); large-heavy rounds visit far, tilted states")
    q.set_defaults(func=cmd_scene_dagger)
    q = sub.add_parser("scene-curve", help="a stand-in run's held-out error per bin over training (markdown)")
    q.add_argument("run", help="the run folder (holds eval_log.jsonl)")
    q.add_argument("--task", default=None, help="one task's curve (a multi-task run; default: all pooled)")
    q.set_defaults(func=cmd_scene_curve)
    q = sub.add_parser("export", help="the model of a training checkpoint.pt as a .safetensors weights file")
    q.add_argument("checkpoint", help="checkpoint.pt of a pretrain run")
    q.add_argument("--out", required=True, help="weights file to write (.safetensors)")
    q.add_argument("--preset", default="vggt_omega_small", help="preset recorded in the file's metadata")
    q.set_defaults(func=cmd_export)

    q = sub.add_parser("engine-bench", help="time the data-engine candidates (TinyRenderer, EGL, keyframe synthesis)")
    q.add_argument("run_config", nargs="?", default="configs/ram_insertion_oracle.yaml",
                   help="run config whose scene and robot are rendered")
    q.add_argument("--views", type=int, default=200, help="near-goal views per candidate")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--json", default=None, help="also write the report to this file")
    q.set_defaults(func=cmd_engine_bench)
