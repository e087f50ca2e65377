"""Camera-head + hand–eye fine-tuning (paper Sec. III-D), single process or DDP under torchrun.

The aggregator is frozen (eval mode, no gradients) unless ``train.trainable`` is ``model`` (beyond the paper:
then it is trained too, at ``train.lr_model``); the camera head and a learned ``T_e_c`` (``HandEye``) are
trained so that ``T_e_c T_c_c0 T_e_c^-1`` (eq:cam_to_ee) matches the label ``T_ei_e0`` (eq:gt_delta) under
``L = lambda_t L_t + lambda_R L_R``.

Determinism and DDP: the pairs and augmentation parameters of an epoch are drawn from
``numpy.random.default_rng([seed, epoch])`` for the whole global batch on every rank; rank r takes slice r of
each batch. DDP averages the per-rank mean gradients, which is the global-batch mean, so N processes follow the
single-process run up to float reduction order. The same seeding makes a resumed run continue exactly as an
uninterrupted one.

What is cached (``train.cache_tokens``): the frozen aggregator's output (camera+register tokens of the last
layer, all the camera head reads) depends jointly on both images of a pair (inter-frame attention) and on the
pixels. Held-out pairs are fixed and never augmented, so their tokens are computed once and each validation is
head-only. Training pairs are cached only when augmentation is off (then a pair's tokens never change); with
augmentation on, every step must run the aggregator on freshly augmented images. A trained aggregator
(``trainable: model``) caches nothing: its tokens change with every step.

Anchored readings (the estimator's ``anchored: true``): the loop reads every image against the anchor A, so
the fine-tune trains what it uses. Each pair (reference R, current C) becomes the two sequences (A, C) and
(A, R), read by the head and composed, ``T_C_R = T_C_A inv(T_R_A)``, before the hand–eye and the loss. The
anchor is one more image of the store (never augmented); the tokens of (A, X) are cached per image X where
the pairs above allow, so a fixed reference costs one sequence, not one per pair.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import time
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from vgmvs import se3
from vgmvs.resources import input_digests
from vgmvs_adapters import augment as aug
from vgmvs_adapters.finetune_config import FinetuneConfig
from vgmvs_adapters.losses import (
    HandEye,
    camera_to_ee,
    compose_inverse,
    matrix_to_quat,
    pose_enc_to_q_t,
    pose_errors,
    pose_loss,
    relative_pose_loss,
)
from vgmvs_adapters.pairs import (
    KIND_ID,
    KIND_RAND,
    Pairs,
    camera_label,
    sample_pairs,
    split_indices,
    true_reference_pairs,
)
from vgmvs_adapters.umeyama import fit_scale_only

ARTIFACT_FORMAT = "vgmvs-finetune/1"
CSV_FIELDS = ["epoch", "step", "lr", "loss", "loss_t", "loss_R", "val_t_mm_mean", "val_t_mm_median",
              "val_R_deg_mean", "val_R_deg_median", "T_e_c_x", "T_e_c_y", "T_e_c_z", "T_e_c_qx", "T_e_c_qy",
              "T_e_c_qz", "T_e_c_qw", "T_e_c_err_mm", "T_e_c_err_deg", "pairs", "pairs_per_s", "t_data_s",
              "t_aggregator_s", "t_head_s", "wall_s"]


# ----------------------------------------------------------------------------------------------- distributed
@dataclass
class Dist:
    rank: int = 0
    world: int = 1
    local_rank: int = 0
    enabled: bool = False

    @property
    def main(self) -> bool:
        return self.rank == 0

    def barrier(self) -> None:
        if self.enabled:
            torch.distributed.barrier()


def init_distributed(backend: str = "auto") -> Dist:
    """Join the process group when launched by torchrun (WORLD_SIZE > 1); a plain process otherwise."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Dist()
    import torch.distributed as td

    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    if backend == "auto":
        backend = "nccl" if torch.cuda.is_available() else "gloo"
    if backend == "nccl":
        torch.cuda.set_device(local)
    if not td.is_initialized():
        td.init_process_group(backend=backend)
    return Dist(rank=rank, world=world, local_rank=local, enabled=True)


def _gather_objects(dist: Dist, obj: Any) -> list[Any]:
    if not dist.enabled:
        return [obj]
    out: list[Any] = [None] * dist.world
    torch.distributed.all_gather_object(out, obj)
    return out


