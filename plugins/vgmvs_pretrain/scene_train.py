"""Training of the task-scene stand-in: (reference, offset view) pairs -> T_c_c0, scale-normalised.

The label of a pair is ``T_c_c0 = inv(T_w_c) @ T_w_c0`` with the translation divided by the reference's scene
scale (its mean visible-point distance, VGGT's normalisation), so the model is right only up to scale and the
paper's adaptation (sim3 or the camera-head fine-tune) makes it metric. Pairs are fed reference-first as the
estimator does, or current-first (``p_swap``; the label is then the inverse) so symmetric inference is trained.
With ``train.objective: correspondences`` the model learns instead where the reference's (the anchor's) patches
are in the current view, and the pose is PnP on the anchor's depth, metric (``correspondence_train.py``).

Checkpoints (model, optimiser, RNG, step, elapsed time) are written atomically every ``checkpoint_minutes``;
rerunning the same command resumes. Under ``torchrun`` (WORLD_SIZE > 1) each process draws its share of the
global batch and torch's DistributedDataParallel averages the gradients; rank 0 logs, evaluates and saves.
``train_log.csv`` has the loss per step, ``eval_log.jsonl`` the held-out error per magnitude bin at every
evaluation (the learning curve).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from vgmvs import se3
from vgmvs_pretrain import checkpoint
from vgmvs_pretrain.datagen import saw_scene
from vgmvs_pretrain.scene_data import shard_file

T_BINS_MM = (0.2, 1, 3, 10, 30, 100, 320)
R_BINS_DEG = (0.02, 0.1, 0.5, 2, 6, 15, 33)


_DEFAULT_FAR_M = 2.0  # vgmvs_pybullet's CameraConfig.far, for references written before they stored theirs


class TaskViews:
    """One task's reference and offset views in memory (uint8) with their labels."""

    def __init__(self, task_dir: Path, shards: int, n_points: int, seed: int = 0) -> None:
        missing = [shard_file(task_dir, k) for k in range(shards) if not shard_file(task_dir, k).exists()]
        if missing or not (task_dir / "reference.npz").exists():
            raise FileNotFoundError(f"{task_dir}: {len(missing)} of {shards} shards missing (or reference.npz); "
                                    "render them with `vgmvs pretrain scene-data` and the same config")
        with np.load(task_dir / "reference.npz") as z:
            self.reference = z["image"]
            self.T_w_c0 = z["T_w_c0"]
            self.scale = float(z["scale"])
            K, depth, tool = z["K"], z["depth"], z["tool_mask"]
            far = float(z["far"]) if "far" in z else _DEFAULT_FAR_M  # older references: the default plane
            # the depth head's label of the reference (older references: the area-resized depth, sky cut)
            label = z["depth_label"] if "depth_label" in z else np.where(saw_scene(depth, far), depth, 0.0)
        images, poses, depths = [], [], []
        for k in range(shards):
            with np.load(shard_file(task_dir, k)) as z:
                images.append(z["images"])
                poses.append(z["T_w_c"])
                depths.append(z["depths"] if "depths" in z else None)
        self.images = np.concatenate(images)
        self.T_w_c = np.concatenate(poses)
        # depth labels (scene-data store_depth), metres, 0 where unknown; None while no view set has any
        self.depths = None
        self.reference_depth = label.astype(np.float32)
        self._add_depths(depths, [len(i) for i in images])
        self._label()
        # the reference's scene points (not the tool's, nor the empty sky at the far plane, whose 2 m "points"
        # charged every rotation error ~9x in cable insertion), scale-normalised, in the reference camera
        v, u = np.nonzero(~tool & saw_scene(depth, far))
        pick = np.random.default_rng(seed).choice(len(v), size=min(n_points, len(v)), replace=False)
        z = depth[v[pick], u[pick]]
        pts = np.stack([(u[pick] - K[0, 2]) / K[0, 0] * z, (v[pick] - K[1, 2]) / K[1, 1] * z, z], axis=1)
        self.points = (pts / self.scale).astype(np.float32)
        self.rotations = None  # a RotationViews of the task's rig, when pure-rotation samples are drawn
        self.name = task_dir.name
        self.sets: dict[str, tuple[int, int]] = {}  # view sets added by name: their [start, end) in the views
        self.set_weights: dict[str, float] = {}  # share of the draws that go to a named set (weigh_sets)
        self._rest = np.arange(0)  # with set_weights: the indices of the views in no weighted set

    def _label(self) -> None:
        T_c_c0 = np.linalg.inv(self.T_w_c) @ self.T_w_c0
        self.R = T_c_c0[:, :3, :3].astype(np.float32)
        self.t = (T_c_c0[:, :3, 3] / self.scale).astype(np.float32)

    def add_views(self, task_dir: Path, name: str | None = None) -> int:
        """Append every shard of another view set of this task (same reference); returns the views added.
        ``name`` keeps the set's range, so weigh_sets can give it its own share of the draws."""
        start = len(self.images)
        with np.load(task_dir / "reference.npz") as z:
            if not np.allclose(z["T_w_c0"], self.T_w_c0) or not np.array_equal(z["image"], self.reference):
                raise ValueError(f"{task_dir}: its reference is not this task's reference")
        added, depths, counts = 0, [], []
        for path in sorted(task_dir.glob("shard_*.npz")):
            if path.name.endswith(".tmp.npz"):
                continue
            with np.load(path) as z:
                self.images = np.concatenate([self.images, z["images"]])
                self.T_w_c = np.concatenate([self.T_w_c, z["T_w_c"]])
                depths.append(z["depths"] if "depths" in z else None)
                counts.append(len(z["images"]))
                added += len(z["images"])
        self._add_depths(depths, counts, before=start)
        self._label()
        if name is not None:
            self.sets[name] = (start, start + added)
        return added

    def _add_depths(self, depths: list, counts: list[int], before: int = 0) -> None:
        """Append the depth labels of shards just added (None: a shard without them, all unknown)."""
        if self.depths is None and all(d is None for d in depths):
            return
        h, w = self.reference.shape[:2]
        parts = [np.zeros((n, h, w), np.float16) if d is None else d.astype(np.float16)
                 for d, n in zip(depths, counts)]
        old = self.depths if self.depths is not None else np.zeros((before, h, w), np.float16)
        self.depths = np.concatenate([old, *parts])

    def weigh_sets(self, weights: dict[str, float]) -> None:
        """Draw views of the named sets with these probabilities (the rest uniformly over the other views),
        instead of all views uniformly: a small set such as the on-loop views gets more than its head count."""
        unknown = sorted(set(weights) - set(self.sets))
        if unknown:
            raise ValueError(f"{self.name}: no view set {unknown[0]!r} to weigh; sets: {', '.join(self.sets) or '-'}")
        if sum(weights.values()) >= 1.0:
            raise ValueError(f"{self.name}: view set weights sum to {sum(weights.values()):g}; they must leave the "
                             "other views a share (< 1)")
        self.set_weights = dict(weights)
        self._rest = np.ones(len(self), bool)
        for name in weights:
            a, b = self.sets[name]
            self._rest[a:b] = False
        self._rest = np.flatnonzero(self._rest)

    def sample_index(self, rng: np.random.Generator) -> int:
        """One view, uniformly over all views unless weigh_sets was called."""
        if not self.set_weights:
            return int(rng.integers(0, len(self)))
        u = rng.random()
        for name, w in self.set_weights.items():
            if u < w:
                a, b = self.sets[name]
                return int(rng.integers(a, b))
            u -= w
        return int(self._rest[rng.integers(0, len(self._rest))])

    def __len__(self) -> int:
        return len(self.images)


