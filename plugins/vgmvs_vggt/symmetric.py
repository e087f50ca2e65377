"""Symmetric inference: average the two frame orders of a pair on SE(3) and measure how much they disagree.

The pass (reference, current) predicts ``T_c_c0``; the swapped pass (current, reference) predicts the reference
camera's extrinsic with the *current* camera as the world, i.e. ``T_c0_c``, so its estimate of ``T_c_c0`` is
``inv(T_c0_c)``. A network that is exactly self-consistent gives the same pose both ways; a learned bias that
appears in both orders (e.g. a constant offset at the goal, where both images are the same) enters the two
estimates with opposite signs and cancels in the average. No torch here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vgmvs import se3


def symmetric_mean(T_fwd: np.ndarray, T_bwd: np.ndarray) -> np.ndarray:
    """The SE(3) geodesic midpoint ``T_fwd exp(log(inv(T_fwd) T_bwd) / 2)`` of two estimates of one pose.

    Its rotation is the SO(3) midpoint (slerp at 1/2); its translation equals the arithmetic mean when the two
    rotations agree and otherwise follows the screw motion between them. Unlike (slerp, mean of t) it is
    equivariant under inversion, so swapping the roles of the two images inverts the symmetric estimate, and
    it removes a bias exactly: ``symmetric_mean(B, inv(B)) = I`` for any B, rotation included.
    """
    return T_fwd @ se3.exp(0.5 * se3.log(se3.inv(T_fwd) @ T_bwd))


def disagreement(T_fwd: np.ndarray, T_bwd: np.ndarray) -> dict[str, Any]:
    """JSON-friendly disagreement of two estimates of ``T_c_c0``.

    * ``sym_dt``: |t_fwd - t_bwd| in the estimates' translation units (the model's units before a metric
      adapter; ``sim3`` rescales it with t, so after it metres);
    * ``sym_dR_deg``: the geodesic angle between the two rotations (degrees);
    * ``confidence``: ``1 - max(sym_dt / (|t_fwd| + |t_bwd|), dR / (angle_fwd + angle_bwd))`` in [0, 1],
      scale-free (unchanged by ``sim3``): 1 when both orders agree exactly, 0 when they point opposite ways
      (0/0 counts as agreement). Near the goal, where both estimates are small, it is dominated by the
      network's bias (a bias that cancels in the mean gives confidence 0), so gate convergence on the
      absolute ``sym_dt`` / ``sym_dR_deg`` instead (``loop.max_disagreement_mm`` / ``_deg``).
    """
    dt = float(np.linalg.norm(T_fwd[:3, 3] - T_bwd[:3, 3]))
    dR = se3.angle_between(T_fwd, T_bwd)
    st = float(np.linalg.norm(T_fwd[:3, 3]) + np.linalg.norm(T_bwd[:3, 3]))
    sR = se3.angle(T_fwd) + se3.angle(T_bwd)
    rel_t = dt / st if st > 0 else 0.0
    rel_R = dR / sR if sR > 0 else 0.0
    return {"sym_dt": dt, "sym_dR_deg": math.degrees(dR), "confidence": float(1.0 - min(1.0, max(rel_t, rel_R)))}
