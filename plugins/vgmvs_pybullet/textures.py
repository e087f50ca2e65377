"""Procedural textures for scenes (drawn by the project, no downloaded assets), cached as small PNGs."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from vgmvs_pybullet.scene_spec import TextureSpec


def _value_noise(size: int, cell: float, rng: np.random.Generator) -> np.ndarray:
    """Smooth noise in [0, 1]: bilinear interpolation of a random grid with ``cell`` pixels per cell."""
    import cv2

    n = max(2, int(round(size / max(cell, 1.0))) + 1)
    grid = rng.random((n, n)).astype(np.float32)
    return cv2.resize(grid, (size, size), interpolation=cv2.INTER_CUBIC).clip(0, 1)


def make_texture(spec: TextureSpec) -> np.ndarray:
    """(size, size, 3) uint8 RGB image for a texture spec."""
    import cv2

    rng = np.random.default_rng(spec.seed)
    s = spec.size
    base = np.array(spec.color, dtype=np.float32)
    other = np.array(spec.color2 if spec.color2 is not None else spec.color, dtype=np.float32)
    if spec.kind == "flat":
        img = np.broadcast_to(base, (s, s, 3)).copy()
    elif spec.kind == "noise":
        n = 0.6 * _value_noise(s, spec.scale_px, rng) + 0.4 * _value_noise(s, spec.scale_px / 4, rng)
        img = base * (1.0 + spec.contrast * (n[..., None] - 0.5) * 2.0)
    elif spec.kind == "brushed":
        streak = rng.normal(0.0, 1.0, (1, s)).astype(np.float32)
        streak = cv2.GaussianBlur(np.repeat(streak, s, 0), (0, 0), sigmaX=1.5, sigmaY=spec.scale_px)
        streak /= max(float(np.abs(streak).max()), 1e-6)
        img = base * (1.0 + spec.contrast * streak[..., None])
    elif spec.kind == "checker":
        k = max(1, int(spec.scale_px))
        yy, xx = np.mgrid[0:s, 0:s]
        mask = ((xx // k + yy // k) % 2).astype(np.float32)[..., None]
        img = base * (1 - mask) + other * mask
    elif spec.kind == "pcb":
        n = _value_noise(s, spec.scale_px, rng)
        img = base * (1.0 + spec.contrast * (n[..., None] - 0.5))
        trace = other
        for _ in range(int(spec.density)):  # copper traces: axis-aligned polylines
            x, y = rng.integers(0, s, 2)
            for _ in range(rng.integers(2, 5)):
                if rng.random() < 0.5:
                    x2, y2 = int(rng.integers(0, s)), int(y)
                else:
                    x2, y2 = int(x), int(rng.integers(0, s))
                cv2.line(img, (int(x), int(y)), (x2, y2), trace.tolist(), int(rng.integers(1, 3)))
                x, y = x2, y2
        for _ in range(int(spec.density) * 2):  # vias / pads
            cv2.circle(img, tuple(int(v) for v in rng.integers(0, s, 2)), int(rng.integers(1, 4)),
                       (200.0, 190.0, 120.0), -1)
        for _ in range(int(spec.density) // 2):  # silkscreen marks
            x, y = (int(v) for v in rng.integers(0, s - 12, 2))
            cv2.rectangle(img, (x, y), (x + int(rng.integers(4, 12)), y + int(rng.integers(3, 8))),
                          (235.0, 235.0, 230.0), 1)
    else:  # pragma: no cover - pydantic restricts kind
        raise ValueError(f"texture kind {spec.kind!r} unknown")
    return np.clip(img, 0, 255).astype(np.uint8)


def texture_cache_dir() -> Path:
    root = os.environ.get("VGMVS_CACHE") or os.path.join(tempfile.gettempdir(), "vgmvs_cache")
    path = Path(root) / "textures"
    path.mkdir(parents=True, exist_ok=True)
    return path


def texture_file(spec: TextureSpec, base_dir: Path | None = None) -> Path:
    """PNG path for the spec: the user's image (``kind: image``) or a generated one, cached by content hash."""
    if spec.kind == "image":
        if spec.path is None:
            raise ValueError("texture kind 'image' needs a path")
        path = Path(spec.path)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise FileNotFoundError(f"texture image {path} not found")
        return path
    key = hashlib.sha1(json.dumps(spec.model_dump(), sort_keys=True).encode()).hexdigest()[:16]
    path = texture_cache_dir() / f"{spec.kind}_{key}.png"
    if not path.is_file():
        import cv2

        tmp = path.with_suffix(f".{os.getpid()}.tmp.png")
        cv2.imwrite(str(tmp), cv2.cvtColor(make_texture(spec), cv2.COLOR_RGB2BGR))
        os.replace(tmp, path)
    return path
