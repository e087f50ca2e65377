"""The VGGT-Ω (and VGGT) relative-pose estimator: reference first, pose head only, reference work cached.

``set_reference`` runs the reference image through the per-frame stages that do not depend on the current image
(patch embedding and frame block 0) once; ``estimate`` then runs only the current image through them, the
remaining alternating-attention layers on both frames (pose-only: the last inter-frame block updates just the
camera+register tokens) and the camera head. The dense/depth head is never built.

``symmetric: true`` also runs the swapped pair (current first) in the same batch and returns the SE(3) mean of
``T_c_c0`` and the inverse of the swapped prediction, with their disagreement in ``info`` (``symmetric.py``).

On a CPU the plain step of a float32 VGGT-Ω model runs through :class:`fused_step.FusedOmegaStep` (the same
computation in fewer kernels, built in ``set_reference``); ``fused_step: false`` keeps it on the modules.

``anchored: true`` reads every image against the checkpoint's anchor view A instead of the reference
(``anchor.py``): A is encoded once, the reference R is read once per ``set_reference`` (``T_R_A``), and each
``estimate`` reads the current image C (``T_C_A``) and returns ``T_C_A inv(T_R_A)``. Everything above (the
cache, the fused step, symmetric inference) applies to the two readings unchanged.

``reading: correspondences`` (anchored only) reads a view against the anchor without the camera head: the
model's correspondence head (``correspondence.py``) says where each of the anchor's patches is in the view, and
PnP on the anchor's depth makes ``T_C_A`` of it, in metres. The anchor's per-frame work is cached as above; the
step runs the full last layer (its patch tokens, not only the camera's), never the fused step, and is composed
with the reference's reading as above: ``metric=True``, no adapter needed.
"""

from __future__ import annotations

import logging
import time
from contextlib import nullcontext
from typing import Any, ClassVar

import numpy as np

from vgmvs.config import ConfigError
from vgmvs.interfaces import Estimator
from vgmvs.types import EstimationError, Frame, RelativePose

from .estimator_config import VggtConfig, VggtOmegaConfig

log = logging.getLogger(__name__)


