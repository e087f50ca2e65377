"""Reading checkpoints, detecting variant and preset, strict loading with readable errors, and
camera-head-only checkpoints for the fine-tuning adapter.

Full checkpoints: ``.safetensors``, or ``.pt``/``.pth``/``.bin`` holding a state dict or ``{"model": state_dict}``
(a leading ``module.`` from DDP is stripped), read with ``torch.load(weights_only=True)`` (no pickled code runs).
A checkpoint is a local path or an ``hf://OWNER/REPO/FILE[@REVISION]`` URI, resolved through the Hugging Face hub
cache by ``vgmvs_vggt.hub`` (the optional extra ``vgmvs[hub]``).

The text-alignment head of the text-aligned VGGT-Ω checkpoint (``text_alignment_head.*``) is never built: its
keys are skipped with a message (``skipped_text_alignment``), not treated as a mismatch.

A correspondence head (``correspondence_head.*``, ``correspondence.py``; no official checkpoint has one) is not
part of any preset: its keys are split off before preset detection and the strict load of the rest, the head is
built from their shapes, loaded strictly and set as ``model.correspondence_head`` (None without those keys).

Camera-head checkpoints (``save_camera_head``): a ``.safetensors`` file with the ``camera_head.*`` tensors and
string metadata ``vgmvs_format = "vggt_camera_head/1"``, ``variant``, ``camera_head_config`` (JSON) and
``extra`` (JSON of the caller's dict, e.g. the learned hand-eye ``T_e_c`` and training settings).
"""

from __future__ import annotations

import functools
import json
import logging
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from .config import PRESETS, OmegaModelConfig, VggtModelConfig, preset
from .correspondence import PREFIX as CORRESPONDENCE_PREFIX

# Keys of heads the pose estimator never runs (dropped explicitly unless the model was built with them).
DENSE_PREFIXES = {
    "vggt_omega": ("dense_head.", "text_alignment_head."),
    "vggt": ("point_head.", "depth_head.", "track_head."),
}
# The text-aligned VGGT-Omega checkpoint's extra head: never built, even with the dense head.
TEXT_ALIGNMENT_PREFIX = "text_alignment_head."
CAMERA_HEAD_FORMAT = "vggt_camera_head/1"
log = logging.getLogger(__name__)


class CheckpointError(ValueError):
    """A checkpoint does not fit the architecture; the message lists what differs."""


def read_state_dict(path: str | Path) -> dict[str, Tensor]:
    """Tensors of a checkpoint (a local file or an ``hf://`` URI), on CPU, with their stored dtypes."""
    from .hub import local_checkpoint

    p = local_checkpoint(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: checkpoint not found; point estimator.checkpoint at a local file or at "
                                f"hf://OWNER/REPO/FILE")
    if p.suffix == ".safetensors":
        from safetensors.torch import load_file

        sd = load_file(str(p))
    elif p.suffix in (".pt", ".pth", ".bin", ".ckpt"):
        obj = torch.load(str(p), map_location="cpu", weights_only=True)
        if isinstance(obj, dict) and isinstance(obj.get("model"), dict):
            obj = obj["model"]
        if not isinstance(obj, dict) or not all(isinstance(v, Tensor) for v in obj.values()):
            raise CheckpointError(f"{p}: expected a state dict or {{'model': state_dict}}, got {type(obj).__name__}")
        sd = dict(obj)
    else:
        raise CheckpointError(f"{p}: unknown checkpoint type {p.suffix!r}; use .safetensors, .pt or .pth")
    if sd and all(k.startswith("module.") for k in sd):
        sd = {k[len("module.") :]: v for k, v in sd.items()}
    return sd


