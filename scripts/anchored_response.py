"""How does the anchored reading respond near a reference? (a diagnostic for the scene-map issue)

For each scene (a task's own, or the held-out ones ``scripts/heldout_bench.py`` wrote), on the arm: capture the
reference R at the scene's target, then the current image C at 12 small moves of the TCP around it (+-2 mm along
each TCP axis, +-1 deg about each) and 4 orbits (the camera turned +-1 deg about its x and y axes around a pivot
on its optical axis at the reference's median depth: the motion that keeps the image centre in place, which a
planar-looking scene shows least), and ask the anchored estimator with a metric adapter for the increment a
PBVS step would take. Per scene it prints:

- ``read R``: how far the model reads R from the anchor, against the truth (mm, deg, in the TCP frame);
- ``gain t`` / ``gain R``: the predicted increment's component along the true one over the true one, median of
  the six translation / six rotation moves (1: the whole way back; 0: nothing; negative: away), and their
  spread (min..max);
- ``gain O``: the same for the orbits, on the 6-vector (mm, deg) of the increment, median (min..max);
- ``|err|``: the median error of the predicted increment, mm / deg.

A loop converges near R where both gains are near 1 (the paper's stopping rule stops early where they are small,
``docs/stand_in.md``).

    python scripts/anchored_response.py SCENE.yaml [SCENE.yaml ...] --task ram_insertion [--adapter finetune|sim3]
        [--adapter-path FILE] [--set KEY=VALUE ...] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from vgmvs import se3

MOVE_MM, TURN_DEG = 2.0, 1.0


def _moves() -> list[tuple[str, np.ndarray]]:
    out = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            t = np.zeros(3)
            t[axis] = sign * MOVE_MM / 1000.0
            out.append(("t", se3.make(t=t)))
            w = np.zeros(3)
            w[axis] = sign * math.radians(TURN_DEG)
            out.append(("R", se3.make(se3.rotvec_to_matrix(w))))
    return out


def _orbits(pivot_m: float) -> list[tuple[str, np.ndarray]]:
    """Camera-frame moves: a 1 deg turn about the camera's x or y axis around the point (0, 0, pivot_m)."""
    out = []
    p = np.array([0.0, 0.0, pivot_m])
    for axis in range(2):
        for sign in (1.0, -1.0):
            w = np.zeros(3)
            w[axis] = sign * math.radians(TURN_DEG)
            R = se3.rotvec_to_matrix(w)
            out.append(("O", se3.make(R, p - R @ p)))
    return out