# ----------------------------------------------------------------------------------------------- images
class ImageStore:
    """Every dataset image at the model's input size, uint8 [N, 3, h, w] on the training device.

    Images are resized once with the estimator's own ``preprocess`` (so training sees what inference sees, up to
    the uint8 rounding of resized images) and kept in memory: N * 3 * h * w bytes.
    """

    def __init__(self, dataset, estimator, device: torch.device, progress: bool = False,
                 extra: list[np.ndarray] = ()) -> None:
        """``extra``: more images (uint8 RGB) stored after the dataset's, at indices len(dataset), ..."""
        first = dataset.image(0)
        self.hw = tuple(estimator.target_hw(first.shape[:2])) if hasattr(estimator, "target_hw") else first.shape[:2]
        it = range(len(dataset) + len(extra))
        if progress:
            from tqdm import tqdm

            it = tqdm(it, desc="loading images", unit="img", leave=False)
        imgs = []
        for i in it:
            rgb = first if i == 0 else dataset.image(i) if i < len(dataset) else extra[i - len(dataset)]
            x = estimator.preprocess(rgb, self.hw)[0] if hasattr(estimator, "preprocess") else \
                torch.from_numpy(rgb).permute(2, 0, 1).float() / 255.0
            imgs.append((x * 255.0).round().clamp(0, 255).to(torch.uint8).cpu())
        self.images = torch.stack(imgs).to(device)

    def pairs(self, ref: np.ndarray, cur: np.ndarray) -> Tensor:
        """float [b, 2, 3, h, w] in [0, 1] (frame 0 = reference)."""
        idx = torch.as_tensor(np.stack([ref, cur], 1), device=self.images.device)
        return self.images[idx].float() / 255.0