def paste_occluders(x, rng: np.random.Generator, p: float, current: np.ndarray) -> np.ndarray:
    """In place: with probability p per sample, a flat-coloured box over 5-30 % of the current image
    (x: B, S, 3, h, w; ``current`` [B]: the index of each sample's current frame, 0 where the pair is swapped),
    as the benchmark's occluders are in the current image only.
    Returns where boxes were pasted [B, S, h, w] (their pixels have no depth label)."""
    import torch

    B, S, _, h, w = x.shape
    pasted = np.zeros((B, S, h, w), bool)
    for b in np.nonzero(rng.random(B) < p)[0]:
        area = rng.uniform(0.05, 0.3) * h * w
        aspect = math.exp(rng.uniform(-1.0, 1.0))
        bh, bw = min(h, int(math.sqrt(area / aspect))), min(w, int(math.sqrt(area * aspect)))
        y0, x0 = int(rng.integers(0, h - bh + 1)), int(rng.integers(0, w - bw + 1))
        colour = torch.from_numpy(rng.uniform(0, 1, 3).astype(np.float32))[:, None, None]
        x[b, current[b], :, y0:y0 + bh, x0:x0 + bw] = colour
        pasted[b, current[b], y0:y0 + bh, x0:x0 + bw] = True
    return pasted


