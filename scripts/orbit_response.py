"""What does a stand-in predict on an orbit about its target? (a diagnostic, issue 24)

The free-camera loops to references a model was not trained on stop 5-9 mm / 2-3 deg from the goal, in states
like an orbit about the look-at point (``models/vggt_omega_small_scenes/MODEL_CARD.md``, History, items 20-21).
For each reference this renders such
orbits (the camera turned by theta about its x or y axis and moved so the look-at point stays where the
reference sees it) and plain sideways moves, asks the model for T_c_c0 with the reference's true scene scale (a
perfect Sim(3), as ``vgmvs pretrain scene-loop`` does), and prints what one PBVS step would do there:

- ``gain``: the predicted motion's component along the true one, over the true one, for the rotation and the
  translation (1: the whole way back; 0: nothing; negative: away);
- ``stops``: the share of the states where the predicted step is below the loop's 0.3 mm / 0.3 deg, so the loop
  would stop there.

A model that stops on a 2 deg orbit with a gain near 0 has a dead zone there; one with a gain of 0.3 would
still converge, slowly.

    python scripts/orbit_response.py configs/ram_insertion.yaml --weights W [--json F]

(``--references DIR``, the held-out reference-set shards of the pair-reading runs, was removed with them.)
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from vgmvs import se3

ORBIT_DEG = (0.5, 1.0, 2.0, 4.0)
SIDEWAYS_MM = (1.0, 3.0, 10.0)
TAU_T_M, TAU_R_RAD = 0.0003, math.radians(0.3)


def _gain(predicted: np.ndarray, true: np.ndarray) -> float:
    """Component of ``predicted`` along ``true``, over |true| (both 3-vectors)."""
    return float(predicted @ true / (true @ true))


def _probes(p: np.ndarray) -> list[tuple[str, float, np.ndarray]]:
    """(kind, size, T_c0_c): orbits about the look-at point ``p`` (reference camera frame) and sideways moves,
    each in both directions."""
    probes = []
    for axis_name, axis in (("orbit x", (1.0, 0.0, 0.0)), ("orbit y", (0.0, 1.0, 0.0))):
        for deg in ORBIT_DEG:
            for sign in (1.0, -1.0):
                R = se3.rotvec_to_matrix(sign * np.asarray(axis) * math.radians(deg))
                probes.append((axis_name, deg, se3.make(R, p - R @ p)))  # x -> R (x - p) + p: p stays put
    for mm in SIDEWAYS_MM:
        for direction in ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0)):
            probes.append(("sideways", mm, se3.make(np.eye(3), np.asarray(direction) * mm * 1e-3)))
    return probes


def response(run_config: str, weights: str, model_hw: tuple[int, int] = (128, 160)) -> dict:
    import torch
    from vgmvs_pretrain.datagen import mean_point_distance, resize_like_estimator
    from vgmvs_pretrain.scene_rig import TaskSceneRig
    from vgmvs_pretrain.scene_train import predict_T_c_c0
    from vgmvs_vggt import load_checkpoint

    torch.set_num_threads(2)
    model = load_checkpoint(weights).eval()
    rig = TaskSceneRig(run_config)
    goals = [(rig.T_w_c0, rig.look_at)]  # the task's own reference (the reference-set shards went with pair reading)
    rows = []
    try:
        for g, (T_w_c0, look_at) in enumerate(goals):
            rgb0, depth0 = rig.render(T_w_c0)
            reference = resize_like_estimator(rgb0, model_hw)
            scale = mean_point_distance(depth0, rig.K, rig.camera.config.far)
            p = (se3.inv(T_w_c0) @ np.append(look_at, 1.0))[:3]
            for kind, size, T_c0_c in _probes(p):
                rgb, _ = rig.render(T_w_c0 @ T_c0_c)
                with torch.inference_mode():
                    R, t = predict_T_c_c0(torch, model, reference, resize_like_estimator(rgb, model_hw)[None], False)
                step = se3.make(np.asarray(R[0], dtype=np.float64), np.asarray(t[0], dtype=np.float64) * scale)
                true = se3.inv(T_c0_c)
                rows.append({
                    "reference": g, "kind": kind, "size": size,
                    "gain_R": (_gain(se3.matrix_to_rotvec(step[:3, :3]), se3.matrix_to_rotvec(true[:3, :3]))
                               if kind != "sideways" else None),
                    "gain_t": _gain(step[:3, 3], true[:3, 3]),
                    "stops": bool(se3.translation_norm(step) < TAU_T_M and se3.angle(step) < TAU_R_RAD),
                    "predicted_mm": se3.translation_norm(step) * 1e3, "predicted_deg": math.degrees(se3.angle(step)),
                    "true_mm": se3.translation_norm(true) * 1e3, "true_deg": math.degrees(se3.angle(true))})
    finally:
        rig.close()
    return {"weights": weights, "references": len(goals), "rows": rows}


def table(result: dict) -> str:
    lines = ["| probe | size | true motion | gain R (median) | gain t (median) | predicted step (median) | stops |",
             "|---|---|---|---|---|---|---|"]
    rows = result["rows"]
    for kind in ("orbit x", "orbit y", "sideways"):
        for size in sorted({r["size"] for r in rows if r["kind"] == kind}):
            sel = [r for r in rows if r["kind"] == kind and r["size"] == size]
            unit = "mm" if kind == "sideways" else "°"
            gain_R = "—" if kind == "sideways" else f"{np.median([r['gain_R'] for r in sel]):.2f}"
            lines.append(
                f"| {kind} | {size:g} {unit} | {np.median([r['true_mm'] for r in sel]):.1f} mm / "
                f"{np.median([r['true_deg'] for r in sel]):.2f}° | {gain_R} | "
                f"{np.median([r['gain_t'] for r in sel]):.2f} | {np.median([r['predicted_mm'] for r in sel]):.2f} mm"
                f" / {np.median([r['predicted_deg'] for r in sel]):.2f}° | {sum(r['stops'] for r in sel)}/{len(sel)} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", help="task run config (its scene and camera)")
    ap.add_argument("--weights", required=True, help="stand-in model (.safetensors)")
    ap.add_argument("--json", help="also write every probe's figures to this file")
    args = ap.parse_args()
    result = response(args.config, args.weights)
    print(f"{args.weights} on {result['references']} reference(s) of {args.config}:")
    print(table(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
