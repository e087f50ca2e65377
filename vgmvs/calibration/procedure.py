"""One hand–eye calibration: start view, planned poses, board detections, AX = XB, report, YAML.

The robot is driven through the ``Robot`` interface only: ``reset`` to each pose (a simulator teleports,
hardware moves there and waits), ``advance(settle_s)``, ``capture``, then ``ee_pose()`` for the TCP pose. From
the start pose on it runs behind the safety layer (``SafeRobot``, the config's ``safety:`` limits around the
start pose): the planner drops poses outside them, and a move or frame that breaks them is recorded and skipped.
"""

from __future__ import annotations

import datetime
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vgmvs import se3
from vgmvs.calibration.charuco import BoardDetector, Detection, board_centre_b
from vgmvs.calibration.config import METHODS, HandEyeConfig
from vgmvs.calibration.plan import Plan, plan_poses
from vgmvs.calibration.solve import (
    Consistency,
    consistency,
    pose_difference,
    refine_reprojection,
    rotation_spread,
    solve_hand_eye,
)
from vgmvs.config import ConfigError
from vgmvs.safety import SafeRobot, SafetyViolation
from vgmvs.types import FrameError, RobotError


@dataclass
class PoseRecord:
    index: int
    T_w_e_goal: np.ndarray
    status: str = "pending"  # "ok", "not_detected: ...", "robot_error: ...", "reprojection: ..."
    T_w_e: np.ndarray | None = None  # TCP pose read after the image (ee_pose)
    detection: Detection | None = None
    K: np.ndarray | None = None  # the image's intrinsics and distortion
    dist: np.ndarray | None = None


@dataclass
class Calibration:
    T_e_c: np.ndarray  # solved mount (refined when the config says so)
    method: str
    refined: bool
    reprojection_px: float | None  # RMS over all corners of the refinement, None without it
    T_e_c_config: np.ndarray  # the robot's current (nominal) mount
    records: list[PoseRecord]
    consistency: Consistency  # per used pose, in the order of ``used``
    plan: Plan
    methods: dict[str, np.ndarray] = field(default_factory=dict)  # every method's AX = XB solution
    T_e_c_true: np.ndarray | None = None  # the simulator's mount, when the robot knows it
    centre_b: np.ndarray = field(default_factory=lambda: np.zeros(3))  # where residuals are measured (board)

    @property
    def used(self) -> list[PoseRecord]:
        return [r for r in self.records if r.status == "ok"]


def _pose_row(T: np.ndarray) -> dict[str, list[float]]:
    return {"position_mm": [round(float(v) * 1000.0, 4) for v in T[:3, 3]],
            "rotvec_deg": [round(float(v), 5) for v in np.degrees(se3.matrix_to_rotvec(T[:3, :3]))]}