def _twist(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return T[:3, 3], se3.matrix_to_rotvec(T[:3, :3])


def probe(run_config: str, scene_path: str | None, adapter: str, adapter_path: str | None,
          extra: list[str] = ()) -> dict:
    from vgmvs.config import load_run_config
    from vgmvs.runner import build_components

    overrides = ["estimator.anchored=true", f"adapter.type={adapter}"]
    if scene_path is not None:
        overrides += [f"scene.path={scene_path}", "scene.name=null"]
    if adapter_path is not None:
        overrides.append(f"adapter.path={adapter_path}")
    cfg = load_run_config(run_config, [*overrides, *extra])
    parts = build_components(cfg)
    try:
        T_e_c = parts.adapter.T_e_c if parts.adapter.T_e_c is not None else parts.robot.T_e_c
        T_w_e0 = parts.scene.target_ee_pose()
        parts.robot.reset(T_w_e0)
        reference = parts.robot.capture()
        parts.estimator.set_reference(reference)
        anchor_T_w_e = np.asarray(parts.estimator.anchor.meta["T_w_e"], dtype=np.float64)
        ref_reading = parts.adapter.apply(parts.estimator.reference_reading).T_c_c0
        read_ee = T_e_c @ ref_reading @ se3.inv(T_e_c)
        true_ee = se3.inv(T_w_e0) @ anchor_T_w_e  # the anchor's TCP in R's TCP frame
        depth = reference.depth  # the pivot: the scene's median depth (0.12 m, the tasks' standoff, without one)
        pivot_m = float(np.median(depth[np.isfinite(depth)])) if depth is not None else 0.12
        gains: dict[str, list[float]] = {"t": [], "R": [], "O": []}
        errs: dict[str, list[float]] = {"t": [], "R": []}
        tcp_moves = _moves()
        orbit_moves = [(kind, T_e_c @ M @ se3.inv(T_e_c)) for kind, M in _orbits(pivot_m)]
        for kind, D in tcp_moves + orbit_moves:
            T_w_e = T_w_e0 @ D
            parts.robot.reset(T_w_e)
            est = parts.adapter.apply(parts.estimator.estimate(parts.robot.capture()))
            pred = T_e_c @ est.T_c_c0 @ se3.inv(T_e_c)
            true = se3.inv(T_w_e) @ T_w_e0
            (pt, pw), (tt, tw) = _twist(pred), _twist(true)
            if kind == "O":  # a 6-vector in mm and deg, so a degree weighs about as much as a millimetre
                p, t = np.r_[pt * 1000.0, np.degrees(pw)], np.r_[tt * 1000.0, np.degrees(tw)]
                gains["O"].append(float(p @ t / (t @ t)))
                continue
            p, t = (pt, tt) if kind == "t" else (pw, tw)
            gains[kind].append(float(p @ t / (t @ t)))
            errs[kind].append(float(np.linalg.norm(pt - tt) * 1000.0) if kind == "t"
                              else math.degrees(float(np.linalg.norm(pw - tw))))
    finally:
        parts.close()
    return {
        "scene": scene_path or cfg.scene.name,
        "R_from_anchor_true": [float(np.linalg.norm(true_ee[:3, 3]) * 1000.0), math.degrees(se3.angle(true_ee))],
        "R_from_anchor_read": [float(np.linalg.norm(read_ee[:3, 3]) * 1000.0), math.degrees(se3.angle(read_ee))],
        "R_reading_error": [float(np.linalg.norm(read_ee[:3, 3] - true_ee[:3, 3]) * 1000.0),
                            math.degrees(se3.angle_between(read_ee, true_ee))],
        "gain_t": gains["t"], "gain_R": gains["R"], "gain_O": gains["O"], "orbit_pivot_m": pivot_m,
        "err_t_mm_median": float(np.median(errs["t"])), "err_R_deg_median": float(np.median(errs["R"])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", nargs="*", help="scene YAMLs (none: the task's own scene)")
    ap.add_argument("--task", required=True, help="the task whose run config, model and anchor are used")
    ap.add_argument("--adapter", default="finetune", choices=["finetune", "sim3"])
    ap.add_argument("--adapter-path", default=None, help="default: the task's shipped artifact")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a field of the task's run config, e.g. estimator.checkpoint=M")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    from vgmvs.resources import folder

    run_config = str(folder("configs") / f"{args.task}.yaml")
    if args.adapter == "sim3" and args.adapter_path is None:
        args.adapter_path = f"artifacts/{args.task}/standin/sim3.json"
    rows = []
    print(f"{'scene':<28} {'R from A (true)':>17} {'read R err':>15} {'gain t':>22} {'gain R':>22} {'gain O':>22} "
          f"{'|err|':>14}")
    for scene in args.scenes or [None]:
        r = probe(run_config, scene, args.adapter, args.adapter_path, args.set)
        rows.append(r)
        gt, gR, gO = np.array(r["gain_t"]), np.array(r["gain_R"]), np.array(r["gain_O"])
        name = str(r["scene"]).rsplit("/", 1)[-1].removesuffix(".yaml")
        print(f"{name:<28} {r['R_from_anchor_true'][0]:7.1f} mm {r['R_from_anchor_true'][1]:5.1f}° "
              f"{r['R_reading_error'][0]:6.1f} mm {r['R_reading_error'][1]:4.1f}° "
              f"{np.median(gt):5.2f} ({gt.min():5.2f}..{gt.max():5.2f}) "
              f"{np.median(gR):5.2f} ({gR.min():5.2f}..{gR.max():5.2f}) "
              f"{np.median(gO):5.2f} ({gO.min():5.2f}..{gO.max():5.2f}) "
              f"{r['err_t_mm_median']:5.2f} mm {r['err_R_deg_median']:4.2f}°", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
