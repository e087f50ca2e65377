"""Training/evaluation pairs from a scene dataset (paper Secs. III-D, III-E; label eq:gt_delta).

A pair is (reference image j, current image i) with the label ``T_ei_ej = inv(T_w_ei) @ T_w_ej``; for the
true reference, ``T_w_ej`` is the dataset's target pose ``T_w_e0`` and the image is ``reference_index``.
Pure numpy (no torch), so the sim3 fit and the fine-tuning use the same split and the same labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vgmvs import se3
from vgmvs.dataset import SceneDataset
from vgmvs.types import Frame

# Pair kinds, stored per pair (CSV/diagnostics): the true reference, an image with itself, a random reference.
KIND_TRUE, KIND_ID, KIND_RAND = 0, 1, 2


@dataclass
class Split:
    """Image indices for training and held-out evaluation (the reference image is in neither)."""

    train: np.ndarray
    val: np.ndarray


def split_indices(n: int, reference_index: int, val_fraction: float, block: int = 50, seed: int = 0) -> Split:
    """Held-out split by contiguous blocks of ``block`` frames (neighbouring frames of a continuous trajectory
    are near-duplicates, so a per-frame random split would leak). Deterministic for a given seed."""
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    idx = np.array([i for i in range(n) if i != reference_index], dtype=np.int64)
    if len(idx) == 0:
        raise ValueError(f"the dataset has {n} images: nothing besides the reference to pair with it")
    if val_fraction == 0.0:
        return Split(train=idx, val=idx[:0])
    block = max(1, int(block))
    blocks = [idx[k : k + block] for k in range(0, len(idx), block)]
    rng = np.random.default_rng(seed)
    n_val = min(len(blocks) - 1, max(1, round(val_fraction * len(blocks))))
    if n_val < 1:
        # too few blocks: fall back to single frames so the held-out set is not empty
        blocks = [idx[k : k + 1] for k in range(len(idx))]
        n_val = min(len(blocks) - 1, max(1, round(val_fraction * len(blocks))))
    if n_val < 1:
        raise ValueError(f"cannot hold out {val_fraction:.0%} of {len(idx)} images; use val_fraction: 0")
    chosen = set(rng.choice(len(blocks), size=n_val, replace=False).tolist())
    val = np.concatenate([b for k, b in enumerate(blocks) if k in chosen])
    train = np.concatenate([b for k, b in enumerate(blocks) if k not in chosen])
    return Split(train=np.sort(train), val=np.sort(val))


@dataclass
class Pairs:
    """A list of (reference image, current image, label) triples."""

    ref: np.ndarray  # (M,) image index of the reference
    cur: np.ndarray  # (M,) image index of the current view
    kind: np.ndarray  # (M,) KIND_TRUE | KIND_ID | KIND_RAND
    label: np.ndarray  # (M, 4, 4) T_ei_ej, the reference TCP in the current TCP frame (eq:gt_delta)

    def __len__(self) -> int:
        return len(self.cur)

    def take(self, sel: np.ndarray | slice) -> Pairs:
        return Pairs(self.ref[sel], self.cur[sel], self.kind[sel], self.label[sel])


def true_reference_pairs(ds: SceneDataset, indices: np.ndarray) -> Pairs:
    """Each image paired with the dataset's reference (the evaluation pairs)."""
    indices = np.asarray(indices, dtype=np.int64)
    labels = np.array([ds.label_T_ei_e0(int(i)) for i in indices]).reshape(-1, 4, 4)
    return Pairs(np.full(len(indices), ds.reference_index), indices, np.full(len(indices), KIND_TRUE), labels)


def sample_pairs(
    ds: SceneDataset, train: np.ndarray, n: int, *, p_id: float, p_rand: float, rng: np.random.Generator,
    p_ref_id: float = 0.0,
) -> Pairs:
    """``n`` training pairs (paper Sec. III-D): current images go through a shuffled pass over ``train``; then,
    with ``p_id`` the image is paired with itself (identity label), else with ``p_rand`` with another random
    training image as the reference, else with the true reference (label eq:gt_delta). Beyond the paper, with
    ``p_ref_id`` a pair is the reference with itself (the servo loop's fixed point; drawn last, after the rest)."""
    train = np.asarray(train, dtype=np.int64)
    if len(train) == 0:
        raise ValueError("no training images to sample pairs from")
    reps = -(-n // len(train))
    cur = np.concatenate([rng.permutation(train) for _ in range(reps)])[:n]
    u_id = rng.random(n)
    u_rand = rng.random(n)
    other = train[rng.integers(0, len(train), n)]
    if len(train) > 1:  # redraw j == i (a random reference must be another image)
        same = other == cur
        while same.any():
            other[same] = train[rng.integers(0, len(train), int(same.sum()))]
            same = other == cur
    kind = np.where(u_id < p_id, KIND_ID, np.where((u_rand < p_rand) & (len(train) > 1), KIND_RAND, KIND_TRUE))
    ref = np.where(kind == KIND_ID, cur, np.where(kind == KIND_RAND, other, ds.reference_index))
    T_w_e = ds.T_w_e
    inv_cur = np.array([se3.inv(T) for T in T_w_e[cur]]).reshape(-1, 4, 4)
    T_w_ref = np.where((kind == KIND_TRUE)[:, None, None], ds.T_w_e0[None], T_w_e[ref])
    label = inv_cur @ T_w_ref
    label[kind == KIND_ID] = np.eye(4)
    if p_ref_id > 0:  # its own draws, so p_ref_id = 0 leaves every other pair as it was
        at_ref = rng.random(n) < p_ref_id
        ref[at_ref] = cur[at_ref] = ds.reference_index
        kind[at_ref], label[at_ref] = KIND_ID, np.eye(4)
    return Pairs(ref.astype(np.int64), cur, kind.astype(np.int64), label)


def camera_label(T_e_e: np.ndarray, T_e_c: np.ndarray) -> np.ndarray:
    """An end-effector-frame relative pose (eq:gt_delta) in the camera frame: inv(T_e_c) T_ei_e0 T_e_c = T_ci_c0.

    Accepts (4, 4) or (M, 4, 4).
    """
    T_c_e = se3.inv(T_e_c)
    return T_c_e @ np.asarray(T_e_e) @ T_e_c


def dataset_frame(ds: SceneDataset, i: int, T_e_c: np.ndarray | None = None) -> Frame:
    """Image i as a Frame. ``T_w_c`` is the recorded ground-truth camera pose when the dataset holds one
    (simulation: ``T_w_c`` in the frame's row), else ``T_w_e @ T_e_c`` with the given or nominal hand–eye."""
    row = ds.rows[i]
    if "T_w_c" in row:
        T_w_c = np.reshape(np.asarray(row["T_w_c"], dtype=np.float64), (4, 4))
    else:
        T_w_c = ds.T_w_e[i] @ (ds.T_e_c if T_e_c is None else T_e_c)
    return Frame(rgb=ds.image(i), K=ds.K, timestamp=float(ds.timestamps[i]), T_w_c=T_w_c, T_w_e=ds.T_w_e[i].copy())