def calibrate(cfg: HandEyeConfig, robot, scene=None, *, source: str = "<config>",
              log: Callable[[str], None] = print) -> Calibration:
    """Run the calibration on a built robot (and scene, when ``plan.start`` is "scene")."""
    detector = BoardDetector(cfg.board, cfg.detect.min_corners)
    T_e_c_nominal = robot.T_e_c
    if cfg.plan.start == "scene":
        robot.reset(scene.target_ee_pose())
    robot.advance(cfg.plan.settle_s)
    frame = robot.capture()
    T_w_e0 = robot.ee_pose()
    det, why = detector.detect(frame.rgb, frame.K, getattr(frame, "dist", None))
    if det is None:
        raise ConfigError(f"{source}: board: not detected from the start pose ({why}); put the board in view "
                          "of the start pose and check board.squares, square_mm, marker_mm and dictionary "
                          "against the printed board")
    T_w_b = T_w_e0 @ T_e_c_nominal @ det.T_c_b
    hw = frame.rgb.shape[:2]
    centre_w = T_w_b[:3, :3] @ board_centre_b(cfg.board) + T_w_b[:3, 3]
    T_e_c_true = getattr(robot, "T_e_c_true", None)
    robot = SafeRobot(robot, cfg.safety, T_w_e0)

    def check(T_w_e: np.ndarray) -> str | None:
        try:
            robot.check_goal(T_w_e, what="planned pose")  # the arm rests: the stop() of a refusal is harmless
        except SafetyViolation:
            return "safety"
        return robot.check_start(T_w_e, look_at_w=centre_w)

    plan = plan_poses(T_w_e0, T_e_c_nominal, T_w_b, cfg.board, frame.K, hw, cfg.plan, check=check,
                      distance=None if cfg.plan.distance_mm is None else cfg.plan.distance_mm / 1000.0,
                      spares=cfg.plan.spares)
    log(f"planned {len(plan.poses)} poses, spares included ({plan.candidates} candidates: {plan.not_visible} "
        f"would lose the board, refused {dict(plan.refused) or 'none'})")
    if len(plan.poses) < cfg.min_poses:
        raise ConfigError(f"{source}: plan: only {len(plan.poses)} reachable poses keep the board in view, "
                          f"min_poses is {cfg.min_poses}; move the board closer to the arm, lower plan.tilt_deg "
                          "or plan.roll_deg, or raise plan.per_ring")
    records: list[PoseRecord] = []
    for i, pose in enumerate(plan.poses):
        if sum(r.status == "ok" for r in records) >= cfg.plan.poses:
            break  # the spares are not needed
        rec = PoseRecord(i, pose.T_w_e)
        try:
            if i > 0:  # the arm already rests at the start pose
                robot.reset(pose.T_w_e)
                robot.advance(cfg.plan.settle_s)
                frame = robot.capture()
                det, why = detector.detect(frame.rgb, frame.K, getattr(frame, "dist", None))
            else:
                why = ""
            rec.T_w_e = robot.ee_pose() if i > 0 else T_w_e0
        except SafetyViolation:  # the planner kept every goal inside the limits: this is a real fault (a speed,
            raise  # frames missing several times in a row), and it ends the calibration
        except FrameError as exc:  # the safety layer's missing or stale frame (a few in a row end the run)
            rec.status = f"frame: {exc}"
            records.append(rec)
            log(f"pose {i:2d}: {rec.status}")
            continue
        except RobotError as exc:
            rec.status = f"robot_error: {exc.describe()}"
            records.append(rec)
            log(f"pose {i:2d}: {rec.status}")
            continue
        rec.detection, rec.K, rec.dist = det, frame.K, getattr(frame, "dist", None)
        if det is None:
            rec.status = f"not_detected: {why}"
        elif det.rms_px > cfg.detect.max_reprojection_px:
            rec.status = f"reprojection: {det.rms_px:.2f} px > detect.max_reprojection_px"
        else:
            rec.status = "ok"
        records.append(rec)
        log(f"pose {i:2d}: " + (f"{len(det.ids)} corners, reprojection {det.rms_px:.3f} px" if rec.status == "ok"
                                 else rec.status))
    used = [r for r in records if r.status == "ok"]
    if len(used) < cfg.min_poses:
        raise ConfigError(f"{source}: board: usable in only {len(used)} of {len(records)} poses, min_poses is "
                          f"{cfg.min_poses} (" + "; ".join(sorted({r.status.split(':')[0] for r in records
                                                                  if r.status != 'ok'})) +
                          "); check the board spec, the lighting and plan.tilt_deg")
    T_w_e = [r.T_w_e for r in used]
    T_c_b = [r.detection.T_c_b for r in used]
    methods = {m: solve_hand_eye(T_w_e, T_c_b, m) for m in METHODS}
    T_e_c = methods[cfg.method]
    rms = None
    if cfg.refine:
        T_w_b0 = consistency(T_w_e, T_c_b, T_e_c, board_centre_b(cfg.board)).T_w_b
        T_e_c, _, rms = refine_reprojection(T_w_e, [r.detection.points_b for r in used],
                                            [r.detection.pixels for r in used], [r.K for r in used],
                                            [r.dist for r in used], T_e_c, T_w_b0)
    return Calibration(T_e_c, cfg.method, cfg.refine, rms, T_e_c_nominal, records,
                       consistency(T_w_e, T_c_b, T_e_c, board_centre_b(cfg.board)), plan, methods,
                       T_e_c_true, board_centre_b(cfg.board))