class Batch(NamedTuple):
    images: np.ndarray  # B, 2, h, w, 3 uint8 — reference first unless swapped
    swapped: np.ndarray  # B bool: current image first
    R: np.ndarray  # B, 3, 3 the label T_c_c0
    t: np.ndarray  # B, 3, scale-normalised
    points: np.ndarray  # B, P, 3 the reference's scene points, scale-normalised
    depth: np.ndarray | None  # B, 2, h, w float32 depth of each frame, scale-normalised, 0 unknown (with_depth)
    task: np.ndarray | None = None  # B: the index of each sample's task in ``tasks``


def make_batch(tasks: list[TaskViews], rng: np.random.Generator, batch: int, p_identity: float, p_swap: float,
               p_rotation: float = 0.0, r_rotation_deg: tuple[float, float] = (0.02, 20.0),
               with_depth: bool = False) -> Batch:
    """A training batch of (reference, current) pairs drawn over the tasks.

    With ``p_rotation`` (tasks with ``rotations`` set) a sample is a synthetic pure rotation of the reference
    camera (``rotation_views.py``), label T_c_c0 = (R_c0_c^T, 0); its current frame has no depth label. The
    draws from ``rng`` do not depend on ``with_depth``."""
    from vgmvs_pretrain.datagen import resize_like_estimator
    from vgmvs_pretrain.rotation_views import sample_rotation

    which = rng.integers(0, len(tasks), batch)
    imgs, R, t, pts, depth = [], [], [], [], []
    for k in which:
        task = tasks[k]
        u = rng.random()
        cur_depth = None
        if u < p_identity:
            cur, Rk, tk = task.reference, np.eye(3, dtype=np.float32), np.zeros(3, np.float32)
            cur_depth = task.reference_depth
        elif u < p_identity + p_rotation and task.rotations is not None:
            R_c0_c = sample_rotation(rng, r_rotation_deg)
            cur = resize_like_estimator(task.rotations.image(R_c0_c), task.reference.shape[:2])
            Rk, tk = R_c0_c.T.astype(np.float32), np.zeros(3, np.float32)
        else:
            i = task.sample_index(rng)
            cur, Rk, tk = task.images[i], task.R[i], task.t[i]
            if task.depths is not None:
                cur_depth = task.depths[i]
        imgs.append(np.stack([task.reference, cur]))
        R.append(Rk)
        t.append(tk)
        pts.append(task.points)
        if with_depth:
            unknown = np.zeros_like(task.reference_depth)
            pair = np.stack([task.reference_depth, unknown if cur_depth is None else cur_depth.astype(np.float32)])
            depth.append(pair / task.scale)
    swapped = rng.random(batch) < p_swap
    imgs = np.stack(imgs)
    imgs[swapped] = imgs[swapped][:, ::-1]
    depth = np.stack(depth) if with_depth else None
    if depth is not None:
        depth[swapped] = depth[swapped][:, ::-1]
    return Batch(imgs, swapped, np.stack(R), np.stack(t), np.stack(pts), depth, which)


def to_input(torch, imgs: np.ndarray):
    return torch.from_numpy(np.ascontiguousarray(imgs)).permute(0, 1, 4, 2, 3).float() / 255.0


