"""``vgmvs teach CONFIG --out DIR``: take the arm's pose and image at the target as a taught target (docs/safety.md).

The arm is brought to the target by hand (hand guiding or jogging with the vendor's tools); on Enter (or at once
with ``--now``) the TCP pose from the robot's forward kinematics and one camera frame are written to DIR
(``taught.yaml`` + ``reference.png``, vgmvs/taught.py). ``--collect`` then records the conical spiral around it
into ``DIR/dataset`` with the same robot, as ``vgmvs collect`` does. A run then uses
``scene: {type: taught, path: DIR}``.

CONFIG is a run or collect config: its ``robot`` and, optionally, ``scene`` sections (the scene builds a simulated
world and gives ``--goto-target`` its pose; hardware needs none), ``safety`` (the collection runs behind it) and,
for ``--collect``, ``spiral`` and ``capture``; other sections are ignored.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError


def register(subparsers) -> None:
    from vgmvs.exit_codes import TEACH_EPILOG

    p = subparsers.add_parser(
        "teach", help="save the arm's current TCP pose and camera image as a taught target (then the spiral)",
        description="Move the arm to the target (hand guiding or jogging), press Enter (or pass --now): the TCP "
                    "pose and one image are saved to DIR as a taught target; --collect also records the spiral "
                    "around it into DIR/dataset. Run against it with scene: {type: taught, path: DIR}.",
        epilog=TEACH_EPILOG)
    p.add_argument("config", help="run or collect config whose robot (and scene) sections to use, or a bundled "
                   "config's name")
    p.add_argument("--out", required=True, help="folder for taught.yaml, reference.png and dataset/")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set robot.camera.width=640 (repeatable)")
    p.add_argument("--now", action="store_true", help="take the current pose at once instead of waiting for Enter")
    p.add_argument("--goto-target", action="store_true",
                   help="first move the arm to the config scene's target pose (simulation, or re-teaching a known "
                        "pose; checked against the safety limits)")
    p.add_argument("--collect", action="store_true", help="then record the spiral into DIR/dataset (spiral and "
                   "capture sections of CONFIG, `vgmvs collect`'s defaults otherwise)")
    p.add_argument("--force", action="store_true", help="overwrite a taught target already in DIR")
    p.set_defaults(func=cmd_teach)


class TeachConfig(BaseModel):
    """The sections teach reads; a run config's other sections (estimator, loop, ...) are ignored."""

    model_config = ConfigDict(extra="ignore")
    scene: Any = None  # optional on hardware (the world is real); needed for --goto-target
    robot: Any
    safety: dict[str, Any] = {}
    spiral: dict[str, Any] = {}
    capture: dict[str, Any] = {}


def _parse(data: dict[str, Any], source: str):
    from vgmvs.collect import parse_collect_config
    from vgmvs.config import ConfigError, format_validation_error
    from vgmvs.safety import SafetyConfig

    try:
        teach = TeachConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(source, "", err)) from None
    try:
        safety = SafetyConfig.model_validate(teach.safety)
    except ValidationError as err:
        raise ConfigError(format_validation_error(source, "safety", err)) from None
    scene = teach.scene if teach.scene is not None else {"type": "taught", "path": "<taught here>"}
    collect = parse_collect_config({"scene": scene, "robot": teach.robot, "spiral": teach.spiral,
                                    "capture": teach.capture, "safety": {} if safety.dry_run else teach.safety},
                                   source)
    return collect, safety, teach.scene is not None


def cmd_teach(args: argparse.Namespace) -> int:
    from pathlib import Path

    from vgmvs.config import COMPONENT_SECTIONS, ConfigError, apply_overrides, load_yaml
    from vgmvs.exit_codes import FAULT, INTERRUPTED, collect_exit_code, robot_error_code
    from vgmvs.resources import find_config, resolve_config_paths
    from vgmvs.runner import build_world
    from vgmvs.safety import SafeRobot
    from vgmvs.taught import DATASET_DIR, TAUGHT_FILE, save_taught
    from vgmvs.types import RobotError

    path = find_config(args.config)
    data = resolve_config_paths(apply_overrides(load_yaml(path), args.overrides), path.parent, COMPONENT_SECTIONS)
    cfg, safety, has_scene = _parse(data, str(path))
    out = Path(args.out)
    if (out / TAUGHT_FILE).exists() and not args.force:
        raise ConfigError(f"{out / TAUGHT_FILE}: a taught target is already there; pass --force to replace it, "
                          "or choose another --out")
    if args.collect and safety.dry_run:
        raise ConfigError(f"{path}: safety.dry_run: --collect must move the arm; unset dry_run to record the spiral")
    if args.goto_target and not has_scene:
        raise ConfigError(f"{path}: scene: --goto-target needs a scene section whose target to go to")
    if not args.now and not sys.stdin.isatty():
        raise ConfigError("no terminal to wait for Enter on; pass --now to take the current pose")
    robot, scene = build_world(cfg.robot, cfg.scene if has_scene else None, str(path))
    try:
        if args.goto_target:
            T_target = scene.target_ee_pose()
            SafeRobot(robot, safety, T_target).reset(T_target)
        if not args.now:
            print("move the arm to the target (hand guiding or jogging), then press Enter here", flush=True)
            input()
        frame = robot.capture()
        T_w_e = frame.T_w_e if frame.T_w_e is not None else robot.ee_pose()  # the pose at exposure when known
        try:
            look_at = None if scene is None else scene.look_at_point()
        except NotImplementedError:
            look_at = None
        saved = save_taught(out, frame, T_w_e, robot.T_e_c, look_at_w=look_at, T_w_c_true=robot.true_T_w_c(),
                            extra={"robot": cfg.robot.type, "taught_in_scene": cfg.scene.type if has_scene else None,
                                   "command": ["vgmvs", "teach", args.config, "--out", str(out),
                                               *[f"--set={o}" for o in args.overrides]]})
        p = T_w_e[:3, 3]
        print(f"taught: TCP at [{p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}] m, image {frame.hw[1]}x{frame.hw[0]}, "
              f"wrote {saved} and {out / 'reference.png'}")
        if not args.collect:
            return 0
        from vgmvs.collect import collect_on
        from vgmvs.taught import TaughtScene, TaughtSceneConfig

        taught_scene = TaughtScene(TaughtSceneConfig(path=str(out)))  # the world is already built: no world here
        taught_scene.build(robot)
        # behind the safety section's limits, those it leaves unset fitted to the spiral (vgmvs/collect_safety.py)
        summary = collect_on(cfg, robot, taught_scene, out / DATASET_DIR, extra_meta={"taught": str(out / TAUGHT_FILE)})
        print(f"{summary.status}: {summary.n_frames}/{summary.n_planned} frames in {summary.path}")
        if summary.status.startswith(("robot_error", "tracking_error")):
            print(f"error: {summary.status}", file=sys.stderr)
        limit = cfg.capture.max_frames
        return collect_exit_code(summary.status, limit is not None and summary.n_frames >= limit)
    except KeyboardInterrupt:
        robot.stop()
        print("\ninterrupted: the robot was stopped", file=sys.stderr)
        return INTERRUPTED
    except RobotError as exc:
        robot.stop()
        print(f"error: robot_error: {exc.describe()}", file=sys.stderr)
        return robot_error_code(exc.reason)
    except (ConfigError, OSError):  # bad input: exit 2 (cli.main)
        raise
    except Exception as exc:  # a component's exception (camera, scene): the arm is stopped, no traceback
        robot.stop()
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return FAULT
    finally:
        robot.close()
