"""On-loop views to the training references: where a loop driven by the current pair model goes, as reference shards.

A pair model trained on sampled clusters stops 5-10 mm short of a new reference
(models/vggt_omega_small_scenes/MODEL_CARD.md, History, item 19):
it has false fixed points, states where it predicts almost no motion. A sampler rarely draws them; the loop
finds them. For each *training* reference shard k of a task (``data/references/TASK/ref_k.npz``, never a
held-out one), a free camera is servoed toward that reference by the model the way the arm moves under the
30 Hz loop (``dagger.flow_servo``). Every few visited states and a few offsets around the end state are
rendered with depth and written as ``data/NAME/TASK/ref_k.npz`` in the layout of ``reference_data.py``, with
the same reference image, depth and scale, so training pairs them exactly like a sampled cluster
(``extra_references: [NAME]``).

Moved-target shards (the dynamic body displaced per view) are skipped: their loop would need the scene moved
in every view. Shard k depends on (seed, k, the model), is written atomically, and existing ones are skipped.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from vgmvs_pretrain.dagger import log_and_summarise, run_over_workers, run_starts, summary_rows
from vgmvs_pretrain.reference_data import reference_file
from vgmvs_pretrain.scene_data import _atomic_savez, depth_label


def is_moved_target(shard) -> bool:
    """True for a shard whose views displace the dynamic body (``D`` is not the identity everywhere)."""
    return not np.allclose(shard["D"], np.eye(4), atol=1e-9)


def collect_shards(run_config: str, weights: str, refs_dir: Path, out_dir: Path, shards: list[int], seed: int,
                   starts_per_shard: int, kind_probs: tuple[float, float, float], model_hw: tuple[int, int],
                   max_ticks: int = 150, progress: bool = True) -> list[dict]:
    """Servo toward each listed training reference (skipping shards on disk and moved-target ones); one summary
    row per start."""
    import torch
    from tqdm import tqdm
    from vgmvs_vggt import load_checkpoint

    from vgmvs_pretrain.datagen import resize_like_estimator
    from vgmvs_pretrain.scene_rig import TaskSceneRig
    from vgmvs_pretrain.scene_train import predict_T_c_c0

    todo = [k for k in shards if not reference_file(out_dir, k).exists()]
    if not todo:
        return []
    torch.set_num_threads(1)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = load_checkpoint(weights).eval()
    rig = TaskSceneRig(run_config)
    far = rig.camera.config.far
    rows = []
    try:
        bar = tqdm(total=len(todo) * starts_per_shard, desc=f"{out_dir.name} on-loop starts to references",
                   unit="start", disable=not progress)
        for k in todo:
            with np.load(reference_file(refs_dir, k)) as z:
                ref = {name: z[name] for name in z.files}
            if is_moved_target(ref):
                bar.update(starts_per_shard)
                continue
            T_w_c0, look_at, scale = ref["T_w_c0"], ref["look_at"], float(ref["scale"])

            def predict(rgb, reference=ref["reference"]):
                with torch.inference_mode():
                    R, t = predict_T_c_c0(torch, model, reference, resize_like_estimator(rgb, model_hw)[None])
                return R[0], t[0]

            rng = np.random.default_rng([seed, k])
            runs = run_starts(rig, predict, T_w_c0, look_at, scale, rng, starts_per_shard, kind_probs,
                              min_height_m=float(look_at[2]), max_ticks=max_ticks, on_start=lambda: bar.update(1))
            rows += [{"shard": k, **row} for row in summary_rows(runs)]
            poses = [T for run in runs for T in run["poses"]]
            images = [resize_like_estimator(rgb, model_hw) for run in runs for rgb in run["renders"]]
            depths = [depth_label(d, model_hw, far) for run in runs for d in run["depths"]]
            if not poses:  # every start left the workspace before its first kept state
                continue
            _atomic_savez(reference_file(out_dir, k), **{name: ref[name] for name in
                                                         ("reference", "reference_depth", "T_w_c0", "look_at",
                                                          "scale", "kind", "tool_mask", "K")},
                          images=np.stack(images), depths=np.stack(depths), T_w_c=np.stack(poses),
                          D=np.broadcast_to(np.eye(4), (len(poses), 4, 4)).copy())
        bar.close()
    finally:
        rig.close()
    return rows


def _job(args: tuple) -> list[dict]:
    return collect_shards(*args)


def collect(run_config: str, weights: str, refs_dir: Path, out_dir: Path, shards: int, seed: int = 200,
            starts_per_shard: int = 4, kind_probs: tuple[float, float, float] = (0.4, 0.4, 0.2),
            model_hw: tuple[int, int] = (128, 160), workers: int = 2, max_ticks: int = 150,
            progress: bool = True) -> dict:
    """Every missing shard of the first ``shards`` training references, over ``workers`` processes; appends to
    ``collect_log.jsonl``; returns a summary."""
    if abs(sum(kind_probs) - 1.0) > 1e-6:
        raise ValueError(f"kind_probs {kind_probs} (near, small, large) must sum to 1")
    missing = [k for k in range(shards) if not reference_file(refs_dir, k).exists()]
    if missing:
        raise FileNotFoundError(f"{refs_dir}: {len(missing)} of {shards} training reference shards missing; "
                                "render them first (`vgmvs pretrain scene-data` with the same config)")
    t0 = time.perf_counter()
    jobs = [(run_config, weights, refs_dir, out_dir, list(range(w, shards, workers)), seed, starts_per_shard,
             tuple(kind_probs), tuple(model_hw), max_ticks, progress and w == 0) for w in range(workers)]
    rows = run_over_workers(_job, jobs, workers)
    return log_and_summarise(rows, out_dir, weights, time.perf_counter() - t0)