def detect_variant(sd: dict[str, Tensor]) -> str:
    """'vggt_omega' (inter_frame_blocks) or 'vggt' (global_blocks)."""
    if any(k.startswith("aggregator.inter_frame_blocks.") for k in sd):
        return "vggt_omega"
    if any(k.startswith("aggregator.global_blocks.") for k in sd):
        return "vggt"
    raise CheckpointError(
        "cannot tell VGGT from VGGT-Ω: no aggregator.inter_frame_blocks.* or aggregator.global_blocks.* keys "
        f"(first keys: {list(sd)[:5]})"
    )


@functools.lru_cache(maxsize=32)
def _expected_shapes(cfg: OmegaModelConfig | VggtModelConfig, enable_depth: bool) -> dict[str, tuple[int, ...]]:
    from .model import build_model

    model = build_model(cfg, enable_depth=enable_depth, device="meta")
    return {k: tuple(v.shape) for k, v in model.state_dict().items()}


def diff_state_dict(expected: dict[str, tuple[int, ...]], sd: dict[str, Tensor]) -> tuple[list, list, list]:
    """(missing keys, unexpected keys, [(key, expected shape, got shape)])."""
    missing = [k for k in expected if k not in sd]
    unexpected = [k for k in sd if k not in expected]
    shape = [(k, expected[k], tuple(sd[k].shape)) for k in expected if k in sd and tuple(sd[k].shape) != expected[k]]
    return missing, unexpected, shape


def format_mismatch(name: str, missing: list, unexpected: list, shape: list, head: int = 5) -> str:
    def few(items: list) -> str:
        s = ", ".join(str(x) for x in items[:head])
        return s + (f", ... ({len(items) - head} more)" if len(items) > head else "")

    lines = [f"checkpoint does not match {name}:"]
    lines.append(f"  missing keys ({len(missing)}): {few(missing)}")
    lines.append(f"  unexpected keys ({len(unexpected)}): {few(unexpected)}")
    lines.append(
        f"  mis-shaped keys ({len(shape)}): "
        + few([f"{k} expected {list(e)} got {list(g)}" for k, e, g in shape])
    )
    return "\n".join(lines)


def detect_preset(sd: dict[str, Tensor], enable_depth: bool = False) -> str:
    """Name of the preset whose keys and shapes the state dict has (dense-head keys ignored unless
    ``enable_depth``; correspondence-head keys always). Raises CheckpointError against the closest preset of
    the same variant."""
    variant = detect_variant(sd)
    drop = ((TEXT_ALIGNMENT_PREFIX,) if enable_depth else DENSE_PREFIXES[variant]) + (CORRESPONDENCE_PREFIX,)
    core = {k: v for k, v in sd.items() if not k.startswith(drop)}
    best: tuple[int, str, tuple] | None = None
    cam = sd.get("aggregator.camera_token")
    names = [n for n in PRESETS if preset(n).variant == variant]
    # presets with the checkpoint's width first (building a 1B model, even on meta, takes seconds)
    names.sort(key=lambda n: cam is None or preset(n).embed_dim != cam.shape[-1])
    for name in names:
        cfg = preset(name)
        if best is not None and cam is not None and cfg.embed_dim != cam.shape[-1]:
            break
        diff = diff_state_dict(_expected_shapes(cfg, enable_depth), core)
        n = sum(len(d) for d in diff)
        if n == 0:
            return name
        if best is None or n < best[0]:
            best = (n, name, diff)
    assert best is not None
    _, name, (missing, unexpected, shape) = best
    raise CheckpointError(
        format_mismatch(f"any {variant} preset (closest: {name!r}; pass preset= or config= for others)",
                        missing, unexpected, shape)
    )


def text_alignment_keys(sd: dict[str, Tensor]) -> list[str]:
    """The keys of the text-alignment head (only the text-aligned VGGT-Omega checkpoint has them)."""
    return [k for k in sd if k.startswith(TEXT_ALIGNMENT_PREFIX)]


