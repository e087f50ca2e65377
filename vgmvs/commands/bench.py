"""`vgmvs bench CONFIG`: the paper's Table I and Fig. 3 in simulation (see vgmvs.bench)."""

from __future__ import annotations

import argparse
import shlex
import sys


def _names(text: str | None) -> list[str] | None:
    return [n.strip() for n in text.split(",") if n.strip()] if text else None


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="benchmark methods on the paper's protocol (Table I, Fig. 3)",
                              description="Run every (task, setting, method, trial) of a bench config in worker "
                              "processes; write results.json, table.md, table.csv, Fig.-3-style plots and README.md "
                              "into --out. Finished trials are logged as they end, so --resume continues an "
                              "interrupted bench.")
    p.add_argument("config", help="bench config: a YAML file, or a bundled config by name (e.g. bench/table1; "
                   "`vgmvs configs list`)")
    p.add_argument("--trials", type=int, default=None, metavar="N",
                   help="trials per cell for every setting (default: each setting's own count, paper: 100 / 20)")
    p.add_argument("--workers", type=int, default=1, metavar="W",
                   help="local: worker processes (default 1: in-process); ray: at most W trials in flight "
                   "(default: as many as the cluster has CPUs)")
    p.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="local processes, or one Ray task per trial (pip install \"vgmvs[ray]\"; same outputs)")
    p.add_argument("--address", default=None, metavar="auto|HOST:PORT",
                   help="ray: the cluster to join (`ray start --head` prints it); default: start a local Ray")
    p.add_argument("--out", default="runs/bench", help="output folder (default: runs/bench)")
    p.add_argument("--resume", action="store_true", help="continue the bench in --out, skipping finished trials")
    p.add_argument("--tasks", default=None, metavar="A,B", help="only these tasks")
    p.add_argument("--settings", default=None, metavar="A,B", help="only these settings")
    p.add_argument("--methods", default=None, metavar="A,B", help="only these methods")
    p.add_argument("--record-trial", action="store_true",
                   help="record the plotted trial of every method with rerun (recordings/ in --out)")
    p.add_argument("--publish", default=None, metavar="DIR",
                   help="also copy table.md, table.csv, README.md and the plots to DIR (e.g. docs/bench)")
    p.add_argument("--report-only", action="store_true",
                   help="with --resume: write the outputs from the trials finished so far, run nothing")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a bench config field, e.g. --set seed=8123 or --set loop.tau_t_mm=0.1 "
                   "(repeatable; as `vgmvs run --set`)")
    p.add_argument("--dry-run", action="store_true", help="validate the config and print the plan; run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_bench)


def _load(config: str, overrides: list[str]):
    """The bench config of CONFIG with its --set overrides (the file's folder kept for relative paths)."""
    from vgmvs.bench import load_bench_config, parse_bench_config
    from vgmvs.config import apply_overrides, load_yaml
    from vgmvs.resources import find_config

    if not overrides:
        return load_bench_config(config)
    file = find_config(config)
    bench = parse_bench_config(apply_overrides(load_yaml(file), overrides), str(file))
    bench._config_dir = file.resolve().parent
    return bench


def cmd_bench(args: argparse.Namespace) -> int:
    from vgmvs.bench import plan_trials, run_bench
    from vgmvs.plugins import default_registry

    if args.trials is not None and args.trials < 1:
        print(f"error: --trials must be >= 1 (got {args.trials})", file=sys.stderr)
        return 2
    if args.workers < 1:
        print(f"error: --workers must be >= 1 (got {args.workers})", file=sys.stderr)
        return 2
    if args.address is not None and args.backend != "ray":
        print("error: --address is the Ray cluster's: add --backend ray", file=sys.stderr)
        return 2
    if args.report_only and not args.resume:
        print("error: --report-only reads an existing bench: add --resume (and the same options)", file=sys.stderr)
        return 2
    filters = {"tasks": _names(args.tasks), "settings": _names(args.settings), "methods": _names(args.methods)}
    if args.dry_run:
        bench = _load(args.config, args.overrides)
        plan = plan_trials(bench, default_registry(), trials=args.trials, source=args.config, **filters)
        cells: dict[tuple[str, str, str], int] = {}
        for t in plan:  # guarded trials (a `guard:` block) are their own cells, in table_guard.md
            key = (t.task, t.setting, t.method + (" [guard]" if t.guard else ""))
            cells[key] = cells.get(key, 0) + 1
        for (task, setting, method), n in cells.items():
            print(f"{task:18s} {setting:14s} {method:16s} {n:4d} trials")
        print(f"{args.config}: OK, {len(plan)} trials in {len(cells)} cells")
        return 0
    command = "vgmvs " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["bench"] else None
    from vgmvs.bench.engine import BenchError

    try:
        config = _load(args.config, args.overrides) if args.overrides else args.config
        outcome = run_bench(config, args.out, trials=args.trials, workers=args.workers, resume=args.resume,
                            record_trial=True if args.record_trial else None, progress=not args.no_progress,
                            command=command, publish=args.publish, report_only=args.report_only,
                            backend=args.backend, address=args.address, **filters)
    except BenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return _interrupted(args, command)
    print((outcome.out_dir / "table.md").read_text())
    print(f"{outcome.ran} trials run in {outcome.wall_time_s:.1f} s; wrote {outcome.out_dir}/results.json, table.md, "
          f"table.csv, README.md" + "".join(f", {p}" for p in outcome.plots))
    if outcome.errors:
        print(f"warning: {outcome.errors} trials raised inside a component (reason 'error', see results.json); "
              f"--resume runs them again", file=sys.stderr)
        return 1
    return 0


def _interrupted(args: argparse.Namespace, command: str | None) -> int:
    """Ctrl-C: one line saying what is kept and how to go on; exit code 130 (128 + SIGINT), as shells use."""
    from pathlib import Path

    from vgmvs.bench.engine import LOG_NAME, read_log

    log = Path(args.out) / LOG_NAME
    again = command or f"vgmvs bench {args.config} --out {args.out}"
    if "--resume" not in again.split():
        again += " --resume"
    print(f"interrupted: {len(read_log(log))} finished trials are kept in {log}; continue with: {again}",
          file=sys.stderr)
    return 130
