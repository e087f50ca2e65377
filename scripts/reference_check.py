"""Does a stand-in read its reference image, or has it memorised one? (a diagnostic, issue 13)

At the last state of every VGM-VS w/o FT trial of a ``vgmvs bench`` run, the model's estimate against the
benchmarked robot's reference (camera with its mount error) and against the reference of another mount (the
nominal one), beside the truth against each. A model that reads its reference is right against both.

    python scripts/reference_check.py WEIGHTS BENCH_OUT [--robot configs/ram_insertion.yaml]
        [--other configs/ram_insertion_oracle.yaml]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np


def main() -> None:
    import torch
    from vgmvs_pretrain.datagen import mean_point_distance, resize_like_estimator
    from vgmvs_pretrain.scene_rig import TaskSceneRig
    from vgmvs_pretrain.scene_train import predict_T_c_c0
    from vgmvs_vggt import load_checkpoint

    from vgmvs import se3

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights")
    ap.add_argument("bench_out", help="a `vgmvs bench` --out folder (trials.jsonl, trials/)")
    ap.add_argument("--robot", default="configs/ram_insertion.yaml", help="run config of the benchmarked robot")
    ap.add_argument("--other", default="configs/ram_insertion_oracle.yaml", help="run config of another mount")
    ap.add_argument("--method", default="vgmvs_sim3")
    args = ap.parse_args()

    torch.set_num_threads(1)
    model = load_checkpoint(args.weights).eval()
    bench, other = TaskSceneRig(args.robot), TaskSceneRig(args.other)
    rgb0, depth0 = bench.render(bench.T_w_c0)
    scale = mean_point_distance(depth0, bench.K, bench.camera.config.far)
    hw = (128, 160)
    ref_bench = resize_like_estimator(rgb0, hw)
    ref_other = resize_like_estimator(other.render(other.T_w_c0)[0], hw)

    def estimate(reference, rgb):
        with torch.inference_mode():
            R, t = predict_T_c_c0(torch, model, reference, resize_like_estimator(rgb, hw)[None])
        return se3.make(R[0], t[0] * scale)

    def fmt(T):
        return f"{se3.translation_norm(T) * 1e3:6.2f} mm {math.degrees(se3.angle(T)):5.2f} deg"

    d = se3.inv(other.T_w_c0) @ bench.T_w_c0
    print(f"the two references' cameras: {fmt(d)} apart")
    print(f"current = the bench reference: estimate vs bench ref {fmt(estimate(ref_bench, rgb0))}, "
          f"vs other ref {fmt(estimate(ref_other, rgb0))} (truth {fmt(d)})")
    out = Path(args.bench_out)
    for line in (out / "trials.jsonl").read_text().splitlines():
        trial = json.loads(line)
        if trial["id"].startswith("guard/") or trial["method"] != args.method:
            continue
        last = list(csv.DictReader(open(out / trial["steps"])))[-1]
        T_w_e = se3.from_pos_quat_xyzw(np.array([float(last[f"T_w_e_{a}"]) for a in "xyz"]),
                                       np.array([float(last[f"T_w_e_q{a}"]) for a in "xyzw"]))
        T_w_c = T_w_e @ bench.T_e_c
        rgb = bench.render(T_w_c)[0]
        print(f"{trial['id']}: vs bench ref truth {fmt(se3.inv(T_w_c) @ bench.T_w_c0)} estimate "
              f"{fmt(estimate(ref_bench, rgb))} | vs other ref truth {fmt(se3.inv(T_w_c) @ other.T_w_c0)} "
              f"estimate {fmt(estimate(ref_other, rgb))}")
    bench.close()
    other.close()


if __name__ == "__main__":
    main()