# ----------------------------------------------------------------------------------------------- model parts
class Trainable(nn.Module):
    """What is optimised: the camera head and the hand–eye, and the aggregator when one is given
    (``trainable: model``; ``forward`` then takes image pairs instead of tokens). DDP wraps this module only."""

    def __init__(self, camera_head: nn.Module, hand_eye: HandEye, aggregator: nn.Module | None = None,
                 image_hw: tuple[int, int] | None = None) -> None:
        super().__init__()
        self.head = camera_head
        self.hand_eye = hand_eye
        self.aggregator = aggregator
        self.image_hw = image_hw  # set: ``forward`` takes the frozen patch embedding's tokens (trainable: attention)
        # the head's translation times exp(log_scale) (train.translation_scale: fit); stays 0 otherwise
        self.log_scale = nn.Parameter(torch.zeros((), dtype=torch.float32), requires_grad=False)

    def forward(self, tokens: list[Tensor | None] | Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        if isinstance(tokens, Tensor) and self.image_hw is not None:  # patch tokens [B, 2, h*w, C]
            tokens = self.aggregator.forward_from_patches(tokens, self.image_hw, pose_only=True)
        elif isinstance(tokens, Tensor):  # image pairs [B, 2, 3, h, w]: the trained aggregator's pose-only pass
            tokens = self.aggregator(tokens, pose_only=True)
        enc = self.head(tokens)
        q_ec, t_ec = self.hand_eye()
        return enc, q_ec, t_ec, self.log_scale.exp()


def lr_factor(step: int, warmup_steps: int, total_steps: int, floor: float) -> float:
    """Linear warm-up from 0 over ``warmup_steps``, then cosine from 1 to ``floor`` at ``total_steps``."""
    if warmup_steps > 0 and step < warmup_steps:
        return (step + 1) / warmup_steps
    span = max(1, total_steps - warmup_steps)
    progress = min(1.0, (step - warmup_steps) / span)
    return floor + (1.0 - floor) * 0.5 * (1.0 + math.cos(math.pi * progress))


def _labels(pairs: Pairs, device: torch.device) -> tuple[Tensor, Tensor]:
    L = torch.as_tensor(pairs.label, dtype=torch.float64)
    q = matrix_to_quat(L[:, :3, :3]) if len(pairs) else torch.zeros(0, 4, dtype=torch.float64)
    return q.float().to(device), L[:, :3, 3].float().to(device)


def _fingerprint(cfg: FinetuneConfig, dataset, estimator_info: dict[str, Any]) -> str:
    train = cfg.train.model_dump(mode="json")
    for k in ("stop_after", "progress", "rerun", "threads", "backend"):
        train.pop(k, None)
    if isinstance(cfg.train.T_e_c_init, str) and cfg.train.T_e_c_init not in ("identity", "nominal"):
        train["T_e_c_init"] = _initial_T_e_c(cfg, np.eye(4)).tolist()  # the file's content, not its path
    doc = {"train": train, "augment": cfg.augment.model_dump(mode="json"), "dataset": str(Path(dataset.path).resolve()),
           "n_images": len(dataset), "estimator": estimator_info}
    # the content of the files the estimator reads (its checkpoint), not only their paths: a checkpoint
    # overwritten in place must not resume (or re-export) the run fine-tuned from the old weights
    estimator_files = input_digests(estimator_info)
    if estimator_files:
        doc["estimator_files"] = estimator_files
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def _initial_T_e_c(cfg: FinetuneConfig, T_e_c_calibrated: np.ndarray) -> np.ndarray:
    init = cfg.train.T_e_c_init
    if init == "identity":
        return np.eye(4)
    if init == "nominal":
        return np.asarray(T_e_c_calibrated, dtype=np.float64)
    if isinstance(init, str):  # a `vgmvs calibrate hand-eye` result
        from vgmvs.calibration.procedure import load_hand_eye

        return load_hand_eye(init, "train.T_e_c_init")
    return se3.check_pose(np.asarray(init, dtype=np.float64), "train.T_e_c_init")


# ----------------------------------------------------------------------------------------------- trainer
class Trainer:
    """One fine-tuning run; ``run()`` returns the summary dict (also stored in the artifact)."""

    def __init__(self, cfg: FinetuneConfig, estimator, dataset, T_e_c_calibrated: np.ndarray, out: Path,
                 work_dir: Path, *, resume: bool, dist: Dist, provenance: dict[str, Any] | None = None) -> None:
        model = getattr(estimator, "model", None)
        if model is None or not hasattr(model, "camera_head") or not hasattr(model, "aggregate"):
            raise ValueError(f"the finetune adapter trains VGGT-style models: estimator {type(estimator).__name__} "
                             "has no .model with .aggregate and .camera_head (use estimator type vggt_omega or vggt)")
        self.cfg, self.tc = cfg, cfg.train
        self.estimator, self.model, self.dataset = estimator, model, dataset
        self.out, self.work = Path(out), Path(work_dir)
        self.dist, self.resume = dist, resume
        self.provenance = provenance or {}
        self.device = next(model.parameters()).device
        self.T_e_c_calibrated = np.asarray(T_e_c_calibrated, dtype=np.float64)
        self.compose = bool(getattr(getattr(estimator, "config", None), "compose_with_reference", False))
        if self.tc.batch_size % dist.world:
            raise ValueError(f"train.batch_size {self.tc.batch_size} is not divisible by the {dist.world} processes")
        self.b_local = self.tc.batch_size // dist.world

        # trainable head (float32) + hand–eye; the aggregator frozen unless trainable: model (all of it) or
        # attention (all but the patch embedding, whose per-image tokens are then computed once)
        self.train_aggregator = self.tc.trainable in ("model", "attention")
        self.frozen_patches = self.tc.trainable == "attention"
        model.eval()
        for p in model.parameters():
            p.requires_grad_(False)
        model.camera_head.float()
        for p in model.camera_head.parameters():
            p.requires_grad_(True)
        if self.train_aggregator:
            model.aggregator.float()
            for name, p in model.aggregator.named_parameters():
                p.requires_grad_(not (self.frozen_patches and name.startswith("patch_embed.")))
        self.T_e_c_init = _initial_T_e_c(cfg, self.T_e_c_calibrated)
        hand_eye = HandEye(torch.as_tensor(self.T_e_c_init)).to(self.device)
        hand_eye.rotvec.requires_grad_(self.tc.learn_hand_eye)
        hand_eye.dt.requires_grad_(self.tc.learn_hand_eye)
        self.trainable = Trainable(model.camera_head, hand_eye, model.aggregator if self.train_aggregator else None)
        self.patches: Tensor | None = None  # trainable: attention, no augmentation: every stored image's patch tokens
        self.ddp = self.trainable
        if dist.enabled:
            from torch.nn.parallel import DistributedDataParallel

            self.ddp = DistributedDataParallel(self.trainable, device_ids=[self.device.index]
                                               if self.device.type == "cuda" else None)
        groups = [{"params": list(model.camera_head.parameters()), "lr": self.tc.lr,
                   "weight_decay": self.tc.weight_decay}]
        if self.train_aggregator:
            groups.append({"params": [p for p in model.aggregator.parameters() if p.requires_grad],
                           "lr": self.tc.lr_model, "weight_decay": self.tc.weight_decay})
        if self.tc.learn_hand_eye:
            groups.append({"params": [hand_eye.rotvec, hand_eye.dt], "lr": self.tc.lr_hand_eye, "weight_decay": 0.0})
        if self.tc.translation_scale == "fit":
            self.trainable.log_scale.requires_grad_(True)
            groups.append({"params": [self.trainable.log_scale], "lr": self.tc.lr_hand_eye, "weight_decay": 0.0})
        self.opt = torch.optim.AdamW(groups)

        # data
        self.split = split_indices(len(dataset), dataset.reference_index, self.tc.val_fraction, self.tc.val_block,
                                   self.tc.seed)
        self.steps = self.tc.steps_per_epoch or max(1, len(self.split.train) // self.tc.batch_size)
        total, warm = self.tc.epochs * self.steps, int(round(self.tc.warmup_epochs * self.steps))
        floor = self.tc.lr_min / self.tc.lr
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lambda s: lr_factor(s, warm, total, floor))
        # anchored readings: the anchor is the store's last image; pairs (R, C) are read as (A, C) and (A, R)
        self.anchor = getattr(estimator, "anchor", None)
        self.anchor_index = len(dataset) if self.anchor is not None else None
        if self.anchor is not None:
            from vgmvs_adapters.pairs import dataset_frame

            self.anchor.check_camera(dataset_frame(dataset, dataset.reference_index), "the dataset")
        self.store = ImageStore(dataset, estimator, self.device, progress=self.tc.progress and dist.main,
                                extra=[self.anchor.rgb] if self.anchor is not None else [])
        self.cache_train = self.tc.cache_tokens and not cfg.augment.enabled and not self.train_aggregator
        if self.frozen_patches:
            self.trainable.image_hw = tuple(self.store.hw)
            if not cfg.augment.enabled:
                self.patches = self._embed_stored()
        self._train_cache: dict[tuple[int, int], Tensor] = {}
        self.estimator_info = self.provenance.get("estimator", {"class": type(estimator).__name__})
        self.fingerprint = _fingerprint(cfg, dataset, self.estimator_info)
        self.scale_init: float | None = None  # translation_scale: fit — the scale training started from
        self.rec = None

    # -- helpers -----------------------------------------------------------------------------------------
    def _autocast(self):
        ac = getattr(self.estimator, "_autocast", None)
        return ac() if callable(ac) else nullcontext()

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

    def _aggregate(self, images: Tensor) -> list[Tensor | None]:
        with torch.no_grad(), self._autocast():
            tokens = self.model.aggregate(images, pose_only=True)
        return [None if t is None else t.detach() for t in tokens]

    def _tokens_for(self, ref: np.ndarray, cur: np.ndarray, aug_params: np.ndarray | None) -> tuple[list, float]:
        """Aggregated tokens for the pairs (cached where allowed); returns (tokens, seconds spent on data)."""
        t0 = time.perf_counter()
        if self.cache_train:
            keys = list(zip(ref.tolist(), cur.tolist()))
            missing = [k for k in dict.fromkeys(keys) if k not in self._train_cache]
            t_data = 0.0
            if missing:
                imgs = self.store.pairs(np.array([k[0] for k in missing]), np.array([k[1] for k in missing]))
                t_data = time.perf_counter() - t0
                last = self._aggregate(imgs)[-1]
                room = self.tc.cache_max_pairs - len(self._train_cache)
                fresh = {k: last[j] for j, k in enumerate(missing)}
                for k in missing[: max(0, room)]:
                    self._train_cache[k] = fresh[k]
            else:
                fresh = {}
            last = torch.stack([self._train_cache[k] if k in self._train_cache else fresh[k] for k in keys])
            return [None] * (self.model.aggregator.depth - 1) + [last], t_data
        imgs = self._images(ref, cur, aug_params)
        self._sync()
        t_data = time.perf_counter() - t0
        return self._aggregate(imgs), t_data

    def _images(self, ref: np.ndarray, cur: np.ndarray, aug_params: np.ndarray | None) -> Tensor:
        """The pairs' images [b, 2, 3, h, w], augmented when ``aug_params`` is given."""
        imgs = self.store.pairs(ref, cur)
        if aug_params is None:
            return imgs
        b = imgs.shape[0]
        flat = imgs.reshape(b * 2, *imgs.shape[2:])
        params = aug_params.reshape(b * 2, -1).copy()
        if not self.cfg.augment.reference:
            params[0::2] = [1.0, 1.0, 1.0, 1.0, 0.0]  # identity parameters for the reference
        return aug.apply(flat, params).reshape(imgs.shape)

    def _against_anchor(self, ref: np.ndarray, cur: np.ndarray, aug_params: np.ndarray | None, dedupe: bool = False
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The sequences a pair batch is read as, and ``rows``: anchored, (A, C) for every pair, then (A, R)
        (``_camera_reading`` composes the two halves; the anchor is never augmented); ``rows[j]`` is the
        sequence that reading j of [C..., R...] comes from. ``dedupe`` reads each image once (without
        augmentation): the pairs of a batch mostly share their reference. Not anchored: (R, C), rows None."""
        if self.anchor_index is None:
            return ref, cur, aug_params, None
        second = np.concatenate([cur, ref])
        rows = np.arange(len(second))
        if dedupe and aug_params is None:
            second, rows = np.unique(second, return_inverse=True)
        first = np.full(len(second), self.anchor_index)
        if aug_params is None:
            return first, second, None, rows
        identity = np.broadcast_to(np.array([1.0, 1.0, 1.0, 1.0, 0.0]), (len(second), aug_params.shape[-1]))
        return first, second, np.stack([identity, np.concatenate([aug_params[:, 1], aug_params[:, 0]])], 1), rows

    def _camera_reading(self, enc: Tensor, rows: np.ndarray | None = None) -> tuple[Tensor, Tensor]:
        """(q, t) of each pair's T_c_c0 from the head's encodings: anchored, T_C_A inv(T_R_A) of the halves."""
        q, t = pose_enc_to_q_t(enc.float(), self.compose)
        if self.anchor_index is None:
            return q, t
        if rows is not None:
            index = torch.as_tensor(rows, device=q.device)
            q, t = q[index], t[index]
        b = q.shape[0] // 2
        return compose_inverse(q[:b], t[:b], q[b:], t[b:])

    def _step_inputs(self, ref: np.ndarray, cur: np.ndarray, aug_params: np.ndarray | None
                     ) -> tuple[Any, float, np.ndarray | None]:
        """What ``Trainable`` reads in a training step: images when it trains the aggregator, else tokens; and
        the rows of ``_against_anchor``."""
        ref, cur, aug_params, rows = self._against_anchor(ref, cur, aug_params, dedupe=True)
        if not self.train_aggregator:
            return (*self._tokens_for(ref, cur, aug_params), rows)
        t0 = time.perf_counter()
        if self.patches is not None:  # the frozen patch embedding's tokens of the stored images
            inputs = self.patches[torch.as_tensor(np.stack([ref, cur], 1), device=self.device)]
        else:
            inputs = self._images(ref, cur, aug_params)
            if self.frozen_patches:  # augmented images: their patch tokens now, without gradients
                with torch.no_grad():
                    emb = self.model.aggregator._embed(inputs)
                inputs = emb.view(inputs.shape[0], inputs.shape[1], *emb.shape[1:])
        self._sync()
        return inputs, time.perf_counter() - t0, rows

    def _embed_stored(self) -> Tensor:
        """The frozen patch embedding's tokens [N, h*w, C] of every stored image, computed once."""
        out = []
        with torch.no_grad():
            for k in range(0, len(self.store.images), 64):
                imgs = self.store.images[k : k + 64].float()[:, None] / 255.0
                out.append(self.model.aggregator._embed(imgs).float())
        return torch.cat(out)

    def _predict(self, module: nn.Module, tokens: list, rows: np.ndarray | None = None) -> tuple[Tensor, Tensor]:
        enc, q_ec, t_ec, scale = module(tokens)
        q_cc0, t_cc0 = self._camera_reading(enc, rows)
        return camera_to_ee(q_cc0, scale * t_cc0, q_ec, t_ec)

    def _fit_translation_scale(self) -> float:
        """The scale-only fit (as the sim3 adapter's) of the initial head's camera-frame translations on the
        training images' true-reference pairs, against the labels in the camera frame of the initial hand–eye."""
        pairs = true_reference_pairs(self.dataset, self.split.train)
        preds = []
        with torch.no_grad():
            for k in range(0, len(pairs), max(1, self.b_local)):
                p = pairs.take(slice(k, k + max(1, self.b_local)))
                tokens, _ = self._tokens_for(*self._against_anchor(p.ref, p.cur, None)[:3])
                enc = self.trainable.head(tokens)
                preds.append(self._camera_reading(enc)[1].double().cpu().numpy())
        t_true = camera_label(pairs.label, self.T_e_c_init)[:, :3, 3]
        s = fit_scale_only(np.concatenate(preds), t_true)
        if not s > 0:
            raise ValueError(f"train.translation_scale: fit: the initial head's translations do not follow the "
                             f"labels (scale-only fit s = {s:.3g}); it needs a pre-trained head, else use 'none'")
        return s

    # -- validation ---------------------------------------------------------------------------------------
    def _prepare_val(self) -> None:
        mine = self.split.val[self.dist.rank :: self.dist.world]
        self.val_pairs = true_reference_pairs(self.dataset, mine)
        self.val_q, self.val_t = _labels(self.val_pairs, self.device)
        self.val_batches = [slice(k, k + max(1, self.b_local)) for k in range(0, len(mine), max(1, self.b_local))]
        self.val_tokens: list[Tensor] = []
        if not self.train_aggregator:  # a frozen aggregator: the held-out tokens once
            self.val_tokens = [self._val_tokens(sel) for sel in self.val_batches]

    def _val_tokens(self, sel: slice) -> Tensor:
        ref, cur, _, _ = self._against_anchor(self.val_pairs.ref[sel], self.val_pairs.cur[sel], None)
        return self._aggregate(self.store.pairs(ref, cur))[-1]

    def validate(self) -> dict[str, float | None]:
        e_t_all, e_R_all = [], []
        self.trainable.eval()
        with torch.no_grad():
            k = 0
            batches = self.val_tokens or (self._val_tokens(sel) for sel in self.val_batches)
            for last in batches:
                n = last.shape[0] // (1 if self.anchor_index is None else 2)  # anchored: two sequences a pair
                q, t = self._predict(self.trainable, [None] * (self.model.aggregator.depth - 1) + [last])
                e_t, e_R = pose_errors(q, t, self.val_q[k : k + n], self.val_t[k : k + n])
                e_t_all.append(e_t.cpu().numpy())
                e_R_all.append(e_R.cpu().numpy())
                k += n
        self.trainable.train()
        mine = (np.concatenate(e_t_all) if e_t_all else np.zeros(0),
                np.concatenate(e_R_all) if e_R_all else np.zeros(0))
        parts = _gather_objects(self.dist, mine)
        e_t = np.concatenate([p[0] for p in parts])
        e_R = np.concatenate([p[1] for p in parts])
        if e_t.size == 0:
            return {"val_t_mm_mean": None, "val_t_mm_median": None, "val_R_deg_mean": None, "val_R_deg_median": None}
        return {"val_t_mm_mean": float(e_t.mean()), "val_t_mm_median": float(np.median(e_t)),
                "val_R_deg_mean": float(e_R.mean()), "val_R_deg_median": float(np.median(e_R))}

    # -- checkpoints ----------------------------------------------------------------------------------------
    @property
    def ckpt_path(self) -> Path:
        return self.work / "checkpoint.pt"

    def _save_checkpoint(self, epoch: int) -> None:
        if not self.dist.main:
            return
        state = {"epoch": epoch, "fingerprint": self.fingerprint, "trainable": self.trainable.state_dict(),
                 "optimizer": self.opt.state_dict(), "scheduler": self.sched.state_dict(),
                 "scale_init": self.scale_init}
        tmp = self.ckpt_path.with_suffix(".tmp")
        torch.save(state, tmp)
        os.replace(tmp, self.ckpt_path)  # atomic: an interrupted save leaves the previous checkpoint

    def _load_checkpoint(self) -> int:
        """Epochs already done (0 when starting fresh)."""
        if not (self.resume and self.ckpt_path.is_file()):
            return 0
        state = torch.load(self.ckpt_path, map_location=self.device, weights_only=True)
        if state.get("fingerprint") != self.fingerprint:
            raise ValueError(f"{self.ckpt_path} was written by a run with another config, dataset or estimator "
                             f"checkpoint ({state.get('fingerprint')} != {self.fingerprint}); pass --no-resume to "
                             "start over or --work to use another folder")
        self.trainable.load_state_dict(state["trainable"])
        self.opt.load_state_dict(state["optimizer"])
        self.sched.load_state_dict(state["scheduler"])
        self.scale_init = state.get("scale_init")
        return int(state["epoch"])

    def _csv_rows(self, done: int) -> None:
        """Keep metrics.csv rows of finished epochs only (a crash may have left a row past the checkpoint)."""
        path = self.work / "metrics.csv"
        if not self.dist.main:
            return
        rows = []
        if path.exists() and done > 0:
            with open(path) as f:
                rows = [r for r in csv.DictReader(f) if int(r["epoch"]) <= done]
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
            w.writeheader()
            w.writerows(rows)

    def _log(self, row: dict[str, Any]) -> None:
        if not self.dist.main:
            return
        with open(self.work / "metrics.csv", "a", newline="") as f:
            csv.DictWriter(f, fieldnames=CSV_FIELDS).writerow({k: row.get(k, "") for k in CSV_FIELDS})
        if self.rec is not None:
            from vgmvs import recording as rec_

            rec_.set_time(self.rec, step=int(row["step"]), epoch=int(row["epoch"]))
            rec_.log_scalars(self.rec, "train", {k: row.get(k) for k in ("loss", "loss_t", "loss_R", "lr")
                                                  if row.get(k) not in ("", None)})
            rec_.log_scalars(self.rec, "val", {k: row.get(k) for k in ("val_t_mm_mean", "val_R_deg_mean")})

    def _T_e_c_row(self) -> dict[str, float]:
        T = self.trainable.hand_eye.matrix()
        p, q = se3.to_pos_quat_xyzw(T)
        row = {"T_e_c_x": p[0], "T_e_c_y": p[1], "T_e_c_z": p[2], "T_e_c_qx": q[0], "T_e_c_qy": q[1],
               "T_e_c_qz": q[2], "T_e_c_qw": q[3]}
        err = self._T_e_c_error(T)
        if err is not None:
            row["T_e_c_err_mm"], row["T_e_c_err_deg"] = err
        return row

    def _T_e_c_error(self, T: np.ndarray) -> tuple[float, float] | None:
        """Learned hand–eye against the true mount, when the dataset knows it (simulation: meta T_e_c_true)."""
        true = self.dataset.meta.get("T_e_c_true")
        if true is None:
            return None
        true = np.asarray(true, dtype=np.float64)
        return (float(np.linalg.norm(T[:3, 3] - true[:3, 3]) * 1000.0),
                float(math.degrees(se3.angle_between(T, true))))

    # -- the loop -----------------------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        tc, dist = self.tc, self.dist
        if dist.main:
            self.work.mkdir(parents=True, exist_ok=True)
        dist.barrier()
        done = self._load_checkpoint()
        self._csv_rows(done)
        if dist.main and tc.rerun:
            try:
                from vgmvs import recording as rec_

                self.rec = rec_.open_stream("vgmvs finetune", path=tc.rerun)
            except Exception as exc:  # logging must not stop a training
                print(f"warning: rerun logging disabled: {type(exc).__name__}: {exc}")
        self._prepare_val()
        if done == 0 and tc.translation_scale == "fit":  # every rank fits the same value (same pairs, same head)
            self.scale_init = self._fit_translation_scale()
            with torch.no_grad():
                self.trainable.log_scale.fill_(math.log(self.scale_init))
        if done == 0:
            val = self.validate()
            self._log({"epoch": 0, "step": 0, **val, **self._T_e_c_row()})
        self.trainable.train()
        d_max, th_max = tc.d_max_m, math.radians(tc.theta_max_deg)
        last: dict[str, Any] = {}
        ran = 0
        for epoch in range(done + 1, tc.epochs + 1):
            if tc.stop_after is not None and ran >= tc.stop_after:
                break
            rng = np.random.default_rng([tc.seed, epoch])
            n = self.steps * tc.batch_size
            pairs = sample_pairs(self.dataset, self.split.train, n, p_id=tc.p_id, p_rand=tc.p_rand, rng=rng,
                                 p_ref_id=tc.p_ref_id)
            params = aug.draw_params(self.cfg.augment, 2 * n, rng).reshape(n, 2, -1) \
                if self.cfg.augment.enabled else None
            q_lab, t_lab = _labels(pairs, self.device)
            sums = np.zeros(3)
            times = np.zeros(3)
            t_epoch = time.perf_counter()
            bar = range(self.steps)
            if tc.progress and dist.main:
                from tqdm import tqdm

                bar = tqdm(bar, desc=f"epoch {epoch}/{tc.epochs}", unit="step", leave=False)
            for step in bar:
                lo = step * tc.batch_size + dist.rank * self.b_local
                sel = slice(lo, lo + self.b_local)
                p = pairs.take(sel)
                t0 = time.perf_counter()
                tokens, t_data, rows = self._step_inputs(p.ref, p.cur, None if params is None else params[sel])
                self._sync()
                t1 = time.perf_counter()
                q_e, t_e = self._predict(self.ddp, tokens, rows)
                if tc.loss == "relative":
                    loss, L_t, L_R = relative_pose_loss(q_e, t_e, q_lab[sel], t_lab[sel], lambda_t=tc.lambda_t,
                                                        lambda_R=tc.lambda_R, eps_t=tc.relative_eps_mm / 1000.0,
                                                        eps_R=math.radians(tc.relative_eps_deg))
                else:
                    loss, L_t, L_R = pose_loss(q_e, t_e, q_lab[sel], t_lab[sel], lambda_t=tc.lambda_t,
                                               lambda_R=tc.lambda_R, d_max=d_max, theta_max=th_max)
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                if tc.grad_clip is not None:
                    torch.nn.utils.clip_grad_norm_(self.trainable.parameters(), tc.grad_clip)
                self.opt.step()
                self.sched.step()
                self._sync()
                t2 = time.perf_counter()
                times += (t_data, (t1 - t0) - t_data, t2 - t1)
                sums += (loss.item(), L_t.item(), L_R.item())
                if hasattr(bar, "set_postfix"):
                    bar.set_postfix(loss=f"{sums[0] / (step + 1):.4g}")
            wall = time.perf_counter() - t_epoch
            stats = torch.tensor(np.r_[sums, times], dtype=torch.float64)
            if dist.enabled:
                torch.distributed.all_reduce(stats)
                stats /= dist.world
            sums, times = stats[:3].numpy() / self.steps, stats[3:].numpy()
            val = self.validate()
            self._save_checkpoint(epoch)
            row = {"epoch": epoch, "step": epoch * self.steps, "lr": self.sched.get_last_lr()[0],
                   "loss": sums[0], "loss_t": sums[1], "loss_R": sums[2], **val, **self._T_e_c_row(),
                   "pairs": n, "pairs_per_s": n / wall, "t_data_s": times[0], "t_aggregator_s": times[1],
                   "t_head_s": times[2], "wall_s": wall}
            self._log(row)
            last = row
            ran += 1
            if dist.main:
                kinds = np.bincount(pairs.kind, minlength=3)
                vt = "n/a" if val["val_t_mm_mean"] is None else f"{val['val_t_mm_mean']:.2f} mm"
                vr = "n/a" if val["val_R_deg_mean"] is None else f"{val['val_R_deg_mean']:.3f} deg"
                print(f"epoch {epoch}/{tc.epochs}: loss {sums[0]:.4g} (t {sums[1]:.3g}, R {sums[2]:.3g}), "
                      f"held-out {vt}, {vr}; {n / wall:.1f} pairs/s; pairs true/id/rand "
                      f"{kinds[0]}/{kinds[KIND_ID]}/{kinds[KIND_RAND]}", flush=True)
            dist.barrier()
        finished = (done + ran) >= tc.epochs
        summary = self._finish(finished, done + ran, last)
        if self.rec is not None:
            from vgmvs import recording as rec_

            rec_.close_stream(self.rec)
        return summary

    def _rank_divergence(self) -> float:
        """Largest difference of any trained parameter between this run's ranks (0 when DDP works)."""
        if not self.dist.enabled:
            return 0.0
        flat = torch.cat([p.detach().float().reshape(-1) for p in self.trainable.parameters()]).cpu()
        if self.device.type == "cuda":
            flat = flat.to(self.device)
        parts = [torch.empty_like(flat) for _ in range(self.dist.world)]
        torch.distributed.all_gather(parts, flat)
        return float(max((p - parts[0]).abs().max() for p in parts))

    def _finish(self, finished: bool, epochs_done: int, last: dict[str, Any]) -> dict[str, Any]:
        divergence = self._rank_divergence()
        T_e_c = self.trainable.hand_eye.matrix()
        summary = {
            "format": ARTIFACT_FORMAT,
            "finished": finished,
            "epochs_done": epochs_done,
            "T_e_c": T_e_c.tolist(),
            "T_e_c_init": self.T_e_c_init.tolist(),
            "T_e_c_calibrated": self.T_e_c_calibrated.tolist(),
            "translation_scale": float(self.trainable.log_scale.detach().exp()),
            "translation_scale_init": self.scale_init,
            "T_e_c_error_to_true": (None if (e := self._T_e_c_error(T_e_c)) is None
                                    else {"translation_mm": e[0], "rotation_deg": e[1]}),
            "val": {k: last.get(k) for k in ("val_t_mm_mean", "val_t_mm_median", "val_R_deg_mean",
                                             "val_R_deg_median")},
            "throughput_pairs_per_s": last.get("pairs_per_s"),
            "train": self.tc.model_dump(mode="json"),
            "augment": self.cfg.augment.model_dump(mode="json"),
            "estimator": self.estimator_info,
            "compose_with_reference": self.compose,
            "anchored": None if self.anchor is None else self.anchor.name,  # the anchor the readings were against
            "input_hw": list(self.store.hw),
            "dataset": {"path": str(Path(self.dataset.path).resolve()), "n_images": len(self.dataset),
                        "reference_index": self.dataset.reference_index, "n_train": int(len(self.split.train)),
                        "n_val": int(len(self.split.val))},
            "ddp": {"world_size": self.dist.world, "max_abs_diff_across_ranks": divergence},
            "work_dir": str(self.work.resolve()),
            **{k: v for k, v in self.provenance.items() if k not in ("estimator",)},
        }
        if self.dist.main:
            if finished:
                from vgmvs_vggt.checkpoint import save_camera_head

                save_camera_head(self.model, self.out, extra=summary, with_aggregator=self.train_aggregator)
            (self.work / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        self.dist.barrier()
        return summary
