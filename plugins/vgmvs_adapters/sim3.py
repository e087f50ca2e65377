"""The ``sim3`` adapter (VGM-VS w/o FT, paper Sec. III-C): one global scale and rotation for a scene.

Fitting runs the estimator on (reference, image) pairs of a collected dataset, expresses the ground-truth
relative translations (eq:gt_delta) in the camera frame with the calibrated ``T_e_c`` and solves
eq:sim3_objective in closed form (``umeyama.fit_scale_rotation``). ``apply`` maps ``t -> s R t`` and
``R_pred -> R R_pred R^T``. The fitted file is JSON (s, R, residuals, where the data came from).
"""

from __future__ import annotations

import datetime
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from vgmvs import se3
from vgmvs.config import ConfigError
from vgmvs.interfaces import Estimator, MetricAdapter
from vgmvs.types import EstimationError, RelativePose

FORMAT = "vgmvs-sim3/1"


class Sim3Config(BaseModel):
    """Load a fitted file (``path``) for runs; the other fields control ``vgmvs adapt``."""

    model_config = ConfigDict(extra="forbid")
    path: str | None = None  # fitted file written by `vgmvs adapt` (JSON); required to run
    eps: float = Field(1e-12, ge=0)  # eq:sim3_solution's epsilon, added to sum |t_hat|^2 (model units^2)
    min_pairs: int = Field(10, ge=3)  # fewest pairs with non-zero translation to accept a fit
    min_translation_mm: float = Field(0.01, ge=0)  # shorter ground-truth translations do not count as informative
    max_pairs: int | None = Field(None, ge=3)  # subsample the training images evenly to at most this many
    val_fraction: float = Field(0.1, ge=0, lt=1)  # held-out share of the images (same split as `finetune`)
    val_block: int = Field(50, ge=1)  # held-out images come in contiguous blocks of this many frames
    seed: int = 0  # seeds the split
    # False: R = I and s from the scale-only fit (beyond the paper: where the model's own rotation errors at large
    # motions tilt the fitted R further than the camera's true frame offset, a rotation fit costs precision)
    fit_rotation: bool = True


def _stats(err: np.ndarray) -> dict[str, float | int | None]:
    err = np.asarray(err, dtype=np.float64)
    if err.size == 0:
        return {"n": 0, "mean": None, "median": None, "rmse": None, "p95": None, "max": None}
    return {"n": int(err.size), "mean": float(err.mean()), "median": float(np.median(err)),
            "rmse": float(np.sqrt(np.mean(err**2))), "p95": float(np.percentile(err, 95)), "max": float(err.max())}


