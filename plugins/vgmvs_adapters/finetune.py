"""The ``finetune`` adapter (VGM-VS, paper Sec. III-D): a fine-tuned camera head and a learned hand–eye.

For runs, ``adapter: {type: finetune, path: ARTIFACT}``: the artifact's ``T_e_c`` is read at construction
(``self.T_e_c``, which the runner gives the controller), ``attach(estimator)`` swaps the camera head into the
estimator, and ``apply`` marks the (now metric) estimate as metric. For training, ``vgmvs adapt`` calls
``run_training`` (see ``vgmvs_adapters.train``). Constructing the adapter does not import torch.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from vgmvs import se3
from vgmvs.config import ConfigError
from vgmvs.interfaces import Estimator, MetricAdapter
from vgmvs.types import RelativePose
from vgmvs_adapters.finetune_config import FinetuneConfig

ARTIFACT_FORMAT = "vgmvs-finetune/1"
# estimator options that change what the head sees or how its output is read: must match training
_MUST_MATCH = ("long_side", "compose_with_reference", "preset", "anchored")


def read_artifact_meta(path: str | Path) -> dict[str, Any]:
    """The ``extra`` metadata of a fine-tuning artifact (no tensors are loaded)."""
    from safetensors import safe_open

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: fine-tuning artifact not found; train one with "
                                f"`vgmvs adapt CONFIG --dataset DIR --out {p}` (adapter.type: finetune)")
    with safe_open(str(p), framework="numpy") as f:
        meta = f.metadata() or {}
    extra = json.loads(meta.get("extra", "{}"))
    if extra.get("format") != ARTIFACT_FORMAT:
        raise ConfigError(f"{p}: not a fine-tuning artifact (format {extra.get('format')!r}, expected "
                         f"{ARTIFACT_FORMAT!r}); camera-head files without a hand–eye go in estimator.camera_head")
    return extra


class FinetuneAdapter(MetricAdapter):
    """Swaps in the fine-tuned camera head; exposes the learned ``T_e_c``."""

    name = "finetune"

    def __init__(self, config: FinetuneConfig | None = None) -> None:
        self.config = config or FinetuneConfig()
        self.meta: dict[str, Any] = {}
        self.T_e_c = None
        self._attached = False
        if self.config.path is not None:
            self.meta = read_artifact_meta(self.config.path)
            if self.config.use_learned_T_e_c:
                self.T_e_c = se3.check_pose(np.asarray(self.meta["T_e_c"], dtype=np.float64), "artifact T_e_c")

    def attach(self, estimator: Estimator) -> None:
        if self.config.path is None:
            raise RuntimeError("the finetune adapter has no artifact: set adapter.path to the file `vgmvs adapt` wrote")
        cfg = getattr(estimator, "config", None)
        trained = self.meta.get("estimator", {})
        for key in _MUST_MATCH:
            if cfg is None or not hasattr(cfg, key) or key not in trained:
                continue
            if key == "preset" and (trained[key] is None or getattr(cfg, key) is None):
                continue  # detected from the checkpoint; the strict head load checks the shapes
            if getattr(cfg, key) != trained[key]:
                raise ValueError(f"{self.config.path}: trained with estimator {key}={trained[key]!r}, this estimator "
                                 f"has {key}={getattr(cfg, key)!r}; use the same value as in training")
        trained_anchor, anchor = self.meta.get("anchored"), getattr(estimator, "anchor", None)
        if trained_anchor is not None and anchor is not None and anchor.name != trained_anchor:
            raise ValueError(f"{self.config.path}: trained on readings against anchor {trained_anchor!r}, this "
                             f"estimator reads against {anchor.name!r}; set estimator.anchor: {trained_anchor}")
        if hasattr(estimator, "load_camera_head"):
            estimator.load_camera_head(self.config.path)
        elif hasattr(estimator, "model"):
            from vgmvs_vggt.checkpoint import load_camera_head

            load_camera_head(estimator.model, self.config.path)
        else:
            raise TypeError(f"estimator {type(estimator).__name__} has no camera head to replace "
                            "(the finetune adapter works with vggt_omega / vggt)")
        self._attached = True

    def apply(self, estimate: RelativePose) -> RelativePose:
        if not self._attached:
            raise RuntimeError("FinetuneAdapter.attach(estimator) must be called before apply()")
        T, info = estimate.T_c_c0, {**estimate.info, "adapter": "finetune"}
        scale = float(self.meta.get("translation_scale", 1.0))  # train.translation_scale: fit (1: the paper's head)
        if scale != 1.0:
            T = T.copy()
            T[:3, 3] *= scale
            if "sym_dt" in info:  # symmetric inference's disagreement is a length: scaled like the translation
                info["sym_dt"] = scale * float(info["sym_dt"])
        return RelativePose(T_c_c0=T, metric=True, info=info)

    def run_training(self, *, estimator_entry, estimator_config, dataset, T_e_c: np.ndarray, out: Path,
                     resume: bool = True, work_dir: str | Path | None = None,
                     provenance: dict[str, Any] | None = None) -> str:
        """Train (single process, or one rank of a torchrun job) and write the artifact to ``out``."""
        from vgmvs_adapters.train import Trainer, init_distributed

        tc = self.config.train
        out = Path(out)
        if out.suffix != ".safetensors":
            raise ConfigError(f"--out {out}: the fine-tuning artifact is a .safetensors file")
        import torch

        if tc.threads is not None:
            torch.set_num_threads(tc.threads)
        dist = init_distributed(tc.backend)
        try:
            if dist.enabled and "device" in type(estimator_config).model_fields:
                dev = estimator_config.device
                if torch.cuda.is_available() and dev in ("auto", "cuda") and tc.backend != "gloo":
                    estimator_config = estimator_config.model_copy(update={"device": f"cuda:{dist.local_rank}"})
                elif not torch.cuda.is_available() or tc.backend == "gloo":
                    estimator_config = estimator_config.model_copy(update={"device": "cpu"})
            estimator = estimator_entry.cls(estimator_config)
            work = Path(work_dir) if work_dir is not None else out.with_name(out.name + ".work")
            trainer = Trainer(self.config, estimator, dataset, T_e_c, out, work, resume=resume, dist=dist,
                              provenance=provenance)
            s = trainer.run()
        finally:
            if dist.enabled:
                torch.distributed.destroy_process_group()
        if not dist.main:
            return None
        if not s["finished"]:
            return (f"stopped after epoch {s['epochs_done']} of {tc.epochs}; checkpoint in {work}; "
                    "run the same command again to resume")
        T = np.asarray(s["T_e_c"])
        p, q = se3.to_pos_quat_xyzw(T)
        val = s["val"]

        def fmt(v, u):
            return "n/a" if v is None else f"{v:.3f} {u}"

        return (f"wrote {out}\n  held-out: translation {fmt(val['val_t_mm_mean'], 'mm')} mean / "
                f"{fmt(val['val_t_mm_median'], 'mm')} median, rotation {fmt(val['val_R_deg_mean'], 'deg')} mean\n"
                f"  learned T_e_c: position {np.round(p, 5).tolist()} m, quat xyzw {np.round(q, 5).tolist()}"
                + ("" if s.get("T_e_c_error_to_true") is None else
                   f" (vs the true mount: {s['T_e_c_error_to_true']['translation_mm']:.2f} mm, "
                   f"{s['T_e_c_error_to_true']['rotation_deg']:.3f} deg)") + "\n"
                f"  logs: {work / 'metrics.csv'}")