def report(cal: Calibration) -> dict[str, Any]:
    """The calibration as plain data: solved mount, its difference to the config's, per-pose residuals."""
    used = cal.used
    dt, dn, dR = pose_difference(cal.T_e_c_config, cal.T_e_c)
    doc: dict[str, Any] = {
        "T_e_c": [[round(float(v), 9) for v in row] for row in cal.T_e_c],
        "T_e_c_pose": _pose_row(cal.T_e_c),
        # the same pose as a robot section's `mount:` (PoseSpec: metres, XYZW quaternion; the hardware arms)
        "mount": {"position": [round(float(v), 7) for v in cal.T_e_c[:3, 3]],
                  "quat_xyzw": [round(float(v), 9) for v in se3.matrix_to_quat_xyzw(cal.T_e_c[:3, :3])]},
        "method": cal.method,
        "refined": cal.refined,
        "poses": {"planned": len(cal.plan.poses), "visited": len(cal.records), "used": len(used),
                  "candidates": cal.plan.candidates, "not_visible": cal.plan.not_visible,
                  "refused": dict(cal.plan.refused),
                  **{k: round(v, 3) for k, v in rotation_spread([r.T_w_e for r in used]).items()}},
        "residual": {"rms_mm": round(cal.consistency.rms_mm, 4),
                     "max_mm": round(float(cal.consistency.residual_mm.max()), 4),
                     "rms_deg": round(cal.consistency.rms_deg, 4),
                     "max_deg": round(float(cal.consistency.residual_deg.max()), 4),
                     "reprojection_rms_px": round(float(np.sqrt(np.mean([r.detection.rms_px ** 2
                                                                          for r in used]))), 4),
                     "refined_reprojection_rms_px": None if cal.reprojection_px is None
                     else round(cal.reprojection_px, 4)},
        "vs_config": {"dt_mm": [round(float(v), 4) for v in dt], "dt_norm_mm": round(dn, 4), "dR_deg": round(dR, 4)},
    }
    T_w_e = [r.T_w_e for r in used]
    T_c_b = [r.detection.T_c_b for r in used]
    doc["methods"] = {}  # each AX = XB solution's own residual: a method far above the others failed
    for name, T in cal.methods.items():
        c = consistency(T_w_e, T_c_b, T, cal.centre_b)
        _, n, a = pose_difference(cal.T_e_c, T)
        doc["methods"][name] = {"residual_rms_mm": round(c.rms_mm, 4), "residual_rms_deg": round(c.rms_deg, 4),
                                "vs_result_mm": round(n, 4), "vs_result_deg": round(a, 4)}
    best = min(doc["methods"], key=lambda k: doc["methods"][k]["residual_rms_mm"])
    mine = doc["methods"][cal.method]["residual_rms_mm"]
    if mine > max(1.0, 5.0 * doc["methods"][best]["residual_rms_mm"]):
        doc["warning"] = (f"method {cal.method} left an AX=XB residual of {mine:.1f} mm rms, {best} "
                          f"{doc['methods'][best]['residual_rms_mm']:.2f} mm: "
                          + ("the refinement started from it; check that its result agrees with "
                             f"`--method {best}`" if cal.refined else f"use --method {best}"))
    if cal.T_e_c_true is not None:
        doc["vs_true"] = {}
        for name, T in [("config", cal.T_e_c_config), *cal.methods.items(), ("result", cal.T_e_c)]:
            _, n, a = pose_difference(cal.T_e_c_true, T)
            doc["vs_true"][name] = {"dt_norm_mm": round(n, 4), "dR_deg": round(a, 4)}
    rows = []
    k = 0
    for r in cal.records:
        row: dict[str, Any] = {"index": r.index, "status": r.status}
        if r.status == "ok":
            row.update(corners=len(r.detection.ids), reprojection_px=round(r.detection.rms_px, 4),
                       residual_mm=round(float(cal.consistency.residual_mm[k]), 4),
                       residual_deg=round(float(cal.consistency.residual_deg[k]), 4),
                       T_w_e=_pose_row(r.T_w_e), T_c_b=_pose_row(r.detection.T_c_b))
            k += 1
        rows.append(row)
    doc["per_pose"] = rows
    return doc