def pose_errors(T_pred: np.ndarray, T_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pair translation error (mm) and rotation error (deg) between (M, 4, 4) stacks."""
    if len(T_pred) == 0:
        return np.zeros(0), np.zeros(0)
    e_t = np.linalg.norm(T_pred[:, :3, 3] - T_true[:, :3, 3], axis=1) * 1000.0
    e_R = np.array([math.degrees(se3.angle_between(a, b)) for a, b in zip(T_pred, T_true)])
    return e_t, e_R


class Sim3Adapter(MetricAdapter):
    """``t -> s R t``, ``R_pred -> R R_pred R^T`` (paper Sec. III-C)."""

    name = "sim3"

    def __init__(self, config: Sim3Config | None = None, *, s: float | None = None, R: np.ndarray | None = None):
        self.config = config or Sim3Config()
        self.s: float | None = s
        self.R: np.ndarray | None = None if R is None else np.asarray(R, dtype=np.float64)
        self.report: dict[str, Any] = {}
        self.provenance: dict[str, Any] = {}  # filled by `vgmvs adapt` (estimator config, command line)
        if self.config.path is not None and s is None:
            self.load(self.config.path)

    # ------------------------------------------------------------------ apply
    def apply(self, estimate: RelativePose) -> RelativePose:
        if self.s is None or self.R is None:
            raise RuntimeError("the sim3 adapter is not fitted: set adapter.path to a file written by `vgmvs adapt`")
        T = estimate.T_c_c0
        out = se3.make(self.R @ T[:3, :3] @ self.R.T, self.s * (self.R @ T[:3, 3]))
        info = {**estimate.info, "sim3_s": self.s}
        if "sym_dt" in info:  # symmetric inference's disagreement is a length too: metres after the scale
            info["sym_dt"] = self.s * float(info["sym_dt"])
        return RelativePose(T_c_c0=out, metric=True, info=info)

    # ------------------------------------------------------------------ fit
    def fit(self, estimator: Estimator, dataset, T_e_c: np.ndarray, progress: bool = True) -> dict[str, Any]:
        """Run the estimator on (reference, image) pairs of ``dataset`` and fit s, R on the training split.

        ``T_e_c`` is the calibrated hand–eye used to express the ground truth in the camera frame.
        Returns (and keeps in ``self.report``) the fit and the residuals on the training and held-out images.
        """
        from vgmvs_adapters.pairs import camera_label, dataset_frame, split_indices
        from vgmvs_adapters.umeyama import fit_scale_only, fit_scale_rotation

        c = self.config
        T_e_c = se3.check_pose(T_e_c, "T_e_c")
        split = split_indices(len(dataset), dataset.reference_index, c.val_fraction, c.val_block, c.seed)
        train = split.train
        if c.max_pairs is not None and len(train) > c.max_pairs:
            train = train[np.linspace(0, len(train) - 1, c.max_pairs).round().astype(int)]
        estimator.set_reference(dataset_frame(dataset, dataset.reference_index))

        def run(indices: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray, list[int]]:
            preds, truths, failed = [], [], []
            it = indices
            if progress:
                from tqdm import tqdm

                it = tqdm(indices, desc=f"sim3 {what}", unit="pair", leave=False)
            for i in it:
                try:
                    est = estimator.estimate(dataset_frame(dataset, int(i)))
                except EstimationError:
                    failed.append(int(i))
                    continue
                if not isinstance(est, RelativePose) or not np.all(np.isfinite(est.T_c_c0)):
                    failed.append(int(i))
                    continue
                preds.append(est.T_c_c0)
                truths.append(camera_label(dataset.label_T_ei_e0(int(i)), T_e_c))
            return np.array(preds).reshape(-1, 4, 4), np.array(truths).reshape(-1, 4, 4), failed

        P_tr, G_tr, fail_tr = run(train, "train")
        fit = fit_scale_rotation(P_tr[:, :3, 3], G_tr[:, :3, 3], eps=c.eps, min_pairs=c.min_pairs,
                                 min_translation=c.min_translation_mm / 1000.0)
        s0 = fit_scale_only(P_tr[:, :3, 3], G_tr[:, :3, 3], eps=c.eps)
        self.s, self.R = (fit.s, fit.R) if c.fit_rotation else (s0, np.eye(3))
        P_va, G_va, fail_va = run(split.val, "held-out")

        T_c_e = se3.inv(T_e_c)

        def residuals(P: np.ndarray, G: np.ndarray) -> dict[str, Any]:
            scaled = P.copy()
            scaled[:, :3, 3] *= s0
            adapted = np.array([self.apply(RelativePose(T, metric=False)).T_c_c0 for T in P]).reshape(-1, 4, 4)
            out: dict[str, Any] = {}
            # camera frame (what the fit minimises) and end-effector frame (eq:cam_to_ee with the calibrated
            # T_e_c: what the controller receives, comparable with the fine-tuning's held-out errors)
            for key, conj in (("translation_mm", None), ("translation_mm_ee", (T_e_c, T_c_e))):
                def f(X, conj=conj):
                    return X if conj is None else conj[0] @ X @ conj[1]

                out[key] = {name: _stats(pose_errors(f(X), f(G))[0])
                            for name, X in (("raw", P), ("scale_only", scaled), ("sim3", adapted))}
            out["rotation_deg"] = {"raw": _stats(pose_errors(P, G)[1]), "sim3": _stats(pose_errors(adapted, G)[1])}
            return out

        self.report = {
            "s": self.s,
            "R": self.R,
            "R_angle_deg": math.degrees(se3.angle(self.R)),
            "R_rotvec_deg": np.degrees(se3.matrix_to_rotvec(self.R)),
            "scale_only_s": s0,
            "fit_rotation": c.fit_rotation,
            "fitted_R_angle_deg": math.degrees(se3.angle(fit.R)),  # the rotation fit's R, kept or not
            "fit": {"n_pairs": fit.n_pairs, "eps": c.eps, "singular_values": fit.singular_values,
                    "failed_estimates": {"train": len(fail_tr), "val": len(fail_va)}},
            "residuals": {"train": residuals(P_tr, G_tr), "val": residuals(P_va, G_va)},
            "dataset": {"path": str(Path(dataset.path).resolve()), "n_images": len(dataset),
                        "reference_index": dataset.reference_index, "n_train": int(len(train)),
                        "n_val": int(len(split.val)), "val_fraction": c.val_fraction, "val_block": c.val_block,
                        "seed": c.seed, "meta": {k: v for k, v in dataset.meta.items() if k not in ("K",)}},
            "T_e_c": T_e_c,
        }
        if "T_e_c_true" in dataset.meta:  # simulation: a mount rotation error is what R should find
            R_mount = (se3.inv(T_e_c) @ np.asarray(dataset.meta["T_e_c_true"], dtype=np.float64))[:3, :3]
            self.report["R_vs_true_mount_rotation_deg"] = math.degrees(se3.angle_between(self.R, R_mount))
            self.report["true_mount_rotation_error_deg"] = math.degrees(se3.angle(R_mount))
        return self.report

    def summary(self) -> str:
        """A few lines for the terminal: the fit and the held-out errors."""
        r = self.report
        lines = [f"sim3: s = {self.s:.6g}, R = {r.get('R_angle_deg', float('nan')):.3f} deg "
                 f"(rotvec deg {np.round(r.get('R_rotvec_deg', np.zeros(3)), 3).tolist()}), "
                 f"{r.get('fit', {}).get('n_pairs', '?')} pairs"]
        for split in ("train", "val"):
            res = r.get("residuals", {}).get(split)
            if not res or not res["translation_mm"]["sim3"]["n"]:
                continue
            t, rot = res["translation_mm"], res["rotation_deg"]
            lines.append(f"  {split:5s} translation mm (mean/median): "
                         f"raw {t['raw']['mean']:.2f}/{t['raw']['median']:.2f}"
                         f", scale-only {t['scale_only']['mean']:.2f}/{t['scale_only']['median']:.2f}"
                         f", sim3 {t['sim3']['mean']:.2f}/{t['sim3']['median']:.2f}; rotation deg: raw "
                         f"{rot['raw']['mean']:.3f}, sim3 {rot['sim3']['mean']:.3f}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        if self.s is None or self.R is None:
            raise RuntimeError("nothing to save: the sim3 adapter is not fitted")
        from vgmvs.outputs import to_jsonable

        doc = {"format": FORMAT, "s": self.s, "R": self.R,
               "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
               **{k: v for k, v in self.report.items() if k not in ("s", "R")}, **self.provenance}
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(to_jsonable(doc), indent=2) + "\n")

    def load(self, path: str | Path) -> None:
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(
                f"{p}: sim3 file not found; fit one with `vgmvs adapt CONFIG --dataset DIR --out {p}`")
        from vgmvs.outputs import read_json_document

        doc = read_json_document(p, FORMAT, "sim3 file")
        s, R = float(doc["s"]), np.asarray(doc["R"], dtype=np.float64)
        if not (s > 0 and R.shape == (3, 3) and np.allclose(R @ R.T, np.eye(3), atol=1e-6)
                and np.linalg.det(R) > 0):
            raise ConfigError(f"{p}: s must be > 0 and R a rotation matrix (got s={s}, R={R.tolist()})")
        self.s, self.R, self.report = s, R, doc
