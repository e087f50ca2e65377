"""Pre-training loop: pairs of views of random scenes -> the pose of the reference in the current camera.

Target per pair (reference r first, current c second, as the estimator feeds them): the pose encoding of
``T_c_r = inv(T_w_c) @ T_w_r`` with its translation divided by the reference view's scene scale (mean
distance of its visible points, VGGT's normalisation), so the model is right only up to scale. Frame 0's
target is the identity. Checkpoints (model, optimiser, step, RNG) are written atomically every
``checkpoint_every`` steps; rerunning the same command resumes from the last one.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from vgmvs import se3
from vgmvs_pretrain import checkpoint
from vgmvs_pretrain.config import PretrainConfig, dump


class PairData:
    """All shards in memory (uint8) and a sampler of (reference, current) view pairs with labels."""

    def __init__(self, shards: list[Path]) -> None:
        if not shards:
            raise FileNotFoundError("no pre-training shards found; generate them with `vgmvs pretrain data`")
        images, poses, scales, K, hw = [], [], [], None, None
        for path in shards:
            with np.load(path) as z:
                images.append(z["images"])
                poses.append(z["T_w_c"])
                scales.append(z["scale"])
                K, hw = z["K"], z["render_hw"]
        self.images = np.stack(images)  # (N, V, h, w, 3)
        self.T_w_c = np.stack(poses)  # (N, V, 4, 4)
        self.scale = np.stack(scales)  # (N, V)
        self.K_render = K
        self.n_scenes, self.n_views = self.images.shape[:2]
        # the fields of view of the rendered camera (a resize keeps them)
        self.fov_h = 2 * math.atan(hw[0] / 2 / K[1, 1])
        self.fov_w = 2 * math.atan(hw[1] / 2 / K[0, 0])

    def label(self, s: int, r: int, c: int) -> np.ndarray:
        """(2, 9) pose encodings: frame 0 identity, frame 1 the normalised T_c_r."""
        T_c_r = se3.inv(self.T_w_c[s, c]) @ self.T_w_c[s, r]
        t = T_c_r[:3, 3] / self.scale[s, r]
        q = se3.matrix_to_quat_xyzw(T_c_r[:3, :3])
        fov = [self.fov_h, self.fov_w]
        return np.array([[0, 0, 0, 0, 0, 0, 1, *fov], [*t, *q, *fov]], dtype=np.float32)

    def sample(self, rng: np.random.Generator, batch: int, p_anchor: float, p_identity: float):
        """images (B, 2, h, w, 3) uint8 and labels (B, 2, 9)."""
        scenes = rng.integers(0, self.n_scenes, batch)
        refs, curs = [], []
        for _ in range(batch):
            u = rng.random()
            if u < p_identity:
                r = c = int(rng.integers(0, self.n_views))
            elif u < p_identity + p_anchor:
                r, c = 0, int(rng.integers(1, self.n_views))
            else:
                r, c = (int(v) for v in rng.choice(self.n_views, 2, replace=False))
            refs.append(r)
            curs.append(c)
        imgs = np.stack([self.images[s, [r, c]] for s, r, c in zip(scenes, refs, curs)])
        labels = np.stack([self.label(s, r, c) for s, r, c in zip(scenes, refs, curs)])
        return imgs, labels

    def all_anchor_pairs(self):
        """Every (anchor, other view) pair once: the held-out evaluation set."""
        for s in range(self.n_scenes):
            for c in range(1, self.n_views):
                yield s, 0, c


def photometric_jitter(torch, x, rng: np.random.Generator):
    """Independent small brightness / contrast changes per image (x: (B, S, 3, h, w) in [0, 1])."""
    B, S = x.shape[:2]
    gain = torch.from_numpy(rng.uniform(0.85, 1.15, (B, S, 1, 1, 1)).astype(np.float32))
    bias = torch.from_numpy(rng.uniform(-0.05, 0.05, (B, S, 1, 1, 1)).astype(np.float32))
    mean = x.mean(dim=(2, 3, 4), keepdim=True)
    return ((x - mean) * gain + mean + bias).clamp(0, 1)


def pose_loss(torch, pred, target, cfg):
    """L1 on normalised t, sign-invariant L1 on the unit quaternion, L1 on the fovs; per-term means."""
    t = (pred[..., :3] - target[..., :3]).abs().sum(-1)
    q_pred = pred[..., 3:7] / pred[..., 3:7].norm(dim=-1, keepdim=True).clamp_min(1e-6)
    q = torch.minimum((q_pred - target[..., 3:7]).abs().sum(-1), (q_pred + target[..., 3:7]).abs().sum(-1))
    fov = (pred[..., 7:] - target[..., 7:]).abs().sum(-1)
    terms = {"t": t.mean(), "q": q.mean(), "fov": fov.mean()}
    total = cfg.loss_t_weight * terms["t"] + cfg.loss_q_weight * terms["q"] + cfg.loss_fov_weight * terms["fov"]
    return total, terms


def pair_errors(enc_pred: np.ndarray, enc_true: np.ndarray) -> tuple[float, float]:
    """(rotation error deg, translation-direction error deg) of frame 1 between two pose encodings."""
    from vgmvs_vggt import pose_encoding_to_T_c_c0

    T_p = pose_encoding_to_T_c_c0(enc_pred)
    T_t = pose_encoding_to_T_c_c0(enc_true)
    rot = math.degrees(se3.angle_between(T_p, T_t))
    a, b = T_p[:3, 3], T_t[:3, 3]
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    direction = math.degrees(math.acos(np.clip(a @ b / (na * nb), -1, 1))) if na > 1e-9 and nb > 1e-9 else float("nan")
    return rot, direction


def evaluate(torch, model, data: PairData, batch: int = 32, limit: int | None = None) -> dict[str, float]:
    """Median / p90 rotation and translation-direction errors over the anchor pairs of ``data``."""
    pairs = list(data.all_anchor_pairs())[:limit]
    rot, direc, near_t = [], [], []
    true_rot, true_t = [], []  # for the trivial baselines: "no rotation" and "one constant direction"
    model.eval()
    with torch.inference_mode():
        for i in range(0, len(pairs), batch):
            chunk = pairs[i:i + batch]
            imgs = np.stack([data.images[s, [r, c]] for s, r, c in chunk])
            labels = np.stack([data.label(s, r, c) for s, r, c in chunk])
            x = torch.from_numpy(imgs).permute(0, 1, 4, 2, 3).float() / 255.0
            enc = model.predict_pose_enc(model.aggregate(x, pose_only=True)).numpy()
            for e, lab in zip(enc, labels):
                true_rot.append(math.degrees(2 * math.acos(min(1.0, abs(float(lab[1, 6]))))))
                true_t.append(lab[1, :3])
                r, d = pair_errors(e[1], lab[1])
                rot.append(r)
                if not math.isnan(d):
                    direc.append(d)
                near_t.append(float(np.linalg.norm(e[1, :3] - lab[1, :3])))
    model.train()
    t = np.array(true_t)
    mean_dir = t.mean(0) / max(1e-12, np.linalg.norm(t.mean(0)))
    norms = np.linalg.norm(t, axis=1)
    const_dir = np.degrees(np.arccos(np.clip(t[norms > 1e-9] @ mean_dir / norms[norms > 1e-9], -1, 1)))
    return {
        "pairs": len(pairs),
        "baseline_identity_rot_err_deg_median": float(np.median(true_rot)),
        "baseline_constant_tdir_err_deg_median": float(np.median(const_dir)),
        "rot_err_deg_median": float(np.median(rot)), "rot_err_deg_p90": float(np.percentile(rot, 90)),
        "tdir_err_deg_median": float(np.median(direc)), "tdir_err_deg_p90": float(np.percentile(direc, 90)),
        "t_norm_err_median": float(np.median(near_t)),
    }


def _lr_at(step: int, cfg) -> float:
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    progress = min(1.0, (step - cfg.warmup_steps) / max(1, cfg.max_steps - cfg.warmup_steps))
    return cfg.lr * 0.5 * (1 + math.cos(math.pi * progress))


def train(cfg: PretrainConfig, data_dir: Path, out_dir: Path, progress: bool = True) -> dict:
    """Train (or resume) into ``out_dir``; write ``model.safetensors`` and ``train_log.csv``; return a summary."""
    import torch
    from tqdm import tqdm
    from vgmvs_vggt import build_model, init_random_weights, preset

    from vgmvs_pretrain.datagen import shard_path

    tc = cfg.train
    if tc.threads:
        torch.set_num_threads(tc.threads)
    torch.manual_seed(tc.seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "pretrain_config.yaml").write_text(dump(cfg))
    train_shards = [shard_path(data_dir / "train", i) for i in range(cfg.data.train_scenes)]
    val_shards = [shard_path(data_dir / "val", i) for i in range(cfg.data.val_scenes)]
    missing = [p for p in train_shards + val_shards if not p.exists()]
    if missing:
        raise FileNotFoundError(f"{len(missing)} shards missing (first: {missing[0]}); run `vgmvs pretrain data` "
                                "with the same config first")
    train_data, val_data = PairData(train_shards), PairData(val_shards)

    model = init_random_weights(build_model(preset(tc.preset)), seed=tc.init_seed)
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    rng = np.random.default_rng(tc.seed)
    ckpt = out_dir / "checkpoint.pt"
    step, elapsed = checkpoint.resume(ckpt, model, opt, rng)

    def save_checkpoint() -> None:
        checkpoint.save(ckpt, model, opt, rng, step, elapsed)

    log_path = out_dir / "train_log.csv"
    checkpoint.start_log(log_path, "step,elapsed_s,lr,loss,loss_t,loss_q,loss_fov,val_rot_med,val_tdir_med\n", step)
    budget = tc.time_budget_min * 60.0
    bar = tqdm(total=tc.max_steps, initial=step, desc="pretrain", unit="step", disable=not progress)
    last_val: dict = {}
    while step < tc.max_steps and elapsed < budget:
        t0 = time.perf_counter()
        imgs, labels = train_data.sample(rng, tc.batch_size, tc.p_anchor_reference, tc.p_identity)
        x = torch.from_numpy(imgs).permute(0, 1, 4, 2, 3).float() / 255.0
        x = photometric_jitter(torch, x, rng)
        for group in opt.param_groups:
            group["lr"] = _lr_at(step, tc)
        pred = model.predict_pose_enc(model.aggregate(x, pose_only=True))
        loss, terms = pose_loss(torch, pred, torch.from_numpy(labels), tc)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), tc.grad_clip)
        opt.step()
        step += 1
        elapsed += time.perf_counter() - t0
        bar.update(1)
        bar.set_postfix(loss=f"{loss.item():.4f}")
        val = ""
        if step % tc.eval_every == 0 or step == tc.max_steps:
            last_val = evaluate(torch, model, val_data, limit=256)
            val = f"{last_val['rot_err_deg_median']:.4f},{last_val['tdir_err_deg_median']:.4f}"
        else:
            val = ","
        with open(log_path, "a") as f:
            f.write(f"{step},{elapsed:.1f},{_lr_at(step - 1, tc):.3e},{loss.item():.5f},{terms['t'].item():.5f},"
                    f"{terms['q'].item():.5f},{terms['fov'].item():.5f},{val}\n")
        if step % tc.checkpoint_every == 0:
            save_checkpoint()
    bar.close()
    save_checkpoint()
    final = evaluate(torch, model, val_data)
    weights = out_dir / "model.safetensors"
    checkpoint.write_weights(model.state_dict(), weights, tc.preset, step)
    summary = {"steps": step, "train_minutes": elapsed / 60.0, "pairs_seen": step * tc.batch_size,
               "train_scenes": cfg.data.train_scenes, "val_scenes": cfg.data.val_scenes,
               "views_per_scene": cfg.data.views_per_scene, "model_hw": list(cfg.data.model_hw),
               "held_out": final, "weights": weights.name}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
