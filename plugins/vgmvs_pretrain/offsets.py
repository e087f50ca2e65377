"""Camera offsets around a task scene's reference view: every state a servo loop can visit, at every scale.

Three kinds, mixed by ``p_approach`` and ``p_orbit``:

* *local* — a 6-DoF offset of the reference camera with a log-uniform translation (``t_local_m``) and a
  log-uniform rotation (``r_local_deg``), both directions uniform (tilted and orbit states included); beyond
  ``forward_limit_m`` the translation is flipped to the camera's back half-space (the tool would be in the
  scene in front of it).
* *approach* — the benchmark's start-pose construction (``vgmvs.perturbation``: back along a cone around the
  optical axis, look at the target, then a rotation) with a log-uniform distance (``t_approach_m``) and
  rotation (``r_approach_deg``), so the coarse regime of large starts is covered too.

* *orbit* — the reference camera turned about a pivot on its optical axis (at 0.6-1.4x the reference's scene
  scale) by a tilt that moves the camera by ``t_orbit_m`` (log-uniform), then a small extra rotation
  (``r_orbit_deg``): the translation-plus-tilt motions that keep the image centre in place, which a model that
  only centres the image cannot tell apart (the false fixed points of the probe's closed loop).

Log-uniform magnitudes give each decade of motion the same share of the data: the last millimetres matter as
much as the first decimetres.
"""

from __future__ import annotations

import math

import numpy as np

from vgmvs import se3
from vgmvs.perturbation import sample_direction_in_cone


def log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def random_unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def sample_local(T_w_c0: np.ndarray, rng: np.random.Generator, t_m: tuple[float, float],
                 r_deg: tuple[float, float], forward_limit_m: float) -> np.ndarray:
    t = random_unit(rng) * log_uniform(rng, *t_m)
    if t[2] > forward_limit_m:
        t[2] = -t[2]
    R = se3.rotvec_to_matrix(random_unit(rng) * math.radians(log_uniform(rng, *r_deg)))
    return T_w_c0 @ se3.make(R, t)


def sample_approach(T_w_c0: np.ndarray, look_at_w: np.ndarray, rng: np.random.Generator,
                    t_m: tuple[float, float], r_deg: tuple[float, float], cone_deg: float = 60.0) -> np.ndarray:
    away = -T_w_c0[:3, 2]
    eye = T_w_c0[:3, 3] + log_uniform(rng, *t_m) * sample_direction_in_cone(away, math.radians(cone_deg), rng)
    T_w_c = se3.look_at(eye, look_at_w, up=-T_w_c0[:3, 1])
    return T_w_c @ se3.make(se3.rotvec_to_matrix(random_unit(rng) * math.radians(log_uniform(rng, *r_deg))))


def sample_orbit(T_w_c0: np.ndarray, pivot_m: float, rng: np.random.Generator, t_m: tuple[float, float],
                 r_deg: tuple[float, float]) -> np.ndarray:
    distance = log_uniform(rng, *t_m)
    alpha = 2.0 * math.asin(min(1.0, distance / (2.0 * pivot_m)))  # the chord the camera centre moves along
    phi = rng.uniform(0.0, 2.0 * math.pi)
    tilt = se3.rotvec_to_matrix(alpha * np.array([math.cos(phi), math.sin(phi), 0.0]))
    T_c0_p = se3.make(None, np.array([0.0, 0.0, pivot_m]))
    extra = se3.rotvec_to_matrix(random_unit(rng) * math.radians(log_uniform(rng, *r_deg)))
    return T_w_c0 @ T_c0_p @ se3.make(tilt) @ se3.inv(T_c0_p) @ se3.make(extra)


def sample_offset_view(T_w_c0: np.ndarray, look_at_w: np.ndarray, rng: np.random.Generator, cfg,
                       scale_m: float = 0.13) -> np.ndarray:
    """One camera pose T_w_c drawn as described in the module docstring (``cfg``: a SceneDataConfig;
    ``scale_m``: the reference's scene scale, the orbit pivot's typical distance)."""
    u = rng.random()
    if u < cfg.p_orbit:
        return sample_orbit(T_w_c0, scale_m * rng.uniform(0.6, 1.4), rng, cfg.t_orbit_m, cfg.r_orbit_deg)
    if u < cfg.p_orbit + cfg.p_approach:
        return sample_approach(T_w_c0, look_at_w, rng, cfg.t_approach_m, cfg.r_approach_deg)
    return sample_local(T_w_c0, rng, cfg.t_local_m, cfg.r_local_deg, cfg.forward_limit_m)
