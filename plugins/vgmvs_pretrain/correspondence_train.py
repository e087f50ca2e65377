"""scene-train's ``objective: correspondences``: the stand-in learns where the anchor's patches are in the
current view (``vgmvs_vggt/correspondence.py``), and the pose is PnP on the anchor's depth.

The anchor is each task's reference (``reference.npz``: its image is frame 0 of every pair, its depth, intrinsics,
tool mask and far plane at the model input make the :class:`AnchorPoints`). A view's labels are the anchor points
projected with its true ``T_c_c0`` (metric: TaskViews' scale-normalised translation times the task's scale), visible
where they land in the image, off the tool and off a pasted occluder. The loss (:func:`correspondence_loss`) is the
probe's (``docs/new_scene.md``): Huber on the visible points' pixels, optionally relative to each sample's mean
true flow (+ ε, annealed), plus the cross-entropy of the head's correlation against the current patch that holds
each label. The held-out evaluation (:func:`evaluate`) reports the end-point error and the PnP poses' errors by
true-motion bin, in the keys the pose objective's evaluation has (``scene_train._summary``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class TaskAnchor:
    """One task's anchor at the model input: its points and the tool mask (True on the tool, which moves with the
    camera, so it hides the same pixels in every view)."""

    points: object  # vgmvs_vggt.correspondence.AnchorPoints
    tool_mask: np.ndarray  # (h, w) bool


def task_anchor(task_dir: Path, patch: int, default_far: float) -> TaskAnchor:
    """The anchor points of a task folder's ``reference.npz`` (depth, K and tool mask at the model input)."""
    from vgmvs_vggt.correspondence import AnchorPoints, resize_mask

    with np.load(task_dir / "reference.npz") as z:
        image, depth, K, tool = z["image"], z["depth"], z["K"], z["tool_mask"].astype(bool)
        far = float(z["far"]) if "far" in z else default_far
    hw = tuple(image.shape[:2])
    # a mask without a tool pixel is a cell's (cell_views records none): AnchorPoints' own guess then, as the
    # estimator makes it for an anchor without a mask
    points = AnchorPoints.from_depth(depth, K, hw, patch, tool_mask=tool if tool.any() else None, far=far)
    if tool.shape != hw:  # scene_data and cell_views store it at the model input; a nearest resize otherwise
        tool = resize_mask(tool, hw)
    return TaskAnchor(points=points, tool_mask=tool)


