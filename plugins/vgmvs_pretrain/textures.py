"""Procedural textures, from plain to dense, so the pre-trained model sees every kind of surface.

Every generator takes a numpy Generator and a size and returns (size, size, 3) uint8 RGB.
"""

from __future__ import annotations

import numpy as np


def _colour(rng: np.random.Generator, dark: bool = False) -> np.ndarray:
    c = rng.uniform(0, 1, 3)
    return (c * (0.45 if dark else 1.0) * 255).astype(np.float32)


def _value_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """Smooth noise in [0, 1]: a random grid upsampled bicubically."""
    import cv2

    grid = rng.uniform(0, 1, (cells + 1, cells + 1)).astype(np.float32)
    return np.clip(cv2.resize(grid, (size, size), interpolation=cv2.INTER_CUBIC), 0, 1)


def plain(rng: np.random.Generator, size: int) -> np.ndarray:
    """One colour with faint noise (weakly textured surfaces, like the cable scenes)."""
    img = np.ones((size, size, 3), np.float32) * _colour(rng)
    img += rng.normal(0, 2.0, (size, size, 1))
    return np.clip(img, 0, 255).astype(np.uint8)


def noise(rng: np.random.Generator, size: int) -> np.ndarray:
    """Multi-octave value noise between two colours (wood, stone, fabric-like)."""
    a, b = _colour(rng), _colour(rng)
    n = sum(_value_noise(rng, size, c) / (i + 1) for i, c in enumerate((4, 16, 64)))
    n = (n - n.min()) / max(1e-6, n.max() - n.min())
    return (a * (1 - n[..., None]) + b * n[..., None]).astype(np.uint8)


def board(rng: np.random.Generator, size: int) -> np.ndarray:
    """Circuit-board-like: a dark base with traces, pads and components (dense texture)."""
    import cv2

    img = np.ones((size, size, 3), np.uint8) * _colour(rng, dark=True).astype(np.uint8)
    for _ in range(int(rng.integers(20, 80))):  # traces
        p = rng.integers(0, size, 2)
        q = p.copy()
        q[rng.integers(0, 2)] = rng.integers(0, size)
        cv2.line(img, tuple(int(v) for v in p), tuple(int(v) for v in q), _colour(rng).tolist(),
                 int(rng.integers(1, 4)))
    for _ in range(int(rng.integers(15, 60))):  # components and pads
        p = rng.integers(0, size, 2)
        wh = rng.integers(size // 64 + 2, size // 8, 2)
        cv2.rectangle(img, tuple(int(v) for v in p), tuple(int(v) for v in p + wh), _colour(rng).tolist(), -1)
    return img


def shapes(rng: np.random.Generator, size: int) -> np.ndarray:
    """Random circles, rectangles and lines on a background (medium density)."""
    import cv2

    img = np.ones((size, size, 3), np.uint8) * _colour(rng).astype(np.uint8)
    for _ in range(int(rng.integers(5, 40))):
        colour = _colour(rng).tolist()
        p = tuple(int(v) for v in rng.integers(0, size, 2))
        kind = rng.integers(0, 3)
        if kind == 0:
            cv2.circle(img, p, int(rng.integers(3, size // 6)), colour, -1)
        elif kind == 1:
            q = tuple(int(v) for v in rng.integers(0, size, 2))
            cv2.rectangle(img, p, q, colour, -1)
        else:
            q = tuple(int(v) for v in rng.integers(0, size, 2))
            cv2.line(img, p, q, colour, int(rng.integers(1, 6)))
    return img


def checker(rng: np.random.Generator, size: int) -> np.ndarray:
    """Checkerboard or stripes of random period (repetitive texture: a hard case for matching)."""
    period = int(rng.integers(8, 64))
    y, x = np.mgrid[0:size, 0:size]
    if rng.random() < 0.5:
        mask = ((x // period + y // period) % 2).astype(bool)
    else:
        mask = ((x // period) % 2).astype(bool)
    img = np.where(mask[..., None], _colour(rng), _colour(rng))
    return img.astype(np.uint8)


GENERATORS = {"plain": plain, "noise": noise, "board": board, "shapes": shapes, "checker": checker}
# How often each appears: dense textures dominate (they teach geometry), plain ones keep the model honest.
WEIGHTS = {"plain": 0.1, "noise": 0.25, "board": 0.3, "shapes": 0.25, "checker": 0.1}


def random_texture(rng: np.random.Generator, size: int) -> tuple[str, np.ndarray]:
    names = list(GENERATORS)
    name = names[rng.choice(len(names), p=[WEIGHTS[n] for n in names])]
    return name, GENERATORS[name](rng, size)
