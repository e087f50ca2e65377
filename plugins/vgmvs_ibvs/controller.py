"""The point-feature IBVS law shared by ORB-IBVS and ART-VS (paper Sec. IV-A).

v_c = -lambda L+ e with e = s - s* (normalized coordinates); the camera twist is held for the control period
dt (``se3.integrate_twist``: T_c_c' = exp(v_c dt)) and expressed in the end-effector frame,
T_e_e0 = T_e_c @ T_c_c' @ inv(T_e_c), so that every method shares the same Cartesian controller.
"""

from __future__ import annotations

import numpy as np

from vgmvs import se3
from vgmvs.interfaces import Controller
from vgmvs.types import Estimate, EstimationError, PointFeatures
from vgmvs_ibvs.config import AdaptiveGain, IbvsConfig
from vgmvs_ibvs.interaction import point_interaction


def adaptive_gain(x: float, g: AdaptiveGain) -> float:
    """lambda(x) = (l0 - linf) exp(-dl0 x / (l0 - linf)) + linf (1/s)."""
    d = g.l0 - g.linf
    return d * float(np.exp(-g.dl0 * x / d)) + g.linf


def _pick_depth(primary: np.ndarray | None, secondary: np.ndarray | None, constant: float, n: int) -> np.ndarray:
    """Per point: primary depth where valid, else secondary, else the constant."""
    Z = np.full(n, np.nan)
    for src in (primary, secondary):
        if src is None:
            continue
        src = np.asarray(src, dtype=np.float64).reshape(n)
        use = ~(np.isfinite(Z) & (Z > 0)) & np.isfinite(src) & (src > 0)
        Z[use] = src[use]
    Z[~(np.isfinite(Z) & (Z > 0))] = constant
    return Z


def saturate_twist(v_c: np.ndarray, max_linear: float, max_angular: float) -> np.ndarray:
    """Scale the whole twist by one factor so |v| <= max_linear and |w| <= max_angular (direction kept)."""
    nv, nw = float(np.linalg.norm(v_c[:3])), float(np.linalg.norm(v_c[3:]))
    factor = min(1.0, max_linear / nv if nv > 0 else 1.0, max_angular / nw if nw > 0 else 1.0)
    return v_c * factor


class IbvsController(Controller):
    """Point-feature IBVS: PointFeatures -> camera twist -> T_e_e0 for one control period."""

    name = "ibvs"
    config: IbvsConfig

    def __init__(self, config: IbvsConfig, *, T_e_c: np.ndarray, dt: float) -> None:
        super().__init__(config, T_e_c=T_e_c, dt=dt)
        self._v_prev: np.ndarray | None = None
        self.last_twist: np.ndarray | None = None  # (6,) camera twist (m/s, rad/s) of the latest call
        self.last_gain: float | None = None

    def reset(self) -> None:
        self._v_prev = None
        self.last_twist = None
        self.last_gain = None

    def interaction_matrix(self, f: PointFeatures) -> np.ndarray:
        """(2N, 6) L per the configured choice; depths fall back per point (Z -> Z* -> constant)."""
        c = self.config
        n = len(f.s)
        const = c.depth_constant_m
        if c.interaction == "desired":
            return point_interaction(f.s_star, _pick_depth(f.Z_star, f.Z, const, n))
        if c.depth_fallback == "desired":
            Z = _pick_depth(f.Z, f.Z_star, const, n)
        else:
            Z = _pick_depth(f.Z, None, const, n)
        L = point_interaction(f.s, Z)
        if c.interaction == "mean":
            L = 0.5 * (L + point_interaction(f.s_star, _pick_depth(f.Z_star, f.Z, const, n)))
        return L

    def twist(self, f: PointFeatures) -> np.ndarray:
        """Camera twist v_c = (v, w) in m/s and rad/s, after gain, saturation and smoothing."""
        c = self.config
        s = np.asarray(f.s, dtype=np.float64).reshape(-1, 2)
        s_star = np.asarray(f.s_star, dtype=np.float64).reshape(-1, 2)
        if len(s) != len(s_star):
            raise ValueError(f"PointFeatures has {len(s)} current but {len(s_star)} desired points")
        if len(s) < c.min_points:
            raise EstimationError(f"{len(s)} points, the IBVS law needs {c.min_points}", reason="few_features")
        e = (s - s_star).reshape(-1)
        L = self.interaction_matrix(f)
        gain = adaptive_gain(float(np.max(np.abs(e))), c.adaptive) if c.adaptive else c.gain
        v = -gain * (np.linalg.pinv(L) @ e)
        v = saturate_twist(v, c.max_linear_speed, c.max_angular_speed)
        if c.ema_alpha < 1.0 and self._v_prev is not None:
            v = c.ema_alpha * v + (1.0 - c.ema_alpha) * self._v_prev
        self._v_prev = v
        self.last_twist = v
        self.last_gain = gain
        return v

    def increment(self, estimate: Estimate) -> np.ndarray:
        if not isinstance(estimate, PointFeatures):
            raise EstimationError(f"ibvs needs PointFeatures, got {type(estimate).__name__}", "wrong_estimate")
        T_c_c1 = se3.integrate_twist(self.twist(estimate), self.dt)  # camera displacement over one period
        return self.T_e_c @ T_c_c1 @ se3.inv(self.T_e_c)  # same conjugation as eq:cam_to_ee