class VggtOmegaEstimator(Estimator):
    """Component ``vggt_omega``: ``VggtOmegaEstimator(config)`` -> ``RelativePose(T_c_c0, metric=False)``.

    Attributes: ``model`` (the network, see ``vgmvs_vggt`` for its hooks), ``device``, ``input_hw`` (the
    preprocessed size of the reference). ``load_camera_head(path)`` / ``set_camera_head(module)`` swap in a
    fine-tuned camera head.
    """

    name: ClassVar[str] = "vggt_omega"
    variant: ClassVar[str] = "vggt_omega"
    default_preset: ClassVar[str] = "vggt_omega_small"

    def __init__(self, config: VggtOmegaConfig) -> None:
        try:
            import torch
        except ImportError as exc:  # pragma: no cover - torch is a core dependency
            raise ImportError(f"estimator {self.name!r} needs torch; install it with: pip install torch") from exc
        from .checkpoint import load_camera_head, load_checkpoint
        from .config import preset as get_preset
        from .model import build_model, init_random_weights

        if config.reading == "correspondences":
            if not config.anchored:
                raise ConfigError("estimator.reading: correspondences reads every view against an anchor with "
                                  "depth; set anchored: true (and anchor: an anchor recorded with depth)")
            if config.symmetric:
                raise ConfigError("estimator.reading: correspondences does not support symmetric: true; set "
                                  "symmetric: false")
        self.config = config
        self._torch = torch
        if config.threads is not None:
            torch.set_num_threads(config.threads)
        dev = config.device
        if dev == "auto":
            dev = "cuda" if torch.cuda.is_available() else "cpu"
        self.device = torch.device(dev)
        dtype = getattr(torch, config.dtype)
        if config.checkpoint is not None:
            model = load_checkpoint(config.checkpoint, preset_name=config.preset, device=self.device, dtype=dtype)
        elif config.allow_random_weights:
            cfg = get_preset(config.preset or self.default_preset)
            model = init_random_weights(build_model(cfg), seed=config.seed).to(device=self.device, dtype=dtype)
        else:
            raise ValueError(
                f"estimator {self.name!r}: no checkpoint given; set `checkpoint: /path/to/model.safetensors` "
                "(weights are never downloaded), or `allow_random_weights: true` to run a preset untrained"
            )
        if model.config.variant != self.variant:
            raise ValueError(
                f"estimator {self.name!r} needs a {self.variant} model, the checkpoint is {model.config.variant}; "
                f"use type: {'vggt' if model.config.variant == 'vggt' else 'vggt_omega'}"
            )
        self.model = model.eval()
        self.model.camera_head.float()  # the head runs in float32, as upstream (tokens are cast to it)
        for p in self.model.parameters():
            p.requires_grad_(False)
        if config.camera_head is not None:
            self.camera_head_extra = load_camera_head(self.model, config.camera_head)
        self._ref = None
        self._fused = None  # (FusedOmegaStep, FusedReference) while the fused step serves estimate()
        self.input_hw: tuple[int, int] | None = None
        self.anchor = None  # anchor.Anchor in anchored mode
        self._reference: Frame | None = None  # anchored: the user's reference R ...
        self._reference_reading: RelativePose | None = None  # ... and its reading T_R_A (None: to be read)
        if config.anchored:
            from .anchor import load_anchor

            self.anchor = load_anchor(config.checkpoint, config.anchor)
            hw = self.target_hw(self.anchor.rgb.shape[:2])
            if self.anchor.input_hw is not None and tuple(self.anchor.input_hw) != hw:
                raise ValueError(f"estimator: anchor {self.anchor.name!r} was read at {self.anchor.input_hw[0]}x"
                                 f"{self.anchor.input_hw[1]}, this estimator reads it at {hw[0]}x{hw[1]}; set "
                                 "long_side as the model was trained")
        self._points = None  # reading: correspondences: the anchor's patch centres and their 3D points
        if config.reading == "correspondences":
            self._init_correspondences()

    def _init_correspondences(self) -> None:
        from .correspondence import MIN_POINTS, AnchorPoints

        head = getattr(self.model, "correspondence_head", None)
        if head is None:
            raise ConfigError(f"estimator.reading: correspondences needs a model trained with a correspondence "
                              f"head (vgmvs pretrain scene-train with train.objective: correspondences); "
                              f"{self.config.checkpoint or 'the random-weight model'} has none")
        if self.anchor.depth is None:
            raise ConfigError(f"estimator.reading: correspondences needs an anchor with depth; anchor "
                              f"{self.anchor.name!r} has none: record it with a depth camera (vgmvs vggt anchor "
                              "RUN_CONFIG --out FOLDER) or set reading: camera_head")
        if self.anchor.tool_mask is None:  # measured: the held peg's patches read as "no motion" and shrank the step
            log.warning("anchor %r has no tool mask: patches nearer than half the median depth count as tool, "
                        "which misses a held part farther out (vgmvs learn records the mask)", self.anchor.name)
        hw = self.target_hw(self.anchor.rgb.shape[:2])
        head.float().eval()
        head.set_input_hw(hw)
        self._points = AnchorPoints.from_depth(self.anchor.depth, self.anchor.K, hw, self.model.patch_size,
                                               self.anchor.tool_mask)
        n = int(self._points.valid.sum())
        if n < MIN_POINTS:
            raise ConfigError(f"estimator.reading: correspondences: anchor {self.anchor.name!r} has depth at only "
                              f"{n} of its {len(self._points.valid)} patches off the tool (PnP needs "
                              f"{MIN_POINTS}); record it at a view that sees the scene")

    # ------------------------------------------------------------------ helpers
    def target_hw(self, hw: tuple[int, int]) -> tuple[int, int]:
        """Preprocessed size for an input of size hw: multiples of the patch size, aspect kept."""
        p = self.model.patch_size
        H, W = hw
        s = 1.0 if self.config.long_side is None else self.config.long_side / max(H, W)
        return max(p, int(round(H * s / p)) * p), max(p, int(round(W * s / p)) * p)

    def preprocess(self, rgb: np.ndarray, hw: tuple[int, int] | None = None):
        """uint8 (H, W, 3) RGB -> float32 [1, 3, h, w] in [0, 1] on the model's device."""
        torch = self._torch
        x = torch.from_numpy(np.ascontiguousarray(rgb)).to(self.device).permute(2, 0, 1)[None].float() / 255.0
        hw = hw or self.target_hw(rgb.shape[:2])
        if tuple(x.shape[-2:]) != tuple(hw):
            x = torch.nn.functional.interpolate(x, size=hw, mode="bicubic", antialias=True, align_corners=False)
            x = x.clamp_(0.0, 1.0)
        return x

    def _pixels(self, rgb: np.ndarray):
        """uint8 (H, W, 3) RGB -> float32 [1, 3, H, W] of 0..255 values (the fused step's input)."""
        return self._torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None].float()

    def _uses_fused_step(self) -> bool:
        from .fused_step import FusedOmegaStep

        return (self.config.fused_step and not self.config.symmetric and self.config.reading == "camera_head"
                and self.device.type == "cpu" and FusedOmegaStep.supports(self.model))

    def _autocast(self):
        if self.device.type != "cuda" or self.config.autocast == "none":
            return nullcontext()
        dt = self._torch.bfloat16 if self.config.autocast == "bf16" else self._torch.float16
        return self._torch.autocast(device_type="cuda", dtype=dt)

    def _frame0_in_frame1(self, enc) -> np.ndarray:
        """[2, 9] encoding of one sequence -> the pose of frame 0's camera in frame 1's camera."""
        from .pose_encoding import pose_encoding_to_T_c_c0

        T = pose_encoding_to_T_c_c0(enc[1])
        if self.config.compose_with_reference:
            T = T @ np.linalg.inv(pose_encoding_to_T_c_c0(enc[0]))
        return T

    def _from_correspondences(self, tokens, started: float) -> RelativePose:
        """The last layer's tokens [2, T, 2C] of (anchor, current) -> T_C_A in metres, by the correspondence
        head and PnP on the anchor's points."""
        from .correspondence import pose_from_correspondences

        P = self.model.aggregator.patch_token_start
        tok = tokens.float()
        with self._torch.inference_mode():
            uv, _ = self.model.correspondence_head(tok[None, 0, P:], tok[None, 1, P:])
        try:
            T, inliers = pose_from_correspondences(self._points, uv[0].cpu().numpy())
        except ValueError as exc:
            raise EstimationError(f"{self.name}: {exc}", reason="estimator_failed") from exc
        info: dict[str, Any] = {"inliers": inliers, "points": int(self._points.valid.sum()),
                                "ms": (time.perf_counter() - started) * 1000.0}
        return RelativePose(T_c_c0=T, metric=True, info=info)

    def _to_estimate(self, enc, started: float) -> RelativePose:
        """enc [2, 9] of (reference, current), or [2, 2, 9] of both orders (symmetric)."""
        enc = enc.float().cpu()
        fwd = enc[0] if enc.dim() == 3 else enc
        try:
            T_c_c0 = self._frame0_in_frame1(fwd)
            if enc.dim() == 3:
                from vgmvs import se3

                from .symmetric import disagreement, symmetric_mean

                T_bwd = se3.inv(self._frame0_in_frame1(enc[1]))  # the swapped pass predicts T_c0_c
                sym = disagreement(T_c_c0, T_bwd)
                T_c_c0 = symmetric_mean(T_c_c0, T_bwd)
        except ValueError as exc:
            raise EstimationError(f"{self.name}: {exc}", reason="estimator_failed") from exc
        info: dict[str, Any] = {
            "fov_h": float(fwd[1, 7]),
            "fov_w": float(fwd[1, 8]),
            "ms": (time.perf_counter() - started) * 1000.0,
        }
        if enc.dim() == 3:
            info.update(sym)
        return RelativePose(T_c_c0=T_c_c0, metric=False, info=info)

    # ------------------------------------------------------------------ Estimator
    def set_reference(self, frame: Frame) -> None:
        if self.anchor is None:
            self._encode_reference(frame)
            return
        self.anchor.check_camera(frame)
        self._encode_anchor()
        self._reference = frame
        self._reference_reading = self._read(frame)

    @property
    def reference_reading(self) -> RelativePose | None:
        """Anchored: the reading of the reference against the anchor (T_R_A, unadapted); None otherwise."""
        if self.anchor is not None and self._reference is not None and self._reference_reading is None:
            self._encode_anchor()
            self._reference_reading = self._read(self._reference)
        return self._reference_reading

    def estimate(self, frame: Frame) -> RelativePose:
        if self.anchor is None:
            return self._read(frame)
        if self._reference is None:
            raise EstimationError(f"{self.name}: call set_reference before estimate", reason="estimator_failed")
        from .anchor import compose

        reference = self.reference_reading  # read again after a head swap: R reads differently now
        return compose(self._read(frame), reference)

    def _encode_anchor(self) -> None:
        """Encode A unless it is cached (once for every reference; again after a new aggregator dropped it)."""
        if self._ref is None and self._fused is None:
            self._encode_reference(self.anchor.frame())

    def _encode_reference(self, frame: Frame) -> None:
        """Cache the per-frame work of the first view of every pair (the reference, or the anchor)."""
        torch = self._torch
        self._ref = self._fused = None
        if self._uses_fused_step():
            from .fused_step import FusedOmegaStep

            self.input_hw = self.target_hw(frame.rgb.shape[:2])
            step = FusedOmegaStep(self.model, self.input_hw)  # reads the weights as they are now
            with torch.inference_mode():
                self._fused = (step, step.encode_reference(self._pixels(frame.rgb)))
            return
        x = self.preprocess(frame.rgb)
        with torch.inference_mode(), self._autocast():
            self._ref = self.model.encode_reference(x, both_slots=self.config.symmetric)
        self.input_hw = tuple(x.shape[-2:])

    def _read(self, frame: Frame) -> RelativePose:
        """The pose of the cached first view in ``frame``'s camera (T_c_c0), up to scale."""
        if self._ref is None and self._fused is None:
            raise EstimationError(f"{self.name}: call set_reference before estimate", reason="estimator_failed")
        torch = self._torch
        t0 = time.perf_counter()
        if self._fused is not None:
            step, ref = self._fused
            with torch.inference_mode():
                enc = step.pose_enc(self._pixels(frame.rgb), ref)
            return self._to_estimate(enc, t0)
        x = self.preprocess(frame.rgb, self.input_hw)
        if self._points is not None:
            with torch.inference_mode(), self._autocast():
                tokens = self.model.aggregate(x[:, None], reference_tokens=self._ref, pose_only=False)
            return self._from_correspondences(tokens[-1][0], t0)
        with torch.inference_mode():
            with self._autocast():
                if self.config.symmetric:
                    tokens = self.model.aggregate_both_orders(x, self._ref, pose_only=True)
                else:
                    tokens = self.model.aggregate(x[:, None], reference_tokens=self._ref, pose_only=True)
            enc = self.model.predict_pose_enc(tokens)
        return self._to_estimate(enc if self.config.symmetric else enc[0], t0)

    def estimate_pair(self, reference_rgb: np.ndarray, current_rgb: np.ndarray) -> RelativePose:
        """Uncached: both images through the whole network (what ``estimate`` must equal); anchored, the two
        readings against the anchor, each uncached, composed."""
        if self.anchor is None:
            return self._pair_reading(reference_rgb, current_rgb)
        from .anchor import compose

        return compose(self._pair_reading(self.anchor.rgb, current_rgb),
                       self._pair_reading(self.anchor.rgb, reference_rgb))

    def _pair_reading(self, reference_rgb: np.ndarray, current_rgb: np.ndarray) -> RelativePose:
        torch = self._torch
        t0 = time.perf_counter()
        ref = self.preprocess(reference_rgb)
        cur = self.preprocess(current_rgb, tuple(ref.shape[-2:]))
        pairs = torch.stack([ref[0], cur[0]])[None]
        if self._points is not None:
            with torch.inference_mode(), self._autocast():
                tokens = self.model.aggregate(pairs, pose_only=False)
            return self._from_correspondences(tokens[-1][0], t0)
        if self.config.symmetric:  # both orders as two independent sequences, nothing shared
            pairs = torch.cat([pairs, torch.stack([cur[0], ref[0]])[None]])
        with torch.inference_mode():
            with self._autocast():
                tokens = self.model.aggregate(pairs, pose_only=True)
            enc = self.model.predict_pose_enc(tokens)
        return self._to_estimate(enc if self.config.symmetric else enc[0], t0)

    # ------------------------------------------------------------------ adaptation
    def load_camera_head(self, path) -> dict[str, Any]:
        """Load a fine-tuned camera head (``save_camera_head`` format), and its aggregator when the fine-tune
        trained that too (``train.trainable: model``); returns its ``extra`` dict."""
        import torch

        from .checkpoint import has_aggregator, load_aggregator, load_camera_head

        extra = load_camera_head(self.model, path)
        self.model.camera_head.to(device=self.device, dtype=torch.float32)
        self.camera_head_extra = extra
        if has_aggregator(path):
            load_aggregator(self.model, path)
            self._ref = self._fused = None  # the reference's cached tokens came from the old aggregator
        self._refresh_fused_step()
        return extra

    def set_camera_head(self, camera_head) -> None:
        """Replace ``model.camera_head`` by a module of the same class (e.g. one trained in memory)."""
        if type(camera_head) is not type(self.model.camera_head):
            raise TypeError(f"expected a {type(self.model.camera_head).__name__}, got {type(camera_head).__name__}")
        self.model.camera_head = camera_head.to(device=self.device, dtype=self._torch.float32).eval()
        self._refresh_fused_step()

    def _refresh_fused_step(self) -> None:
        """The fused step holds the weights it was built with: rebuild it after a head swap (the reference's
        cache depends on the aggregator only and is kept)."""
        self._reference_reading = None  # anchored: the reference is read again with the new weights
        if self._fused is not None:
            from .fused_step import FusedOmegaStep

            self._fused = (FusedOmegaStep(self.model, self.input_hw), self._fused[1])

    def close(self) -> None:
        self._ref = self._fused = None
        self._reference = self._reference_reading = None


class VggtEstimator(VggtOmegaEstimator):
    """Component ``vggt``: the original VGGT (DINOv2 patch embed, iterative camera head)."""

    name: ClassVar[str] = "vggt"
    variant: ClassVar[str] = "vggt"
    default_preset: ClassVar[str] = "vggt_small"

    def __init__(self, config: VggtConfig) -> None:
        super().__init__(config)