def load_state_dict_checked(model: nn.Module, sd: dict[str, Tensor], name: str = "the model") -> list[str]:
    """Strict load that reports missing/unexpected/mis-shaped keys itself. Dense-head keys are dropped
    (and returned) when the model was built without its dense head; text-alignment keys always are."""
    variant = model.config.variant
    drop = DENSE_PREFIXES[variant] if not getattr(model, "enable_depth", False) else (TEXT_ALIGNMENT_PREFIX,)
    dropped = [k for k in sd if k.startswith(drop)]
    if dropped:
        gone = set(dropped)
        sd = {k: v for k, v in sd.items() if k not in gone}
    _load_strictly(model, sd, name)
    return dropped


def _load_strictly(module: nn.Module, sd: dict[str, Tensor], name: str) -> None:
    """``module.load_state_dict(sd, strict=True)``, its mismatches reported by key first (CheckpointError)."""
    expected = {k: tuple(v.shape) for k, v in module.state_dict().items()}
    missing, unexpected, shape = diff_state_dict(expected, sd)
    if missing or unexpected or shape:
        raise CheckpointError(format_mismatch(name, missing, unexpected, shape))
    module.load_state_dict(sd, strict=True)


def load_checkpoint(
    path: str | Path,
    *,
    preset_name: str | None = None,
    config: OmegaModelConfig | VggtModelConfig | None = None,
    enable_depth: bool = False,
    device: str | torch.device = "cpu",
    dtype: torch.dtype = torch.float32,
):
    """Build the model a checkpoint was made for and load it strictly.

    Variant and preset are detected from keys and shapes unless ``preset_name`` or ``config`` is given.
    ``correspondence_head.*`` keys become ``model.correspondence_head`` (see the module docstring; its input
    size defaults to 128x160: ``head.set_input_hw`` for another). Returns the model in eval mode;
    ``model.checkpoint_info`` holds path, preset, dropped dense keys, whether a correspondence head was loaded
    and the stored dtypes.
    """
    from .hub import local_checkpoint, published
    from .model import build_model

    local = local_checkpoint(path)
    sd = read_state_dict(local)
    corr = {k: sd.pop(k) for k in [k for k in sd if k.startswith(CORRESPONDENCE_PREFIX)]}
    if config is None:
        preset_name = preset_name or detect_preset(sd, enable_depth=enable_depth)
        config = preset(preset_name)
    model = build_model(config, enable_depth=enable_depth)
    dropped = load_state_dict_checked(model, sd, name=f"{preset_name or 'the given config'} ({path})")
    if corr:
        model.correspondence_head = load_correspondence_head(corr, model.patch_size, f"the correspondence head "
                                                             f"({path})").eval()
    text = text_alignment_keys(sd)
    if text:
        n = sum(sd[k].numel() for k in text)
        log.warning("%s: skipped the text-alignment head (%d keys, %s parameters): the pose estimator does not "
                    "use it", path, len(text), f"{n:,}")
    pub = published(path)
    model.checkpoint_info = {
        "path": str(local),
        "source": str(path),
        "published": pub.name if pub else None,
        "preset": preset_name,
        "variant": config.variant,
        "dropped_keys": len(dropped),
        "skipped_text_alignment": len(text),
        "correspondence_head": bool(corr),
        "stored_dtypes": sorted({str(v.dtype).replace("torch.", "") for v in (*sd.values(), *corr.values())}),
    }
    return model.to(device=device, dtype=dtype).eval()


def load_correspondence_head(sd: dict[str, Tensor], patch: int, name: str = "the correspondence head",
                             input_hw: tuple[int, int] = (128, 160)) -> nn.Module:
    """A :class:`correspondence.CorrespondenceHead` shaped like and loaded strictly from the
    ``correspondence_head.*`` entries of ``sd`` (prefix included; other keys are ignored)."""
    from .correspondence import CorrespondenceHead

    own = {k[len(CORRESPONDENCE_PREFIX):]: v for k, v in sd.items() if k.startswith(CORRESPONDENCE_PREFIX)}
    for k in ("proj.weight", "refine.0.weight"):
        if k not in own:
            raise CheckpointError(f"{name}: no {CORRESPONDENCE_PREFIX}{k} to size the head from")
    head = CorrespondenceHead.from_state_dict(sd, patch=patch, input_hw=input_hw)
    _load_strictly(head, own, name)
    return head