def metric_T_c_c0(R: np.ndarray, t: np.ndarray, scale: float) -> np.ndarray:
    """[B, 4, 4] from TaskViews' labels (R [B, 3, 3], t [B, 3] scale-normalised)."""
    T = np.tile(np.eye(4), (len(R), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = np.asarray(t, np.float64) * scale
    return T


def batch_labels(tasks, anchors: list[TaskAnchor], batch, pasted: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(uv [B, N, 2] float32, visible [B, N]) of a scene_train Batch (anchor first, never swapped); ``pasted``
    [B, 2, h, w] the occluder boxes (a point under one is not visible)."""
    from vgmvs_vggt.correspondence import correspondence_labels

    B = len(batch.R)
    n = len(anchors[0].points.uv)
    uv, visible = np.zeros((B, n, 2), np.float32), np.zeros((B, n), bool)
    for k in np.unique(batch.task):
        sel = np.flatnonzero(batch.task == k)
        T = metric_T_c_c0(batch.R[sel].astype(np.float64), batch.t[sel], tasks[k].scale)
        uv[sel], visible[sel] = correspondence_labels(anchors[k].points, T, anchors[k].tool_mask)
    if pasted is not None and pasted[:, 1].any():
        h, w = pasted.shape[-2:]
        col = np.clip(np.round(uv[..., 0]).astype(int), 0, w - 1)
        row = np.clip(np.round(uv[..., 1]).astype(int), 0, h - 1)
        visible &= ~pasted[np.arange(B)[:, None], 1, row, col]
    return uv, visible


def read_correspondences(model, x):
    """(uv [B, N, 2] px, logits [B, N, N]) of image pairs x [B, 2, 3, h, w] (anchor first)."""
    P = model.aggregator.patch_token_start
    tokens = model.aggregate(x, pose_only=False)[-1]  # [B, 2, T, 2C]
    return model.correspondence_head(tokens[:, 0, P:], tokens[:, 1, P:])


def attach_head(model, input_hw: tuple[int, int]):
    """The model with a correspondence head for inputs of ``input_hw``: the one its checkpoint brought, or a new
    one (initialised from torch's generator)."""
    from vgmvs_vggt.correspondence import CorrespondenceHead

    head = getattr(model, "correspondence_head", None)
    if head is None:
        model.correspondence_head = CorrespondenceHead(2 * model.config.embed_dim, patch=model.patch_size,
                                                       input_hw=input_hw)
    else:
        head.set_input_hw(input_hw)
    return model


def correspondence_loss(uv, logits, label, visible, positions, patch: int, grid_hw: tuple[int, int],
                        huber_px: float, eps_px: float | None, ce_weight: float):
    """(loss, terms) of a batch: ``uv`` [B, N, 2] and ``logits`` [B, N, N] the head's output, ``label`` [B, N, 2]
    and ``visible`` [B, N] the true pixels, ``positions`` [N, 2] the anchor's patch centres; ``eps_px`` None: the
    plain Huber term (mean over coordinates), else each point's Huber (summed over u, v) divided by its sample's
    mean true flow over the visible points + eps_px."""
    import torch

    vis = visible
    if not bool(vis.any()):  # nothing to match (all out of view): a zero that keeps the graph
        zero = uv.sum() * 0.0 + logits.sum() * 0.0
        return zero, {"flow": zero.detach(), "ce": zero.detach(), "epe": torch.tensor(float("nan"))}
    if eps_px is None:
        flow_term = torch.nn.functional.huber_loss(uv[vis], label[vis], delta=huber_px, reduction="mean")
    else:
        flow = (label - positions[None]).norm(dim=-1)
        motion = (flow * vis).sum(1) / vis.sum(1).clamp(min=1)
        per = torch.nn.functional.huber_loss(uv, label, delta=huber_px, reduction="none").sum(-1)
        flow_term = (per / (motion[:, None] + eps_px))[vis].mean()
    gh, gw = grid_hw
    cell = (label[..., 1] // patch).clamp(0, gh - 1) * gw + (label[..., 0] // patch).clamp(0, gw - 1)
    ce = torch.nn.functional.cross_entropy(logits[vis], cell[vis].long())
    epe = (uv.detach() - label)[vis].norm(dim=-1).median()
    return flow_term + ce_weight * ce, {"flow": flow_term.detach(), "ce": ce.detach(), "epe": epe}


def _pnp(points, uv: np.ndarray) -> np.ndarray | None:
    """T_c_a of one view's read pixels by PnP, None when it reads no pose."""
    import cv2
    from vgmvs_vggt.correspondence import pose_from_correspondences

    try:
        return pose_from_correspondences(points, uv.astype(np.float64))[0]
    except (ValueError, cv2.error):
        return None


def _pose_rows(points, uv: np.ndarray, T_true: np.ndarray) -> tuple[list[tuple], int]:
    """(|t| mm, t error mm, angle deg, rotation error deg) of each PnP pose; a failed PnP reads the identity (its
    error is the true motion) and is counted."""
    from vgmvs import se3

    rows, failed = [], 0
    for b in range(len(uv)):
        T = _pnp(points, uv[b])
        if T is None:
            T, failed = np.eye(4), failed + 1
        R_true, t_true = T_true[b, :3, :3], T_true[b, :3, 3]
        rows.append((np.linalg.norm(t_true) * 1e3, np.linalg.norm(T[:3, 3] - t_true) * 1e3,
                     math.degrees(se3.angle(R_true)), math.degrees(se3.angle_between(T[:3, :3], R_true))))
    return rows, failed


def _percentile(e: np.ndarray, q: float) -> float:
    return float(np.percentile(e, q)) if len(e) else float("nan")


def evaluate(torch, model, val, anchors: list[TaskAnchor], limit: int) -> dict:
    """Held-out end-point error (median / p90 px over the visible anchor points) and the PnP poses' errors by
    true-magnitude bin (metric; ``scene_train._summary``'s keys), ``pnp_failed`` the views PnP read no pose of;
    with several tasks the same per task under ``by_task``."""
    from vgmvs_vggt.correspondence import correspondence_labels

    from vgmvs import se3
    from vgmvs_pretrain.scene_train import R_BINS_DEG, T_BINS_MM, _summary, to_input

    device = next(model.parameters()).device
    model.eval()
    per_task = {}
    with torch.inference_mode():
        for task, anchor in zip(val, anchors):
            rows, epe, failed = [], [], 0
            n = min(limit, len(task))
            for i in range(0, n, 32):
                cur = task.images[i:min(i + 32, n)]
                x = to_input(torch, np.stack([np.broadcast_to(task.reference, cur.shape), cur], axis=1))
                uv = read_correspondences(model, x.to(device))[0].float().cpu().numpy()
                T_true = metric_T_c_c0(task.R[i:i + len(cur)].astype(np.float64), task.t[i:i + len(cur)],
                                       task.scale)
                label, visible = correspondence_labels(anchor.points, T_true, anchor.tool_mask)
                epe.append(np.linalg.norm(uv - label, axis=-1)[visible])
                r, f = _pose_rows(anchor.points, uv, T_true)
                rows += r
                failed += f
            x = to_input(torch, np.stack([task.reference, task.reference])[None])
            uv0 = read_correspondences(model, x.to(device))[0].float().cpu().numpy()
            T0 = _pnp(anchor.points, uv0[0])
            T0 = np.eye(4) if T0 is None else T0  # the reading of the anchor itself: its distance from identity
            per_task[task.name] = (rows, np.concatenate(epe) if epe else np.zeros(0), failed,
                                   (np.linalg.norm(T0[:3, 3]) * 1e3, math.degrees(se3.angle(T0))))
    model.train()

    def summary(names: list[str]) -> dict:
        rows = np.array([r for name in names for r in per_task[name][0]])
        e = np.concatenate([per_task[name][1] for name in names])
        return {"epe_px_median": _percentile(e, 50), "epe_px_p90": _percentile(e, 90),
                "pnp_failed": sum(per_task[name][2] for name in names),
                **_summary(rows, [per_task[name][3] for name in names])}

    out = summary(list(per_task))
    if len(per_task) > 1:
        out["by_task"] = {name: summary([name]) for name in per_task}
    out["t_bins_mm"], out["r_bins_deg"] = list(T_BINS_MM), list(R_BINS_DEG)
    return out