def format_report(doc: dict[str, Any]) -> str:
    """Human-readable summary of ``report()`` (the CLI prints it)."""
    lines = [f"{'pose':>4} {'status':10} {'corners':>7} {'reproj px':>9} {'resid mm':>8} {'resid deg':>9}"]
    for r in doc["per_pose"]:
        if r["status"] == "ok":
            lines.append(f"{r['index']:4d} {'ok':10} {r['corners']:7d} {r['reprojection_px']:9.3f} "
                         f"{r['residual_mm']:8.3f} {r['residual_deg']:9.4f}")
        else:
            lines.append(f"{r['index']:4d} {r['status']}")
    res, p = doc["residual"], doc["poses"]
    pos, rv = doc["T_e_c_pose"]["position_mm"], doc["T_e_c_pose"]["rotvec_deg"]
    vc = doc["vs_config"]
    lines += [f"poses used {p['used']} of {p['visited']} visited ({p['planned']} planned, spares included); "
              f"smallest relative rotation {p['min_pair_deg']:.1f} deg "
              f"(between consecutive poses {p['min_step_deg']:.1f} deg), axis spread {p['axis_spread']:.2f}",
              f"AX=XB residual: rms {res['rms_mm']:.3f} mm / {res['rms_deg']:.4f} deg, max {res['max_mm']:.3f} mm / "
              f"{res['max_deg']:.4f} deg; reprojection rms {res['reprojection_rms_px']:.3f} px",
              f"T_e_c ({doc['method']}{', refined on the reprojection error' if doc['refined'] else ''}): "
              f"position {pos} mm, rotation vector {rv} deg",
              f"vs the config's mount: {vc['dt_norm_mm']:.3f} mm ({vc['dt_mm']}), {vc['dR_deg']:.4f} deg"]
    lines.append("AX=XB residual rms per method: " + ", ".join(
        f"{k} {v['residual_rms_mm']:.3f} mm / {v['residual_rms_deg']:.4f} deg" for k, v in doc["methods"].items()))
    if "warning" in doc:
        lines.append(f"warning: {doc['warning']}")
    if "vs_true" in doc:
        lines.append("vs the simulator's true mount: " + ", ".join(
            f"{k} {v['dt_norm_mm']:.3f} mm / {v['dR_deg']:.4f} deg" for k, v in doc["vs_true"].items()))
    return "\n".join(lines)


def write_hand_eye(doc: dict[str, Any], path: str | Path, command: list[str] | None = None) -> Path:
    """Write the report as YAML; its ``T_e_c`` is what robot configs and the fine-tune read (load_hand_eye)."""
    import yaml

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    head = ["# hand-eye calibration written by `vgmvs calibrate hand-eye` "
            f"({datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')})"]
    if command:
        head.append("# " + " ".join(command))
    head += ["# T_e_c: the camera in the TCP frame (4x4, metres); `mount:` is the same pose for a robot section.",
             "# A robot's mount takes this file (`mount: THIS_FILE`), so do the fine-tune's hand-eye start",
             "# (`train.T_e_c_init: THIS_FILE`) and `vgmvs adapt` (`T_e_c: THIS_FILE`); docs/hand_eye.md"]
    path.write_text("\n".join(head) + "\n" + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None,
                                                             width=120))
    return path


def load_hand_eye(path: str | Path, source: str | None = None) -> np.ndarray:
    """T_e_c (4, 4) from a file written by ``vgmvs calibrate hand-eye``; ConfigError when it has none."""
    from vgmvs.config import load_yaml

    where = source or str(path)
    if not Path(path).is_file():
        raise ConfigError(f"{where}: hand-eye file {path} not found; make it with: vgmvs calibrate hand-eye CONFIG "
                          f"--out {path}")
    data = load_yaml(path)
    T = data.get("T_e_c")
    try:
        return se3.check_pose(np.asarray(T, dtype=np.float64), "T_e_c")
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: {path}: T_e_c is not a 4x4 pose ({exc}); write it with vgmvs calibrate "
                          "hand-eye") from None
