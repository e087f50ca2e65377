"""Median wall time of one control tick (capture = render, then command + advance(1/rate)) in a scene.

    python -m vgmvs_pybullet.bench_tick --scene cable_insertion --sizes 240x320 480x640 --renderers tiny egl
    vgmvs sim bench ...   (the same, through the plugin's CLI hook)

The arm moves toward a goal 5 cm away during the measured ticks (so IK and tracking work), and the
median over ``--ticks`` ticks is reported per (renderer, size), after one warm-up tick.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import sys
import time

import numpy as np


def bench(scene: str, sizes: list[tuple[int, int]], renderers: list[str], ticks: int = 30, rate_hz: float = 30.0,
          supersample: int = 1) -> list[dict]:
    import warnings

    from vgmvs import se3
    from vgmvs_pybullet.config import CameraConfig, PandaConfig, PybulletSceneConfig, ThorConfig
    from vgmvs_pybullet.panda import PandaRobot
    from vgmvs_pybullet.scene import PybulletScene
    from vgmvs_pybullet.thor import ThorRobot

    rows = []
    for renderer in renderers:
        for h, w in sizes:
            sc = PybulletScene(PybulletSceneConfig(name=scene))
            cam = CameraConfig(height=h, width=w, renderer=renderer, supersample=supersample)
            thor = sc.spec.robot == "pybullet_thor"
            robot = ThorRobot(ThorConfig(camera=cam)) if thor else PandaRobot(PandaConfig(camera=cam))
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                sc.build(robot)
            T0 = sc.target_ee_pose()
            robot.reset(T0 @ se3.make(t=[0.0, 0.0, -0.05]))
            dt = 1.0 / rate_hz
            times, render_ms = [], []
            for k in range(ticks + 1):
                t0 = time.perf_counter()
                robot.capture()
                t1 = time.perf_counter()
                robot.command(T0)
                robot.advance(dt)
                if k > 0:
                    times.append((time.perf_counter() - t0) * 1000.0)
                    render_ms.append((t1 - t0) * 1000.0)
            rows.append({"scene": scene, "renderer": robot.camera.renderer, "requested": renderer, "hw": f"{h}x{w}",
                         "supersample": supersample, "median_tick_ms": float(np.median(times)),
                         "median_render_ms": float(np.median(render_ms)), "ticks": ticks,
                         "warnings": [str(c.message) for c in caught]})
            robot.close()
    return rows


def _size(text: str) -> tuple[int, int]:
    h, w = text.lower().split("x")
    return int(h), int(w)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", default="cable_insertion", help="bundled scene name")
    parser.add_argument("--sizes", nargs="+", type=_size, default=[(240, 320), (480, 640)], help="HxW list")
    parser.add_argument("--renderers", nargs="+", default=["tiny", "egl"], choices=["tiny", "egl"])
    parser.add_argument("--ticks", type=int, default=30)
    parser.add_argument("--supersample", type=int, default=1)
    parser.add_argument("--json", action="store_true", help="print JSON rows instead of a table")


@contextlib.contextmanager
def c_stdout_to_stderr():
    """Send what C code prints on stdout to stderr for the duration, so that the output of ``--json`` parses."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C stdio buffers a redirected stdout: flush it while it points at stderr
        os.dup2(saved, 1)
        os.close(saved)


def run(args: argparse.Namespace) -> int:
    # the EGL plugin prints from C at load, first render and disconnect: off stdout for the whole bench
    with c_stdout_to_stderr() if args.json else contextlib.nullcontext():
        rows = bench(args.scene, args.sizes, args.renderers, args.ticks, supersample=args.supersample)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{'scene':<16} {'renderer':<8} {'HxW':<9} {'tick ms (median)':>16} {'render ms':>10}")
    for r in rows:
        print(f"{r['scene']:<16} {r['renderer']:<8} {r['hw']:<9} {r['median_tick_ms']:>16.1f} "
              f"{r['median_render_ms']:>10.1f}")
    return 0


def register(subparsers) -> None:
    sim = subparsers.add_parser("sim", help="PyBullet simulation tools")
    sub = sim.add_subparsers(dest="sim_command", required=True)
    b = sub.add_parser("bench", help="median wall time of one control tick (render + step)")
    add_arguments(b)
    b.set_defaults(func=run)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vgmvs_pybullet.bench_tick", description=__doc__.split("\n")[0],
                                     allow_abbrev=False)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
