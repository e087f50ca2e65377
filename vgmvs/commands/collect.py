"""``vgmvs collect CONFIG --out DIR``: record a scene dataset along a conical spiral (paper Sec. III-E).

Rerunning the same command into the same folder resumes an interrupted collection. Exit codes: vgmvs/exit_codes.py
(0 recorded, 3 ended early, 4 a safety stop / robot error / component exception, 2 bad config, 130 Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import sys


def register(subparsers) -> None:
    from vgmvs.exit_codes import COLLECT_EPILOG

    p = subparsers.add_parser(
        "collect", help="collect image–pose pairs along a conical spiral around the target (resumable)",
        description="Record a scene dataset (images + TCP poses) along a conical spiral around the target "
                    "(paper Sec. III-E). Rerunning the same command into the same folder resumes an interrupted "
                    "collection. See docs/collection.md.", epilog=COLLECT_EPILOG)
    p.add_argument("config", help="collect config (YAML), e.g. configs/collect/kinematic.yaml, or a bundled "
                   "config's name (collect/kinematic)")
    p.add_argument("--out", required=True, help="dataset folder (created, or resumed when it exists)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set capture.max_frames=500 (repeatable)")
    p.add_argument("--rerun", default=None, metavar="PATH", help="write a rerun recording (.rrd) of the collection")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_collect)


def cmd_collect(args: argparse.Namespace) -> int:
    from vgmvs.collect import collect, parse_collect_config
    from vgmvs.exit_codes import FAULT, INTERRUPTED, collect_exit_code, robot_error_code
    from vgmvs.types import RobotError

    overrides = list(args.overrides)
    if args.rerun:
        overrides.append(f"record.rerun={args.rerun}")
    if args.no_progress:
        overrides.append("capture.progress=false")
    from vgmvs.config import COMPONENT_SECTIONS, ConfigError, apply_overrides, load_yaml
    from vgmvs.resources import find_config, resolve_config_paths

    path = find_config(args.config)  # a file, or a bundled config name such as collect/ram_insertion
    data = resolve_config_paths(apply_overrides(load_yaml(path), overrides), path.parent, COMPONENT_SECTIONS)
    cfg = parse_collect_config(data, str(path))
    try:
        summary = collect(cfg, args.out, source=args.config,
                          extra_meta={"command": ["vgmvs", "collect", args.config, "--out", args.out,
                                                  *[f"--set={o}" for o in args.overrides]]})
    except RobotError as exc:  # before the sweep (the target itself cannot be taken) or a safety stop in it
        print(f"error: robot_error: {exc.describe()}", file=sys.stderr)
        return robot_error_code(exc.reason)
    except KeyboardInterrupt:
        print(f"\ninterrupted; what was written is kept. Resume with the same command: "
              f"vgmvs collect {args.config} --out {args.out}", file=sys.stderr)
        return INTERRUPTED
    except (ConfigError, OSError):  # bad input, a file that is not there: exit 2 (cli.main)
        raise
    except Exception as exc:  # a component's (camera's, scene's) exception: the dataset's meta records it too
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return FAULT
    per_pair = summary.wall_ms_per_pair
    limit = cfg.capture.max_frames
    at_limit = limit is not None and summary.n_frames >= limit
    doc = {"path": str(summary.path), "status": summary.status, "n_frames": summary.n_frames,
           "n_new": summary.n_new, "n_planned": summary.n_planned, "wall_s": round(summary.wall_s, 3),
           "wall_s_replay": round(summary.wall_s_replay, 3), "sim_s": round(summary.sim_s, 3),
           "wall_ms_per_pair": None if per_pair is None else round(per_pair, 3)}
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(f"{summary.status}: {summary.n_frames}/{summary.n_planned} frames in {summary.path} "
              f"({summary.n_new} new, {summary.wall_s:.1f} s wall"
              + (f", {per_pair:.2f} ms/pair" if per_pair is not None else "") + ")")
        if not summary.complete and at_limit:
            print(f"stopped at capture.max_frames={limit}; rerun with a larger value (or without it) to continue")
        elif not summary.complete and not summary.status.startswith(("robot_error", "tracking_error")):
            print(f"resume with: vgmvs collect {args.config} --out {args.out}")
    if summary.status.startswith(("robot_error", "tracking_error")):
        print(f"error: {summary.status}", file=sys.stderr)
    return collect_exit_code(summary.status, at_limit)
