"""``vgmvs calibrate hand-eye CONFIG``: find the wrist camera's mount T_e_c with a ChArUco board
(docs/hand_eye.md); ``vgmvs calibrate board CONFIG --out DIR``: the board's image (to print) and mesh.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vgmvs.calibration.config import METHODS
from vgmvs.exit_codes import BAD_INPUT, DONE, FAULT, INTERRUPTED


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="calibrations: hand-eye (camera mount) with a ChArUco board",
                              description="Calibrate the robot's wrist camera (docs/hand_eye.md).")
    sub = p.add_subparsers(dest="calibration", required=True)

    h = sub.add_parser("hand-eye", help="solve the camera mount T_e_c from planned views of a ChArUco board",
                       description="Plan poses around a ChArUco board, detect it in each image, solve AX = XB "
                                   "(cv2.calibrateHandEye), refine on the reprojection error, and write T_e_c "
                                   "with per-pose residuals as YAML (docs/hand_eye.md).",
                       epilog=f"exit codes: {DONE} the mount written, {FAULT} a safety stop or robot error (at the "
                              f"start pose, or a stop; poses that fail are skipped), {BAD_INPUT} bad config or "
                              f"arguments, {INTERRUPTED} interrupted (Ctrl-C)")
    h.add_argument("config", help="hand-eye config (YAML), e.g. configs/calibrate/hand_eye_panda.yaml, or a bundled "
                   "config's name (calibrate/hand_eye_panda)")
    h.add_argument("--poses", type=int, default=None, metavar="N",
                   help="poses to use (plan.poses; default: the config's, 20 unless it says otherwise)")
    h.add_argument("--method", choices=METHODS, default=None,
                   help="cv2.calibrateHandEye method (method; default: the config's, tsai unless it says otherwise)")
    h.add_argument("--no-refine", action="store_true", help="keep the method's answer (no reprojection refinement)")
    h.add_argument("--out", default="runs/hand_eye/hand_eye.yaml", metavar="FILE",
                   help="result YAML (default: runs/hand_eye/hand_eye.yaml)")
    h.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set plan.tilt_deg=[10,30] (repeatable)")
    h.add_argument("--json", action="store_true", help="print the report as JSON")
    h.set_defaults(func=cmd_hand_eye)

    b = sub.add_parser("board", help="write the config's ChArUco board as a PNG (to print) and an OBJ mesh",
                       description="Write NAME.png (the board with its margin, --px-per-mm pixels per mm: print "
                                   "it so that a square measures board.square_mm) and NAME.obj (a thin box whose "
                                   "top face carries NAME.png, for a simulated scene).")
    b.add_argument("config", help="hand-eye config (YAML) or a bundled config's name; only its board is read")
    b.add_argument("--out", required=True, metavar="DIR", help="folder for NAME.png and NAME.obj")
    b.add_argument("--name", default="charuco_board", help="file stem (default charuco_board)")
    b.add_argument("--px-per-mm", type=float, default=8.0, help="image resolution (default 8)")
    b.set_defaults(func=cmd_board)


def _load(config: str, overrides: list[str]):
    from vgmvs.calibration.config import parse_hand_eye_config
    from vgmvs.config import COMPONENT_SECTIONS, apply_overrides, load_yaml
    from vgmvs.resources import find_config, resolve_config_paths

    path = find_config(config)
    data = resolve_config_paths(apply_overrides(load_yaml(path), overrides), path.parent, COMPONENT_SECTIONS)
    return parse_hand_eye_config(data, str(path)), path


def cmd_hand_eye(args: argparse.Namespace) -> int:
    from vgmvs.calibration.procedure import calibrate, format_report, report, write_hand_eye
    from vgmvs.runner import build_world
    from vgmvs.types import RobotError

    overrides = list(args.overrides)
    if args.poses is not None:
        overrides.append(f"plan.poses={args.poses}")
    if args.method is not None:
        overrides.append(f"method={args.method}")
    if args.no_refine:
        overrides.append("refine=false")
    cfg, path = _load(args.config, overrides)
    robot, scene = build_world(cfg.robot, cfg.scene, str(path))
    try:
        log = (lambda m: print(m, file=sys.stderr)) if args.json else print
        cal = calibrate(cfg, robot, scene, source=str(path), log=log)
    except RobotError as exc:  # at the start pose, or a safety stop (poses that fail are skipped, not raised)
        print(f"error: {exc.describe() if exc.reason == 'safety' else 'robot_error: ' + exc.describe()}",
              file=sys.stderr)
        return FAULT  # the run's code for a safety stop or a robot error (vgmvs/exit_codes.py)
    finally:
        robot.close()
    doc = report(cal)
    command = ["vgmvs", "calibrate", "hand-eye", args.config, "--out", args.out,
               *[f"--set={o}" for o in overrides]]
    out = write_hand_eye(doc, args.out, command)
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(format_report(doc))
        print(f"wrote {out}; use it as a robot's mount: {out}, the fine-tune's train.T_e_c_init: {out} or "
              f"vgmvs adapt's T_e_c: {out}")
    return DONE


def cmd_board(args: argparse.Namespace) -> int:
    import cv2

    from vgmvs.calibration.charuco import board_image, board_mesh_obj

    cfg, _ = _load(args.config, [])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    image = board_image(cfg.board, args.px_per_mm)
    cv2.imwrite(str(out / f"{args.name}.png"), image)
    (out / f"{args.name}.obj").write_text(board_mesh_obj(cfg.board))
    b = cfg.board
    print(f"wrote {out / (args.name + '.png')} ({image.shape[1]}x{image.shape[0]} px; print it at "
          f"{args.px_per_mm * 25.4:.0f} dpi so a square is {b.square_mm} mm) and {out / (args.name + '.obj')}")
    return 0
