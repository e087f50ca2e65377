"""The real-robot sequence of docs/real_robot.md, rehearsed on a simulated cell before connecting hardware.

    python scripts/rehearsal.py --out runs/rehearsal              # the six steps, each reading the last one's files
    python scripts/rehearsal.py --out runs/r2 --latency-ms 30 --set loop.command_from=capture --seed 3

The cell (scripts/rehearsal_cell.py): the ``franka`` plugin drives a PyBullet Thor arm in the RAM-insertion scene
through a stand-in of ``franky.Robot``; the ``realsense`` plugin reads the wrist camera's renders through
librealsense's software device (480x640 at 30 Hz, global-time stamps, delivered ``--latency-ms`` after exposure).
The simulated camera sits off the nominal mount (2.9 mm / 0.7 deg), as a bracket would. The steps:

1. ``vgmvs robot check`` (the arm stands above a ChArUco board laid on the table);
2. ``vgmvs calibrate hand-eye`` (start: current): writes hand_eye.yaml; the board is then taken away;
3. ``vgmvs teach --now --collect`` (the arm jogged to the slot), mount: hand_eye.yaml: taught/ and its spiral;
4. ``vgmvs adapt`` (Sim(3)) on taught/dataset with the task-scene stand-in: taught/sim3.json;
5. ``vgmvs run --dry-run`` with mount: hand_eye.yaml, scene: taught, adapter: sim3.json;
6. ``vgmvs run``: to a small start near the taught target, then VGM-VS back to it.

Exit status: 0 when every step did (and the run converged), else the failing step's code. Writes OUT/summary.json.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rehearsal_cell import Cell  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STANDIN = ROOT / "models/vggt_omega_small_scenes/model.safetensors"
# the stand-in is not anchored here: the rehearsal reads plain pairs (docs/real_robot.md)
ESTIMATOR = {"type": "vggt_omega", "checkpoint": str(STANDIN), "long_side": 160, "threads": 1}
MOUNT_ERROR_MM, MOUNT_ERROR_DEG = [2.0, -1.0, 1.5], [0.5, -0.3, 0.4]
BOARD_CENTRE_W = (0.55, -0.25, 0.003)  # on the table beside the motherboard, out of the slot views
BOARD = {"squares": [7, 5], "square_mm": 25.0, "marker_mm": 18.0, "dictionary": "DICT_5X5_100", "margin_mm": 8.0}
SPIRAL = {"r_max_mm": 40, "length_mm": 80, "turns": 2, "duration_s": 3.0, "camera_fps": 10, "seed": 0}


def build_cell(latency_s: float = 0.012, fps: int = 30, robot: str = "franka") -> Cell:
    """The Thor of configs/ram_insertion_sim3.yaml at the D405's 480x640 in the RAM scene, its camera off the
    nominal mount by MOUNT_ERROR_*; a ChArUco board on the table beside the motherboard."""
    from vgmvs_pybullet.config import PybulletSceneConfig, ThorConfig
    from vgmvs_pybullet.scene import PybulletScene
    from vgmvs_pybullet.thor import ThorRobot

    arm = ThorRobot(ThorConfig(camera={"height": 480, "width": 640, "depth": False}, physics_hz=500,
                               gripper_opening=0.004, mount_error_mm=MOUNT_ERROR_MM,
                               mount_error_deg=MOUNT_ERROR_DEG))
    scene = PybulletScene(PybulletSceneConfig(name="ram_insertion"))
    scene.build(arm)
    cell = Cell(arm, scene, fps=fps, latency_s=latency_s, robot=robot)
    cell.place_board(np.array(BOARD_CENTRE_W))
    return cell


def board_view_pose(cell: Cell, distance_m: float = 0.36, up_m: float = 0.07) -> np.ndarray:
    """Where a user would jog the arm to see the board: the slot's tool orientation, the camera (nominal mount)
    ``distance_m`` from the board along its axis, shifted so the board lies in the image's upper half (the held
    module and the fingers cover the lower part)."""
    T_w_e = np.eye(4)
    T_w_e[:3, :3] = cell.scene.target_ee_pose()[:3, :3]
    T_w_c = T_w_e @ cell.arm.T_e_c
    cam = np.asarray(BOARD_CENTRE_W) - distance_m * T_w_c[:3, 2] + up_m * T_w_c[:3, 1]
    T_w_e[:3, 3] = cam - T_w_e[:3, :3] @ cell.arm.T_e_c[:3, 3]
    return T_w_e


def _pose(T: np.ndarray) -> dict[str, list[float]]:
    from vgmvs import se3

    p, q = se3.to_pos_quat_xyzw(T)
    return {"position": p.tolist(), "quat_xyzw": q.tolist()}


ROBOTS = ("franka", "ur")


def robot_section(mount: Any, robot: str = "franka") -> dict[str, Any]:
    # the UR's servo stream keeps its setpoints under max_linear_speed / max_angular_speed: the teach's spiral
    # (SPIRAL, about 0.1 m/s) needs more than the defaults (0.05 m/s, 0.25 rad/s)
    vendor = {"franka": {"realtime": False},
              "ur": {"frequency_hz": 500, "max_linear_speed": 0.2, "max_angular_speed": 1.0}}[robot]
    return {"type": robot, "host": "127.0.0.1", **vendor, "mount": mount,
            "camera": {"type": "realsense", "image_hw": [480, 640], "fps": 30, "settle_frames": 0}}


def _write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _off(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    from vgmvs import se3

    d = se3.inv(T_a) @ T_b
    return se3.translation_norm(d) * 1000.0, math.degrees(se3.angle(d))


def rehearse(out: Path, *, poses: int = 8, seed: int = 0, latency_s: float = 0.012,
             run_overrides: list[str] | tuple[str, ...] = (), spiral: dict[str, Any] | None = None,
             robot: str = "franka", log: Callable[[str], None] = print) -> dict[str, Any]:
    """The six steps on one fresh cell; returns what each produced (also OUT/summary.json). Raises SystemExit
    with the step's exit code when a step fails."""
    from vgmvs.calibration.procedure import load_hand_eye
    from vgmvs.cli import main
    from vgmvs.dataset import SceneDataset
    from vgmvs.taught import load_taught

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"robot": robot, "latency_ms": latency_s * 1000.0, "seed": seed,
                               "run_overrides": list(run_overrides)}

    def step(name: str, argv: list[str], quiet: bool = False) -> str:
        t0 = time.perf_counter()
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(argv)
        text = buf.getvalue()
        if not quiet:
            for line in text.splitlines():
                log(f"  {line}")
        summary.setdefault("wall_s", {})[name] = round(time.perf_counter() - t0, 1)
        if code != 0:
            log(f"{name}: exit {code}")
            raise SystemExit(code)
        return text

    cell = build_cell(latency_s, robot=robot)
    arm = cell.arm
    nominal = _pose(arm.T_e_c)
    try:
        with cell.install():
            arm.reset(board_view_pose(cell))  # 1-2. jogged above the board
            check = _write(out / "check.yaml", {"robot": robot_section(nominal, robot)})
            log("$ vgmvs robot check check.yaml --frames 5 --json")
            report = json.loads(step("robot check", ["robot", "check", str(check), "--frames", "5", "--json"],
                                     quiet=True))
            summary["robot_check"] = report
            log(f"  camera_rate_hz {report['camera_rate_hz']:.3f}, exposure_to_frame_ms median "
                f"{report['exposure_to_frame_ms']['median']:.2f}, mode {report['camera']['mode']}")

            hand_eye = out / "hand_eye.yaml"
            cal = _write(out / "hand_eye_config.yaml", {
                "robot": {**robot_section(nominal, robot), "reset_speed": 0.05},
                "board": BOARD,
                "plan": {"poses": poses, "spares": 4, "start": "current", "tilt_deg": [12.0, 30.0], "rings": 3,
                         "roll_deg": 20.0, "image_region": [[0.04, 0.04], [0.96, 0.56]], "settle_s": 0.2},
                "method": "tsai", "min_poses": min(6, poses),
                "safety": {"workspace_min": [0.2, -0.5, 0.02], "workspace_max": [0.8, 0.3, 0.5],
                           "max_distance_m": 0.3, "max_linear_speed": 0.08, "max_angular_speed_deg": 30}})
            log(f"$ vgmvs calibrate hand-eye hand_eye_config.yaml --out {hand_eye.name}")
            step("calibrate hand-eye", ["calibrate", "hand-eye", str(cal), "--out", str(hand_eye)])
            T_e_c_cal = load_hand_eye(str(hand_eye))
            before, after = _off(arm.T_e_c, arm.T_e_c_true), _off(T_e_c_cal, arm.T_e_c_true)
            summary["hand_eye"] = {"nominal_vs_true_mm_deg": before, "calibrated_vs_true_mm_deg": after}
            log(f"  mount vs the simulated camera: nominal {before[0]:.3f} mm / {before[1]:.3f} deg, calibrated "
                f"{after[0]:.3f} mm / {after[1]:.3f} deg")
            cell.remove_board()  # the user takes the board away

            arm.reset(cell.scene.target_ee_pose())  # 3. jogged to the slot
            taught = out / "taught"
            teach = _write(out / "teach.yaml", {"robot": robot_section(str(hand_eye), robot),
                                                "spiral": {**SPIRAL, **(spiral or {})},
                                                "capture": {"control_hz": 100, "progress": False}})
            log("$ vgmvs teach teach.yaml --out taught --now --collect")
            step("teach --collect", ["teach", str(teach), "--out", str(taught), "--now", "--collect", "--force"])
            summary["dataset_frames"] = len(SceneDataset(taught / "dataset"))

            adapt = _write(out / "adapt.yaml", {"estimator": ESTIMATOR,
                                                "adapter": {"type": "sim3", "val_fraction": 0.0}})
            log("$ vgmvs adapt adapt.yaml --dataset taught/dataset --out taught/sim3.json")  # 4.
            step("adapt", ["adapt", str(adapt), "--dataset", str(taught / "dataset"),
                           "--out", str(taught / "sim3.json")])

            run = _write(out / "run.yaml", {
                "robot": robot_section(str(hand_eye), robot), "scene": {"type": "taught", "path": str(taught)},
                "estimator": ESTIMATOR, "adapter": {"type": "sim3", "path": str(taught / "sim3.json")},
                "controller": {"type": "pbvs"}, "loop": {"rate_hz": 30, "timeout_s": 10},
                "trial": {"perturbation": "small", "seed": seed}, "record": {"plot": False}})
            sets = [a for o in run_overrides for a in ("--set", o)]
            T_before = arm.ee_pose()
            log("$ vgmvs run run.yaml --dry-run --set loop.timeout_s=0.3 --out dry")  # 5.
            step("run --dry-run", ["run", str(run), "--dry-run", *sets, "--set", "loop.timeout_s=0.3",
                                   "--out", str(out / "dry")])
            summary["dry_run_moved_mm"] = _off(T_before, arm.ee_pose())[0]

            log(f"$ vgmvs run run.yaml{''.join(' --set ' + o for o in run_overrides)} --out run")  # 6.
            step("run", ["run", str(run), *sets, "--out", str(out / "run")])
            result = json.loads((out / "run" / "result.json").read_text())
            summary["run"] = {k: result.get(k) for k in ("reason", "success", "iterations", "start_e_t_mm",
                                                          "start_e_R_deg", "e_t_mm", "e_R_deg")}
            summary["final_vs_taught_mm_deg"] = _off(load_taught(taught).T_w_e, arm.ee_pose())
    finally:
        arm.close()
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    ap.add_argument("--out", required=True, help="folder for every step's configs and files")
    ap.add_argument("--robot", choices=ROBOTS, default="franka",
                    help="the arm's plugin: franka (a stand-in of franky.Robot) or ur (stand-ins of ur_rtde's "
                         "RTDEControlInterface, RTDEReceiveInterface and DashboardClient); default franka")
    ap.add_argument("--poses", type=int, default=8, help="hand-eye poses (default 8)")
    ap.add_argument("--seed", type=int, default=0, help="the run's trial seed (its start pose; default 0)")
    ap.add_argument("--latency-ms", type=float, default=12.0, help="exposure to delivery of a frame (default 12)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a field of both runs' config, e.g. --set loop.command_from=capture")
    args = ap.parse_args(argv)
    try:
        s = rehearse(Path(args.out), poses=args.poses, seed=args.seed, latency_s=args.latency_ms / 1000.0,
                     run_overrides=args.overrides, robot=args.robot)
    except SystemExit as exc:
        return int(exc.code or 1)
    r, (t_mm, r_deg) = s["run"], s["final_vs_taught_mm_deg"]
    print(f"rehearsal: {r['reason']} after {r['iterations']} iterations, from {r['start_e_t_mm']:.1f} mm; the TCP "
          f"ends {t_mm:.3f} mm / {r_deg:.3f} deg from the taught target; {Path(args.out) / 'summary.json'}")
    return 0 if r["reason"] == "converged" else 3


if __name__ == "__main__":
    sys.exit(main())
