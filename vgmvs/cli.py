"""``vgmvs`` command line: run, validate, plugins, plus the commands in ``vgmvs/commands/`` and plugins'.

Exit codes: 2 for bad input (config, arguments), 130 on Ctrl-C, 1 for anything else that went wrong, else 0;
``vgmvs run`` also says how its trial ended (vgmvs/exit_codes.py: 0 done, 3 not converged or task failed, 4 a
safety stop or robot error). A bench records every ending as a result and exits 0.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import pkgutil
import sys
from pathlib import Path

# One OpenBLAS thread for every command, a single bench worker included: numpy's OpenBLAS splits even the small
# per-tick products over every core and its threads spin there, slowing rendering and physics on a shared
# machine (docs/baselines.md). Must be set before numpy loads; a value in the environment wins. Bench worker
# processes inherit it; torch's own threads (OMP_NUM_THREADS, estimator.threads) are not affected.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from vgmvs.config import ConfigError


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that takes no abbreviations: ``--set`` must not be read as ``--settings``. The
    subcommands' parsers, plugins' included, are of this class too (add_subparsers makes parsers of its own)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)


def _add_run_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="run config: a YAML file, or a bundled config by name "
                        "(e.g. ram_insertion_oracle; `vgmvs configs list`)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config field, e.g. --set estimator.gain=0.5 (repeatable)")


def load_run_config_arg(config: str, overrides: list[str]):
    """(RunConfig, its file) for a CONFIG argument: a YAML file or a bundled config name. Relative input paths in
    the component sections resolve from the config's folder, the current directory or the bundled data
    (vgmvs.resources); a .safetensors file they name must be complete."""
    from vgmvs.config import COMPONENT_SECTIONS, apply_overrides, load_yaml, parse_run_config
    from vgmvs.resources import check_input_files, find_config, resolve_config_paths

    path = find_config(config)
    data = resolve_config_paths(apply_overrides(load_yaml(path), overrides), path.parent, COMPONENT_SECTIONS)
    check_input_files(data, str(path), COMPONENT_SECTIONS)
    return parse_run_config(data, str(path)), path


def cmd_run(args: argparse.Namespace) -> int:
    from vgmvs.exit_codes import INTERRUPTED, run_exit_code
    from vgmvs.outputs import write_result
    from vgmvs.runner import build_components, make_observers, run_trial

    overrides = list(args.overrides)
    if args.rerun:
        overrides.append(f"record.rerun={Path(args.rerun).resolve()}")
    if getattr(args, "rerun_live", None):  # quoted: YAML would read 1:20 as a base-60 number
        overrides.append("record.rerun_live=true" if args.rerun_live is True
                         else f"record.rerun_live='{args.rerun_live}'")
    if getattr(args, "dry_run", False):
        overrides.append("safety.dry_run=true")
    cfg, path = load_run_config_arg(args.config, overrides)
    out = Path(args.out)
    if cfg.record.rerun and not Path(cfg.record.rerun).is_absolute():
        # a recording named in the config goes with the run's other outputs
        out.mkdir(parents=True, exist_ok=True)
        cfg.record.rerun = str(out / cfg.record.rerun)
    from vgmvs.safety import check_loop_limits

    check_loop_limits(cfg.safety, cfg.loop, str(path))  # before anything is built or moves
    parts = build_components(cfg, source=str(path))
    echo = (lambda line: print(line, flush=True)) if cfg.safety.dry_run else None
    try:
        result = run_trial(cfg, parts, make_observers(cfg, run_name=path.stem, T_e_c=parts.robot.T_e_c), echo=echo)
    except KeyboardInterrupt:  # outside the loop (which stops the arm itself and returns "interrupted")
        parts.robot.stop()
        print("interrupted: the robot was stopped; no result written", file=sys.stderr)
        return INTERRUPTED
    finally:
        parts.close()
    write_result(result, cfg.model_dump(mode="json"), out, plot=cfg.record.plot)
    _print_result(result, out, cfg.record.rerun)
    if cfg.safety.dry_run:
        s = result.info["safety"]
        print(f"dry run: {s['commands']} commands not sent, largest step {s['max_step_mm']:.2f} mm / "
              f"{s['max_step_deg']:.2f} deg, ended by {result.reason}")
    return run_exit_code(result, dry_run=cfg.safety.dry_run)


def _fmt(value: float | None, unit: str) -> str:
    return "n/a" if value is None else f"{value:.3f} {unit}"


def _print_result(result, out: Path, recording: str | None = None) -> None:
    verdict = {True: "success", False: "failed", None: "no task check"}[result.success]
    print(f"{'converged' if result.converged else 'NOT converged'} ({result.reason}) after "
          f"{result.iterations} iterations, {result.sim_time_s:.2f} s simulated, {result.wall_time_s:.1f} s wall")
    print(f"terminal error: e_t = {_fmt(result.e_t_mm, 'mm')}, e_R = {_fmt(result.e_R_deg, 'deg')}")
    print(f"task: {verdict}")
    if result.info.get("error"):  # the loop caught a crash and stopped the arm
        print(f"error: {result.info['error']}")
    written = [out / "result.json", out / "steps.csv", out / "plot.png", recording]
    print("wrote " + ", ".join(str(p) for p in written if p is not None and Path(p).exists()))


def cmd_validate(args: argparse.Namespace) -> int:
    from vgmvs.config import resolve_run_config
    from vgmvs.plugins import default_registry

    cfg, path = load_run_config_arg(args.config, args.overrides)
    resolved = resolve_run_config(cfg, default_registry(), str(path))
    for kind, comp in resolved.items():
        print(f"{kind:10s} {comp.entry.name:20s} ({comp.entry.plugin})")
    print(f"{path}: OK")
    return 0


def cmd_plugins(args: argparse.Namespace) -> int:
    from vgmvs.extras import extra_of
    from vgmvs.plugins import KINDS, default_registry

    def extra(cls: type) -> dict | None:  # a component that needs an optional extra (hardware SDKs)
        x = extra_of(cls)
        return None if x is None else {"name": x.name, "installed": x.installed(), "pip": x.pip}

    registry = default_registry()
    doc = {
        "components": {
            kind: [{"name": e.name, "plugin": e.plugin, "distribution": e.distribution,
                    "class": f"{e.cls.__module__}.{e.cls.__qualname__}", "extra": extra(e.cls)}
                   for e in sorted(registry.entries[kind].values(), key=lambda e: e.name)]
            for kind in KINDS
        },
        "loaded": registry.report.loaded,
        "failed": [{"plugin": n, "error": err} for n, err in registry.report.failed],
    }
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    for kind in KINDS:
        print(f"{kind}s:")
        for item in doc["components"][kind]:
            x = item["extra"]
            needs = "" if x is None else (f"  [vgmvs[{x['name']}] installed]" if x["installed"]
                                          else f"  [vgmvs[{x['name']}] not installed: {x['pip']}]")
            print(f"  {item['name']:20s} {item['plugin']} ({item['distribution']}){needs}")
    for item in doc["failed"]:
        print(f"failed to load plugin {item['plugin']}: {item['error']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="vgmvs", description="Visual servoing with visual geometry models")
    sub = parser.add_subparsers(dest="command", required=True)

    from vgmvs.exit_codes import EPILOG

    p = sub.add_parser("run", help="run one servo trial", description="Run one servo trial: reference, start "
                       "pose, closed loop, task motion; print the terminal errors and write result.json, steps.csv, "
                       "plot.png to --out.", epilog=EPILOG)
    _add_run_args(p)
    p.add_argument("--out", default="runs/latest", help="output folder (default: runs/latest)")
    p.add_argument("--rerun", default=None, metavar="PATH", help="write a rerun recording (.rrd)")
    p.add_argument("--rerun-live", nargs="?", const=True, default=None, metavar="HOST:PORT",
                   help="also stream to a running rerun viewer (default address 127.0.0.1:9876)")
    p.add_argument("--dry-run", action="store_true",
                   help="run the loop on live images and print each command it would send, without moving "
                        "(safety.dry_run; docs/safety.md)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("validate", help="check a run config without running it")
    _add_run_args(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("plugins", help="list registered components and plugin load failures")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_plugins)

    # Core commands that live in their own modules (collect, adapt, bench, ...): each module has
    # ``register(subparsers)``.
    import vgmvs.commands

    for info in sorted(pkgutil.iter_modules(vgmvs.commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"vgmvs.commands.{info.name}").register(sub)

    from vgmvs.plugins import plugin_manager

    pm, _ = plugin_manager()
    for name, plugin in pm.list_name_plugin():
        add_commands = getattr(plugin, "vgmvs_add_commands", None)
        if add_commands is None:
            continue
        try:
            add_commands(subparsers=sub)
        except Exception as exc:  # one plugin's broken command must not take the whole CLI down
            print(f"warning: plugin {name!r} failed to add its commands: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
    return parser


def user_error(exc: BaseException, hint: str | None = None) -> int:
    """Print bad input as ``error: PATH: what is wrong; what to do``, one line per problem; exit code 2."""
    problems = [" ".join(p.split()) for p in str(exc).split("\n") if p.strip()] or [type(exc).__name__]
    if hint:
        problems[-1] += f"; make it with: {' '.join(hint.split())}"
    for problem in problems:
        print(f"error: {problem}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, in the handler below, not as a traceback at exit
        return code
    except BrokenPipeError:
        # the reader went away (`vgmvs configs list | head`): stop quietly, as other command-line tools do; stdout
        # points at /dev/null so the interpreter's last flush cannot fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:  # Ctrl-C: a line, not a traceback; 130 = 128 + SIGINT, as shells report it
        print(f"interrupted: vgmvs {args.command} stopped (Ctrl-C)", file=sys.stderr)
        return 130
    except ConfigError as exc:
        return user_error(exc)
    except (FileNotFoundError, FileExistsError, NotADirectoryError, IsADirectoryError) as exc:
        from vgmvs.artifacts import hint_for

        return user_error(exc, hint_for(str(exc)))


if __name__ == "__main__":
    sys.exit(main())
