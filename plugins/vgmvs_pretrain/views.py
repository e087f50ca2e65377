"""Camera views around a look-at point at servoing distances, like the states a servo loop visits.

Per scene: one *anchor* view (a plausible reference: above the table, looking at the point) and views
around it drawn from the same start-pose sampler the benchmark uses (``vgmvs.perturbation``), plus near
views within 2 cm / 2 deg where the last millimetres of servoing happen.
"""

from __future__ import annotations

import math

import numpy as np

from vgmvs import se3
from vgmvs.perturbation import sample_direction_in_cone, sample_start_camera

# share of the non-anchor views per kind
VIEW_MIX = {"near": 0.3, "small": 0.45, "large": 0.25}


def sample_anchor(rng: np.random.Generator,
                  distance_m: tuple[float, float] = (0.08, 0.35)) -> tuple[np.ndarray, np.ndarray]:
    """(T_w_c anchor, look-at point): above the table, looking at a point near its centre, random roll."""
    look_at = np.array([*rng.uniform(-0.05, 0.05, 2), 0.0])
    direction = sample_direction_in_cone(np.array([0.0, 0.0, 1.0]), math.radians(40.0), rng)
    eye = look_at + rng.uniform(*distance_m) * direction
    yaw = rng.uniform(-math.pi, math.pi)
    up = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    T_w_c = se3.look_at(eye, look_at, up=up)
    jitter = se3.rotvec_to_matrix(rng.normal(0, math.radians(1.5), 3))
    return T_w_c @ se3.make(jitter), look_at


def sample_near(T_w_c0: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Within 2 cm and 2 deg of the anchor, in a random direction."""
    t = rng.normal(size=3)
    t *= rng.uniform(0, 0.02) / np.linalg.norm(t)
    r = rng.normal(size=3)
    r *= math.radians(rng.uniform(0, 2.0)) / np.linalg.norm(r)
    return T_w_c0 @ se3.make(se3.rotvec_to_matrix(r), t)


def sample_views(rng: np.random.Generator, n_views: int) -> tuple[list[np.ndarray], np.ndarray]:
    """n_views camera poses T_w_c (index 0 is the anchor) and the look-at point."""
    anchor, look_at = sample_anchor(rng)
    views = [anchor]
    kinds = list(VIEW_MIX)
    while len(views) < n_views:
        kind = kinds[rng.choice(len(kinds), p=[VIEW_MIX[k] for k in kinds])]
        T = sample_near(anchor, rng) if kind == "near" else sample_start_camera(anchor, look_at, kind, rng)
        if T[2, 3] > 0.03:  # keep the camera above the table and its objects
            views.append(T)
    return views, look_at