def predict_T_c_c0(torch, model, reference: np.ndarray, currents: np.ndarray, symmetric: bool = False):
    """(R [N, 3, 3], t [N, 3]) of T_c_c0 for current images [N, h, w, 3] against one reference (float64)."""
    from vgmvs_pretrain.scene_loss import decode_T_c_c0

    ref = np.broadcast_to(reference, currents.shape)
    device = next(model.parameters()).device
    x = to_input(torch, np.stack([ref, currents], axis=1)).to(device)
    enc = model.predict_pose_enc(model.aggregate(x, pose_only=True))[:, 1]
    R, t = decode_T_c_c0(enc, torch.zeros(len(enc), dtype=torch.bool, device=device))
    R, t = R.double().cpu().numpy(), t.double().cpu().numpy()
    if not symmetric:
        return R, t
    enc2 = model.predict_pose_enc(model.aggregate(x.flip(1), pose_only=True))[:, 1]
    R2, t2 = decode_T_c_c0(enc2, torch.ones(len(enc2), dtype=torch.bool, device=device))
    R2, t2 = R2.double().cpu().numpy(), t2.double().cpu().numpy()
    from vgmvs_vggt.symmetric import symmetric_mean  # the estimator's own average (symmetric: true)

    out_R, out_t = np.empty_like(R), np.empty_like(t)
    for n in range(len(R)):
        T = symmetric_mean(se3.make(R[n], t[n]), se3.make(R2[n], t2[n]))
        out_R[n], out_t[n] = T[:3, :3], T[:3, 3]
    return out_R, out_t


def evaluate(torch, model, val: list[TaskViews], limit: int, symmetric: bool = False) -> dict:
    """Held-out errors per true-magnitude bin: relative translation / rotation error, medians (mm, deg); with
    several tasks, the same per task under ``by_task`` (a pooled curve can hide a scene that has not learned)."""
    model.eval()
    rows, identity = {}, {}
    with torch.inference_mode():
        for task in val:
            task_rows = rows.setdefault(task.name, [])
            n = min(limit, len(task))
            for i in range(0, n, 32):
                R, t = predict_T_c_c0(torch, model, task.reference, task.images[i:min(i + 32, n)], symmetric)
                for j in range(len(R)):
                    k = i + j
                    t_true = task.t[k].astype(np.float64)
                    task_rows.append((np.linalg.norm(t_true) * task.scale * 1e3,
                                      np.linalg.norm(t[j] - t_true) * task.scale * 1e3,
                                      math.degrees(se3.angle(task.R[k].astype(np.float64))),
                                      math.degrees(se3.angle_between(R[j], task.R[k].astype(np.float64)))))
            R0, t0 = predict_T_c_c0(torch, model, task.reference, task.reference[None], symmetric)
            here = (np.linalg.norm(t0[0]) * task.scale * 1e3, math.degrees(se3.angle(R0[0])))
            identity[task.name] = here
    model.train()
    out = _summary(np.array([r for task_rows in rows.values() for r in task_rows]), list(identity.values()))
    if len(rows) > 1:
        out["by_task"] = {name: _summary(np.array(rows[name]), [identity[name]]) for name in rows}
    out["t_bins_mm"], out["r_bins_deg"] = list(T_BINS_MM), list(R_BINS_DEG)
    return out


def _summary(a: np.ndarray, identity: list[tuple[float, float]]) -> dict:
    """Rows (|t| mm, t error mm, angle deg, rotation error deg) -> medians and relative error per bin."""
    out: dict = {"views": len(a), "t_err_mm_median": float(np.median(a[:, 1])),
                 "r_err_deg_median": float(np.median(a[:, 3])),
                 "identity_t_mm": max(i[0] for i in identity), "identity_r_deg": max(i[1] for i in identity)}
    for name, col, err, bins in (("t", 0, 1, T_BINS_MM), ("r", 2, 3, R_BINS_DEG)):
        rel = []
        for lo, hi in zip(bins[:-1], bins[1:]):
            sel = (a[:, col] >= lo) & (a[:, col] < hi)
            rel.append(float(np.median(a[sel, err] / a[sel, col])) if sel.any() else float("nan"))
        out[f"{name}_rel_by_bin"] = rel
    return out