# ------------------------------------------------------------------------------- camera-head checkpoints


def save_camera_head(model: nn.Module, path: str | Path, extra: dict[str, Any] | None = None, *,
                     with_aggregator: bool = False) -> Path:
    """Write ``model.camera_head`` (float32) and ``extra`` (JSON-serialisable) to a ``.safetensors`` file; with
    ``with_aggregator`` the ``aggregator.*`` tensors too (a fine-tune that trained them, ``load_aggregator``)."""
    from safetensors.torch import save_file

    p = Path(path)
    if p.suffix != ".safetensors":
        raise ValueError(f"{p}: camera-head checkpoints are .safetensors files")
    parts = ("camera_head", "aggregator") if with_aggregator else ("camera_head",)
    tensors = {f"{part}.{k}": v.detach().float().cpu().contiguous()
               for part in parts for k, v in getattr(model, part).state_dict().items()}
    meta = {
        "vgmvs_format": CAMERA_HEAD_FORMAT,
        "variant": model.config.variant,
        "camera_head_config": model.config.camera_head.model_dump_json(),
        "embed_dim": str(model.config.embed_dim),
        "extra": json.dumps(extra or {}),
    }
    p.parent.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(p), metadata=meta)
    return p


def load_camera_head(model: nn.Module, path: str | Path) -> dict[str, Any]:
    """Load a ``save_camera_head`` file into ``model.camera_head`` (strict over the ``camera_head.*`` tensors;
    other tensors in the file are ignored); returns its ``extra`` dict."""
    from safetensors import safe_open

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: camera-head checkpoint not found")
    with safe_open(str(p), framework="pt") as f:
        meta = f.metadata() or {}
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    if meta.get("vgmvs_format") != CAMERA_HEAD_FORMAT:
        raise CheckpointError(f"{p}: not a vgmvs camera-head checkpoint (format {meta.get('vgmvs_format')!r})")
    if meta.get("variant") != model.config.variant:
        raise CheckpointError(
            f"{p}: camera head of a {meta.get('variant')} model, this model is {model.config.variant}"
        )
    # other tensors in the file (e.g. an adapter's own state) are left to their owner
    sd = {k[len("camera_head.") :]: v for k, v in tensors.items() if k.startswith("camera_head.")}
    expected = {k: tuple(v.shape) for k, v in model.camera_head.state_dict().items()}
    missing, unexpected, shape = diff_state_dict(expected, sd)
    if missing or unexpected or shape:
        raise CheckpointError(format_mismatch(f"the camera head ({p})", missing, unexpected, shape))
    model.camera_head.load_state_dict(sd, strict=True)
    return json.loads(meta.get("extra", "{}"))


def has_aggregator(path: str | Path) -> bool:
    """Whether a ``save_camera_head`` file carries ``aggregator.*`` tensors (written ``with_aggregator``)."""
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        return any(k.startswith("aggregator.") for k in f.keys())


def load_aggregator(model: nn.Module, path: str | Path) -> None:
    """Load the ``aggregator.*`` tensors of a ``save_camera_head(..., with_aggregator=True)`` file into
    ``model.aggregator`` (strict: every key and shape must match the model's)."""
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        sd = {k[len("aggregator."):]: f.get_tensor(k) for k in f.keys() if k.startswith("aggregator.")}
    if not sd:
        raise CheckpointError(f"{path}: holds no aggregator tensors (a head-only fine-tune)")
    expected = {k: tuple(v.shape) for k, v in model.aggregator.state_dict().items()}
    missing, unexpected, shape = diff_state_dict(expected, sd)
    if missing or unexpected or shape:
        raise CheckpointError(format_mismatch(f"the aggregator ({path})", missing, unexpected, shape))
    model.aggregator.load_state_dict(sd, strict=True)
