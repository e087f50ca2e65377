"""DINOv2 ViT-S/14 and ViT-B/14 (official release, no registers) built from the VGGT plugin's DINOv2 module.

``vgmvs_vggt.dinov2.DinoV2`` is the project's DINOv2 implementation (public key names: ``cls_token``,
``pos_embed``, ``mask_token``, ``patch_embed.proj.*``, ``blocks.N.{norm1, attn.qkv, attn.proj, ls1.gamma,
norm2, mlp.fc1, mlp.fc2, ls2.gamma}``, ``norm.*``); with zero register tokens and the release's settings
(518 px pos-embed grid, interpolation offset 0.1, no antialias) it is the layout of
``dinov2_vits14_pretrain.pth`` / ``dinov2_vitb14_pretrain.pth``, so those load with ``strict=True``.

Note: for non-square inputs upstream DINOv2 resamples the positional grid as (w, h) where the tokens are
(h, w); the VGGT module resamples it as (h, w). Both agree for square inputs, which is what ART-VS uses.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

ARCHS: dict[str, dict[str, int]] = {
    "vits14": {"embed_dim": 384, "depth": 12, "num_heads": 6},
    "vitb14": {"embed_dim": 768, "depth": 12, "num_heads": 12},
}
PATCH = 14
IMG_SIZE = 518  # the release's pos-embed grid: (518 / 14)^2 = 37^2 patches + 1 cls


def official_key_shapes(arch: str | dict[str, int]) -> dict[str, tuple[int, ...]]:
    """Every key and shape of the official DINOv2 checkpoint for ``arch`` (written from the release layout)."""
    spec = ARCHS[arch] if isinstance(arch, str) else arch
    C, depth = spec["embed_dim"], spec["depth"]
    n_pos = (IMG_SIZE // PATCH) ** 2 + 1
    keys: dict[str, tuple[int, ...]] = {
        "cls_token": (1, 1, C),
        "pos_embed": (1, n_pos, C),
        "mask_token": (1, C),
        "patch_embed.proj.weight": (C, 3, PATCH, PATCH),
        "patch_embed.proj.bias": (C,),
    }
    for i in range(depth):
        b = f"blocks.{i}."
        keys.update({
            b + "norm1.weight": (C,), b + "norm1.bias": (C,),
            b + "attn.qkv.weight": (3 * C, C), b + "attn.qkv.bias": (3 * C,),
            b + "attn.proj.weight": (C, C), b + "attn.proj.bias": (C,),
            b + "ls1.gamma": (C,),
            b + "norm2.weight": (C,), b + "norm2.bias": (C,),
            b + "mlp.fc1.weight": (4 * C, C), b + "mlp.fc1.bias": (4 * C,),
            b + "mlp.fc2.weight": (C, 4 * C), b + "mlp.fc2.bias": (C,),
            b + "ls2.gamma": (C,),
        })
    keys["norm.weight"] = (C,)
    keys["norm.bias"] = (C,)
    return keys


def build_dinov2(arch: str | dict[str, int] = "vits14"):
    """An uninitialised DINOv2 ViT (torch module) whose forward maps [N, 3, H, W] -> patch tokens [N, HW/196, C]."""
    try:
        from vgmvs_vggt.config import DinoV2Config
        from vgmvs_vggt.dinov2 import DinoV2
    except ImportError as exc:  # pragma: no cover - the vggt plugin ships with vgmvs
        raise ImportError(f"the dinov2 descriptor reuses vgmvs_vggt's DINOv2 module, which failed to import: "
                          f"{exc}") from exc
    if isinstance(arch, str) and arch not in ARCHS:
        raise ValueError(f"unknown DINOv2 arch {arch!r}; choose one of {', '.join(ARCHS)}")
    spec = ARCHS[arch] if isinstance(arch, str) else arch
    cfg = DinoV2Config(depth=spec["depth"], num_heads=spec["num_heads"], img_size=IMG_SIZE,
                       interpolate_offset=0.1, interpolate_antialias=False)
    return DinoV2(cfg, patch_size=PATCH, embed_dim=spec["embed_dim"], num_register_tokens=0)


def read_state_dict(path: str | Path) -> dict[str, Any]:
    """A state dict from a local ``.pth``/``.pt`` (torch.load, weights_only) or ``.safetensors`` file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: DINOv2 checkpoint not found; point estimator.descriptor.checkpoint at "
                                "a local dinov2_vits14_pretrain.pth (no weights are downloaded)")
    if path.suffix == ".safetensors":
        from safetensors.torch import load_file

        return load_file(str(path))
    import torch

    sd = torch.load(str(path), map_location="cpu", weights_only=True)
    for wrapper in ("model", "state_dict", "teacher"):
        if isinstance(sd, dict) and wrapper in sd and isinstance(sd[wrapper], dict) and "cls_token" not in sd:
            sd = sd[wrapper]
    return sd


def load_dinov2(path: str | Path, arch: str | dict[str, int] = "vits14"):
    """Build ``arch`` and load the checkpoint at ``path`` with strict=True; eval mode, on CPU."""
    model = build_dinov2(arch)
    model.load_state_dict(read_state_dict(path), strict=True)
    return model.eval()