def _pose_step(model, with_depth: bool = False):
    """The training forward as one module call, so DistributedDataParallel can wrap it: pose encodings
    [B, S, 9], and with ``with_depth`` also the dense head's depth [B, S, h, w] (the full aggregator pass)."""
    import torch

    class PoseStep(torch.nn.Module):
        def __init__(self, inner) -> None:
            super().__init__()
            self.inner = inner

        def forward(self, x):
            if not with_depth:
                return self.inner.predict_pose_enc(self.inner.aggregate(x, pose_only=True))
            tokens = self.inner.aggregate(x, pose_only=False)
            depth, _ = self.inner.dense_head(tokens, tuple(x.shape[-2:]))
            return self.inner.predict_pose_enc(tokens), depth[..., 0]

    return PoseStep(model)


def initial_model(tc, with_depth: bool):
    """The start weights of ``tc.init`` (or a seeded random model). With ``with_depth`` the model carries the
    VGGT-Ω dense head; a pose-only start checkpoint (every stand-in before the depth loss) gets a freshly
    initialised head, everything else loaded strictly."""
    from vgmvs_vggt import build_model, init_random_weights, load_checkpoint, preset
    from vgmvs_vggt.checkpoint import read_state_dict
    from vgmvs_vggt.hub import local_checkpoint

    if tc.init is None:
        return init_random_weights(build_model(preset(tc.preset), enable_depth=with_depth), seed=tc.seed)
    has_head = any(k.startswith("dense_head.") for k in read_state_dict(local_checkpoint(tc.init)))
    if not with_depth or has_head:
        return load_checkpoint(tc.init, preset_name=tc.preset, enable_depth=with_depth)
    model = init_random_weights(build_model(preset(tc.preset), enable_depth=True), seed=tc.seed)
    pose_only = load_checkpoint(tc.init, preset_name=tc.preset)  # the checked load of every other key
    missing, unexpected = model.load_state_dict(pose_only.state_dict(), strict=False)
    assert not unexpected and all(k.startswith("dense_head.") for k in missing), (missing, unexpected)
    return model


def _rank_spread(torch, model, dist) -> dict:
    """How far the ranks' weights are apart (0 when data parallelism kept them in step)."""
    spread = 0.0
    for p in model.parameters():
        hi, lo = p.detach().clone(), p.detach().clone()
        torch.distributed.all_reduce(hi, op=torch.distributed.ReduceOp.MAX)
        torch.distributed.all_reduce(lo, op=torch.distributed.ReduceOp.MIN)
        spread = max(spread, float((hi - lo).abs().max()))
    return {"world_size": dist.world, "max_abs_diff_across_ranks": spread}


