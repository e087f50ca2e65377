"""``vgmvs robot check CONFIG``: connect to the config's robot and camera, read the TCP pose, grab frames, and
report the camera's measured frame rate and the capture-to-command latency (docs/real_robot.md).

It grabs frames back to back for the camera's rate, then runs ticks at the loop's rate that capture a frame and
command the pose measured with it, so the arm holds still (``--no-command`` skips even that).
Times are on the robot's clock: wall seconds on hardware, simulated seconds in a simulator (there the latency is
only the simulated exposure, and a burst of frames takes no time; the wall time of a tick is reported beside it).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np


def register(subparsers) -> None:
    p = subparsers.add_parser("robot", help="real-robot tools: `vgmvs robot check CONFIG`")
    sub = p.add_subparsers(dest="robot_command", required=True)
    c = sub.add_parser("check", help="connect, read the pose, grab frames: camera rate and capture-to-command latency",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("config", help="a run (or collect) config whose robot section to check, or a bundled config name")
    c.add_argument("--frames", type=int, default=90, help="frames to grab (default 90)")
    c.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="tick rate of the check (default: the config's loop.rate_hz, else 30)")
    c.add_argument("--no-command", action="store_true", help="grab frames only; send no command at all")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set robot.camera.fps=90 (repeatable)")
    c.add_argument("--json", action="store_true", help="print the report as JSON")
    c.set_defaults(func=cmd_robot_check)


def _stats_ms(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values) * 1000.0
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def check_robot(robot: Any, frames: int, rate_hz: float, command: bool = True) -> dict[str, Any]:
    """Grab ``frames`` frames back to back (the camera's rate, from their timestamps), then run ``frames`` ticks
    at ``rate_hz`` that capture and command the measured pose (unless ``command`` is False).

    Latencies are on the robot's clock, per tick: exposure -> frame in hand, exposure -> command sent.
    """
    if frames < 2:
        raise ValueError("--frames must be at least 2 to measure a rate")
    T_w_e = robot.ee_pose()
    stamps = [robot.capture().timestamp for _ in range(frames)]  # a simulator's clock stands still here
    arrival, to_command, wall = [], [], []
    frame = None
    for _ in range(frames):
        w0 = time.perf_counter()
        frame = robot.capture()
        t_in_hand = robot.time()
        if command:
            robot.command(frame.T_w_e if frame.T_w_e is not None else robot.ee_pose())
            to_command.append(robot.time() - frame.timestamp)
        arrival.append(t_in_hand - frame.timestamp)
        wall.append(time.perf_counter() - w0)
        robot.advance(1.0 / rate_hz)
    span = stamps[-1] - stamps[0]
    from vgmvs.se3 import to_pos_quat_xyzw

    p, q = to_pos_quat_xyzw(T_w_e)
    camera = getattr(robot, "camera", None)
    return {
        "robot": type(robot).__name__,
        "tcp_position_m": [float(v) for v in p],
        "tcp_quat_xyzw": [float(v) for v in q],
        "image_hw": list(frame.hw),
        "K": np.asarray(frame.K).tolist(),
        "dist": None if frame.dist is None else np.asarray(frame.dist).tolist(),
        "depth": frame.depth is not None,
        "camera": dict(getattr(camera, "info", {}) or {}),
        "frames": frames,
        "camera_rate_hz": (frames - 1) / span if span > 0 else None,
        "repeated_timestamps": int(np.sum(np.diff(stamps) <= 0)),  # the same frame twice (or a simulator's clock)
        "exposure_to_frame_ms": _stats_ms(arrival),
        "exposure_to_command_ms": _stats_ms(to_command),
        "tick_wall_ms": _stats_ms(wall),
    }


def _print(report: dict[str, Any]) -> None:
    def ms(s: dict | None) -> str:
        return "n/a" if s is None else f"median {s['median']:.1f} ms, p95 {s['p95']:.1f} ms, max {s['max']:.1f} ms"

    p = report["tcp_position_m"]
    print(f"robot: {report['robot']}; TCP at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m, quat_xyzw "
          f"({', '.join(f'{v:.4f}' for v in report['tcp_quat_xyzw'])})")
    cam = report["camera"]
    if cam:
        print("camera: " + ", ".join(f"{k} {v}" for k, v in cam.items() if v not in (None, {}, "")))
        if str(cam.get("usb") or "").startswith("2"):
            print("warning: the camera is on USB 2; use a USB 3 port and cable (docs/real_robot.md)")
    K = np.asarray(report["K"])
    print(f"image {report['image_hw'][0]}x{report['image_hw'][1]}, fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f} "
          f"cy {K[1, 2]:.2f}, distortion {report['dist']}, depth {'yes' if report['depth'] else 'no'}")
    rate = report["camera_rate_hz"]
    print(f"camera rate: {'n/a (the clock did not move)' if rate is None else f'{rate:.2f} Hz'} over "
          f"{report['frames']} frames grabbed back to back"
          + (f" ({report['repeated_timestamps']} repeated)" if report["repeated_timestamps"] else ""))
    print(f"exposure to frame in hand: {ms(report['exposure_to_frame_ms'])}")
    print(f"capture to command (exposure to command sent): {ms(report['exposure_to_command_ms'])}")
    print(f"tick wall time (capture + command): {ms(report['tick_wall_ms'])}")


def cmd_robot_check(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from vgmvs import config as c
    from vgmvs.plugins import default_registry
    from vgmvs.resources import find_config, resolve_config_paths
    from vgmvs.types import RobotError

    if args.frames < 2:
        raise c.ConfigError(f"--frames {args.frames}: needs at least 2 frames to measure a rate")
    path = find_config(args.config)
    data = resolve_config_paths(c.apply_overrides(c.load_yaml(path), args.overrides), path.parent, ("robot",))
    if not isinstance(data.get("robot"), dict):
        raise c.ConfigError(f"{path}: robot: missing; the check needs a robot section ({{type: ..., ...}})")
    try:
        section = c.ComponentSection.model_validate(data["robot"])
    except ValidationError as err:
        raise c.ConfigError(c.format_validation_error(str(path), "robot", err)) from None
    rate = args.rate or float((data.get("loop") or {}).get("rate_hz", 30.0))
    if rate <= 0:
        raise c.ConfigError(f"--rate {rate}: must be positive")
    resolved = c.resolve_component("robot", section, default_registry(), str(path))
    try:
        robot = resolved.entry.cls(resolved.config)
    except RobotError as exc:
        print(f"error: {path}: robot: cannot connect: {exc.describe()}", file=sys.stderr)
        return 1
    try:
        report = check_robot(robot, args.frames, rate, command=not args.no_command)
    except RobotError as exc:
        print(f"error: robot check: {exc.describe()}", file=sys.stderr)
        return 1
    finally:
        robot.close()
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print(report)
    return 0
