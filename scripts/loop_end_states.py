"""Where do the free-camera loops to held-out references stop? (a diagnostic, issue 24)

Runs the ``vgmvs pretrain scene-loop`` starts (``near``, the same seed and spread over the references as
``--references DIR``: ``vgmvs_pretrain.free_loop.run``) and prints each end state in the reference camera's
frame: its rotation vector (deg), its translation (mm), and the translation minus the one a pure orbit about the
look-at point with that rotation would have. A small remainder means the loop stopped on an orbit; a remainder
along z, a forward/backward offset.

    python scripts/loop_end_states.py configs/ram_insertion.yaml --weights W --references DIR [--starts 16]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vgmvs import se3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--weights", required=True)
    ap.add_argument("--references", required=True, help="folder of reference shards (ref_*.npz)")
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--seed", type=int, default=77)
    args = ap.parse_args()

    from vgmvs_pretrain.free_loop import run

    look_at_c0 = []  # each reference's look-at point in its camera's frame: the centre of an orbit
    for path in sorted(Path(args.references).glob("ref_*.npz")):
        with np.load(path) as z:
            look_at_c0.append((se3.inv(z["T_w_c0"]) @ np.append(z["look_at"], 1.0))[:3])
    result = run(args.config, args.weights, starts=args.starts, kind="near", seed=args.seed,
                 references=args.references)
    for row in result["trials"]:
        p, E = look_at_c0[row["reference"]], np.array(row["T_c0_c_end"])
        rv = np.degrees(se3.matrix_to_rotvec(E[:3, :3]))
        t_mm = E[:3, 3] * 1e3
        rest = t_mm - (p - E[:3, :3] @ p) * 1e3
        print(f"reference {row['reference']} (look-at {p[2] * 1e3:.0f} mm): rotation x {rv[0]:+.2f} y {rv[1]:+.2f} "
              f"z {rv[2]:+.2f} deg; translation {t_mm[0]:+.2f} {t_mm[1]:+.2f} {t_mm[2]:+.2f} mm; minus the "
              f"orbit's {rest[0]:+.2f} {rest[1]:+.2f} {rest[2]:+.2f} mm")


if __name__ == "__main__":
    main()