def training_device(torch, name: str, dist):
    """The torch device of ``train.device``: "auto" is cuda when torch sees one; under torchrun each process
    takes the GPU of its local rank."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ValueError(f"train.device {name!r}: this torch sees no CUDA device (torch {torch.__version__}); "
                             "use train.device=cpu")
        if dist.enabled:
            name = f"cuda:{dist.local_rank}"
        torch.backends.cuda.matmul.allow_tf32 = True  # TF32 matmuls: the loss's ε is far above their rounding
        torch.backends.cudnn.allow_tf32 = True
    return torch.device(name)


def _anneal(pair: tuple[float, float], progress: float) -> float:
    start, end = pair
    return float(math.exp(math.log(start) + (math.log(end) - math.log(start)) * min(1.0, progress)))


def _lr_factor(tc, step: int, frac: float) -> float:
    """The learning rate's share of its peak at ``step``, ``frac`` of the budget trained: the warmup, then the
    cosine to 0 over the budget (or flat)."""
    warm = min(1.0, (step + 1) / max(1, tc.warmup_steps))
    return warm * (0.5 * (1 + math.cos(math.pi * frac)) if tc.lr_schedule == "cosine" else 1.0)


def train(cfg, data_dir: Path, out_dir: Path, progress: bool = True) -> dict:
    """Train (or resume) into ``out_dir``; write ``model.safetensors``; return the final held-out summary."""
    import torch
    from tqdm import tqdm
    from vgmvs_adapters.train import init_distributed

    from vgmvs_pretrain import correspondence_train as corr_train
    from vgmvs_pretrain.config import objective_problem
    from vgmvs_pretrain.correspondence_train import correspondence_loss
    from vgmvs_pretrain.scene_loss import depth_loss, stand_in_loss
    from vgmvs_pretrain.train import photometric_jitter

    tc = cfg.train
    corr = tc.objective == "correspondences"
    problem = objective_problem(tc)  # a config changed by model_copy is not validated again
    if problem:
        raise ValueError(f"train.{problem}")
    if tc.threads:
        torch.set_num_threads(tc.threads)
    torch.manual_seed(tc.seed)
    dist = init_distributed(tc.backend)  # a plain process unless launched by torchrun
    if corr and dist.enabled:
        raise ValueError(f"train.objective correspondences trains in one process; {dist.world} were launched "
                         "(run scene-train without torchrun)")
    if tc.batch_size % dist.world:
        raise ValueError(f"train.batch_size {tc.batch_size} is not divisible by the {dist.world} processes")
    local_batch = tc.batch_size // dist.world
    out_dir.mkdir(parents=True, exist_ok=True)
    tasks = [TaskViews(data_dir / "train" / name, cfg.data.shards_per_task, tc.points) for name in cfg.data.tasks]
    for extra in cfg.extra_data:
        for task, name in zip(tasks, cfg.data.tasks):
            print(f"{name}: {task.add_views(data_dir / extra / name, extra)} views from {extra}/")
    for extra in cfg.extra_views:
        for task, name in zip(tasks, cfg.data.tasks):
            if not (data_dir / extra / name / "reference.npz").exists():
                raise FileNotFoundError(f"{data_dir / extra / name}: no on-loop views; make them with "
                                        f"`vgmvs pretrain scene-dagger ... --name {extra}`")
            print(f"{name}: {task.add_views(data_dir / extra / name, extra)} on-loop views from {extra}/")
    if tc.view_weights:
        for task in tasks:
            task.weigh_sets(tc.view_weights)
    rigs = []
    if tc.p_rotation > 0:
        from vgmvs_pretrain.rotation_views import RotationViews
        from vgmvs_pretrain.scene_rig import TaskSceneRig

        for task, run_config in zip(tasks, cfg.data.tasks.values()):
            rigs.append(TaskSceneRig(run_config))
            task.rotations = RotationViews(rigs[-1])
    val = [TaskViews(data_dir / "val" / name, cfg.val_shards_per_task, tc.points) for name in cfg.data.tasks]
    with_depth = tc.depth_weight > 0
    if with_depth and not any(t.depths is not None for t in tasks):
        raise ValueError("train.depth_weight > 0 but no training view has a depth label; render the views "
                         "with data.store_depth: true")
    device = training_device(torch, tc.device, dist)
    model = initial_model(tc, with_depth)
    if corr:  # the anchor of each task: its reference, whose depth makes the points PnP reads the pose from
        input_hw = tuple(tasks[0].reference.shape[:2])
        model = corr_train.attach_head(model, input_hw)
        anchors = [corr_train.task_anchor(data_dir / "train" / name, model.patch_size, _DEFAULT_FAR_M)
                   for name in cfg.data.tasks]
        val_anchors = [corr_train.task_anchor(data_dir / "val" / name, model.patch_size, _DEFAULT_FAR_M)
                       for name in cfg.data.tasks]
        head = model.correspondence_head
        positions = torch.from_numpy(anchors[0].points.uv.astype(np.float32)).to(device)
        grid_hw = (input_hw[0] // model.patch_size, input_hw[1] // model.patch_size)
        for task, anchor in zip(tasks, anchors):
            print(f"{task.name}: {int(anchor.points.valid.sum())} of {len(anchor.points.valid)} anchor patches "
                  "are scene (the rest: tool or sky)")
        # the aggregator and the head; the camera head (and a dense head) stay as they are
        groups = [list(model.aggregator.parameters()), list(head.parameters())]
        peaks = [tc.lr, tc.head_lr]
    else:
        groups, peaks = [list(model.parameters())], [tc.lr]
    model = model.to(device)
    model.train()
    opt = torch.optim.AdamW([{"params": g, "lr": lr} for g, lr in zip(groups, peaks)], lr=tc.lr,
                            weight_decay=tc.weight_decay)
    trained = [p for g in groups for p in g]
    rng = np.random.default_rng([tc.seed, dist.rank] if dist.enabled else tc.seed)
    ckpt = out_dir / "checkpoint.pt"
    step, elapsed = checkpoint.resume(ckpt, model, opt, rng)
    if dist.enabled and dist.rank > 0:  # the checkpoint holds rank 0's stream: the others draw their own
        rng = np.random.default_rng([tc.seed, dist.rank, step])
    pose_step = _pose_step(model, with_depth)
    if dist.enabled:
        from torch.nn.parallel import DistributedDataParallel

        pose_step = DistributedDataParallel(pose_step, find_unused_parameters=True,
                                            device_ids=[device.index] if device.type == "cuda" else None)

    def save_checkpoint() -> None:
        if dist.main:
            checkpoint.save(ckpt, model, opt, rng, step, elapsed)

    def held_out() -> dict:
        if corr:
            return corr_train.evaluate(torch, model, val, val_anchors, tc.eval_views)
        return evaluate(torch, model, val, tc.eval_views)

    def log_eval() -> dict:
        if not dist.main:
            return {}
        result = {"step": step, "minutes": elapsed / 60.0, **held_out()}
        with open(out_dir / "eval_log.jsonl", "a") as f:
            f.write(json.dumps(result) + "\n")
        return result

    log_path = out_dir / "train_log.csv"
    header = ("step,elapsed_s,lr,eps_flow_px,loss,flow,ce,epe_px\n" if corr else
              "step,elapsed_s,lr,eps_point_mm,eps_rot_deg,loss,point,rot,qnorm,depth\n")
    if dist.main:  # on resume the logs restart at the checkpoint's step: the steps after it are done again
        checkpoint.start_log(log_path, header, step)
        checkpoint.start_jsonl_log(out_dir / "eval_log.jsonl", step)
    budget = tc.time_budget_min * 60.0
    scale = float(np.mean([t.scale for t in tasks]))
    last_ckpt, last_eval = elapsed, elapsed
    if step == 0:
        log_eval()
    # the bar counts seconds of training time; its float count is shown whole
    bar = tqdm(total=round(budget), initial=round(elapsed), desc="stand-in", unit="s",
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total_fmt} s [{elapsed}<{remaining}{postfix}]",
               disable=not (progress and dist.main))
    try:
        while elapsed < budget:
            t0 = time.perf_counter()
            frac = elapsed / budget
            factor = _lr_factor(tc, step, frac)
            for group, peak in zip(opt.param_groups, peaks):
                group["lr"] = peak * factor
            lr = tc.lr * factor
            b = make_batch(tasks, rng, local_batch, tc.p_identity, tc.p_swap, tc.p_rotation, tc.r_rotation_deg,
                           with_depth=with_depth)
            x = to_input(torch, b.images)
            if tc.photometric_jitter:
                x = photometric_jitter(torch, x, rng)
            pasted = paste_occluders(x, rng, tc.p_occluder, np.where(b.swapped, 0, 1))
            if corr:
                eps_f = None if tc.eps_flow_px is None else _anneal(tc.eps_flow_px, frac / tc.anneal_fraction)
                label, visible = corr_train.batch_labels(tasks, anchors, b, pasted)
                uv, logits = corr_train.read_correspondences(model, x.to(device, non_blocking=True))
                loss, terms = correspondence_loss(uv, logits, torch.from_numpy(label).to(device),
                                                  torch.from_numpy(visible).to(device), positions, model.patch_size,
                                                  grid_hw, tc.huber_px, eps_f, tc.ce_weight)
            else:
                eps_p = _anneal(tc.eps_point_mm, frac / tc.anneal_fraction)
                eps_r = _anneal(tc.eps_rot_deg, frac / tc.anneal_fraction)
                out = pose_step(x.to(device, non_blocking=True))
                enc = (out[0] if with_depth else out)[:, 1]
                labels = (torch.from_numpy(a).to(device, non_blocking=True) for a in (b.swapped, b.R, b.t, b.points))
                loss, terms = stand_in_loss(enc, *labels, eps_p / 1000.0 / scale, math.radians(eps_r),
                                            tc.rot_weight, tc.qnorm_weight)
                if with_depth:  # the dense auxiliary loss; a pasted box is not the scene, so its pixels carry no label
                    b.depth[pasted] = 0.0
                    terms["depth"] = depth_loss(out[1], torch.from_numpy(b.depth).to(device))
                    loss = loss + tc.depth_weight * terms["depth"]
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if tc.grad_clip is not None:
                torch.nn.utils.clip_grad_norm_(trained, tc.grad_clip)
            opt.step()
            step += 1
            if device.type == "cuda":  # the step's kernels are queued: its time is when they are done
                torch.cuda.synchronize(device)
            dt = time.perf_counter() - t0
            if dist.enabled:  # every rank takes the slowest rank's time: the same schedule and the same stop
                slowest = torch.tensor([dt], dtype=torch.float64)
                torch.distributed.all_reduce(slowest, op=torch.distributed.ReduceOp.MAX)
                dt = float(slowest)
            elapsed += dt
            bar.update(min(dt, max(0.0, bar.total - bar.n)))  # the last step overshoots the budget
            bar.set_postfix(loss=f"{loss.item():.3f}", step=step)
            if not dist.main:
                continue
            with open(log_path, "a") as f:
                if corr:
                    f.write(f"{step},{elapsed:.1f},{lr:.3e},{eps_f if eps_f is not None else 0.0:.4f},"
                            f"{loss.item():.5f},{terms['flow'].item():.5f},{terms['ce'].item():.5f},"
                            f"{terms['epe'].item():.4f}\n")
                else:
                    f.write(f"{step},{elapsed:.1f},{lr:.3e},{eps_p:.4f},{eps_r:.4f},{loss.item():.5f},"
                            f"{terms['point'].item():.5f},{terms['rot'].item():.5f},{terms['qnorm'].item():.5f},"
                            f"{terms['depth'].item() if with_depth else 0.0:.5f}\n")
            if elapsed - last_ckpt >= tc.checkpoint_minutes * 60:
                save_checkpoint()
                last_ckpt = elapsed
            if elapsed - last_eval >= tc.eval_minutes * 60:
                r = log_eval()
                epe = f"EPE {r['epe_px_median']:.2f} / {r['epe_px_p90']:.2f} px (median / p90), " if corr else ""
                bar.write(f"step {step} ({elapsed / 60:.1f} min): {epe}t rel by bin {np.round(r['t_rel_by_bin'], 2)}, "
                          f"r rel by bin {np.round(r['r_rel_by_bin'], 2)}")
                last_eval = elapsed
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: keep the steps made since the last checkpoint
        if dist.main and not dist.enabled:  # DDP ranks may stand at different steps: they keep the last one
            save_checkpoint()
            bar.write(f"interrupted at step {step}: checkpoint saved; the same command resumes")
        raise
    bar.close()
    for rig in rigs:
        rig.close()
    ddp = _rank_spread(torch, model, dist) if dist.enabled else None
    save_checkpoint()
    if not dist.main:
        return {"steps": step, "rank": dist.rank, "ddp": ddp}
    final = log_eval()
    if not corr:  # the correspondences are read anchor-first only
        final["symmetric"] = evaluate(torch, model, val, tc.eval_views, symmetric=True)
    weights = out_dir / "model.safetensors"
    checkpoint.write_weights(model.state_dict(), weights, tc.preset, step)
    summary = {"steps": step, "train_minutes": elapsed / 60.0, "pairs_seen": step * tc.batch_size,
               "train_views": sum(len(t) for t in tasks), "objective": tc.objective,
               "held_out": final, "weights": weights.name, "ddp": ddp}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
