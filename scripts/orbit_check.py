"""Are a stand-in's false fixed points orbits about the target? (a diagnostic, issue 13)

For every loop of a ``vgmvs pretrain scene-dagger`` view set that stopped (the model predicted no motion), the
last recorded state's offset from the reference is split into the orbit about the scene's look-at point with
the same rotation (t = p - R p keeps the point p where the reference sees it) and what is left. A small rest
and a look-at point that has not moved in the image mean the model read where the target is, not the tilt.

    python scripts/orbit_check.py runs/standin_d2/data/dagger_k [cable_picking cable_insertion]
"""

import json
import sys
from pathlib import Path

import numpy as np
from vgmvs_pretrain.dagger import JITTER_VIEWS  # the views scene-dagger appends around each loop's end state

from vgmvs import se3


def stopped_states(task_dir: Path):
    """T_c0_c of the last recorded tick of every stopped loop, and the reference."""
    ref = np.load(task_dir / "reference.npz")
    inv_T_w_c0 = se3.inv(ref["T_w_c0"])
    shards: dict[int, np.ndarray] = {}
    seen: dict[int, int] = {}
    out = []
    for line in open(task_dir / "collect_log.jsonl"):
        rec = json.loads(line)
        s = rec["shard"]
        if s not in shards:
            shards[s] = np.load(task_dir / f"shard_{s:06d}.npz")["T_w_c"]
            seen[s] = 0
        first, seen[s] = seen[s], seen[s] + rec["views"]
        if rec["ended"] == "stopped" and rec["views"] > JITTER_VIEWS:
            out.append(inv_T_w_c0 @ shards[s][first + rec["views"] - JITTER_VIEWS - 1])
    return out, ref


def report(task_dir: Path) -> str:
    states, ref = stopped_states(task_dir)
    if not states:
        return f"{task_dir.name}: no stopped loop"
    p = (se3.inv(ref["T_w_c0"]) @ np.append(ref["look_at"], 1.0))[:3]  # look-at point, reference camera
    f = ref["K"][:2, :2]
    rows = []
    for T in states:
        R, t = T[:3, :3], T[:3, 3]
        rest = t - (p - R @ p)
        p_cur = R.T @ (p - t)
        moved_px = f @ (p_cur[:2] / p_cur[2] - p[:2] / p[2])
        rows.append((se3.translation_norm(T) * 1e3, np.degrees(se3.angle(T)), np.linalg.norm(rest) * 1e3,
                     np.linalg.norm(moved_px)))
    a = np.array(rows)
    t_mm, deg, rest_mm, px = np.median(a, axis=0)
    share = np.median(a[:, 2] / np.maximum(a[:, 0], 1e-9))
    return (f"{task_dir.name}: {len(a)} stopped loops; look-at point {np.linalg.norm(p) * 1e3:.0f} mm ahead; median "
            f"offset {t_mm:.1f} mm / {deg:.1f} deg, not the orbit {rest_mm:.1f} mm ({share:.0%} of it); the look-at "
            f"point moved {px:.1f} px (at the model input)")


if __name__ == "__main__":
    root = Path(sys.argv[1])
    for name in sys.argv[2:] or ["cable_picking", "cable_insertion"]:
        print(report(root / name))
