"""Closed-form scale + rotation alignment of translation vectors (paper eqs. eq:sim3_objective, eq:sim3_solution).

Both sets of translations are relative to the same reference view, so the correction keeps the origin: no
translation term, only a scale ``s > 0`` and a rotation ``R`` minimising ``sum_k |s R t_hat_k - t_k|^2``.
With ``H = sum_k t_hat_k t_k^T = U S V^T``::

    R = V diag(1, 1, det(V U^T)) U^T
    s = sum_k <R t_hat_k, t_k> / (sum_k |t_hat_k|^2 + eps)

Pure numpy; no torch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Below this ratio of the second to the first singular value of H, the translations span a line only and the
# rotation about that line is not determined by the data.
COLLINEAR_RATIO = 1e-6


class DegenerateDataError(ValueError):
    """The data cannot determine a scale and a rotation (too few pairs, zero or collinear translations)."""


@dataclass
class ScaleRotation:
    """Result of ``fit_scale_rotation``: ``t_true ~ s R t_pred``."""

    s: float
    R: np.ndarray  # (3, 3)
    singular_values: np.ndarray  # (3,) of H, a conditioning diagnostic
    n_pairs: int

    def apply_translation(self, t_pred: np.ndarray) -> np.ndarray:
        """(..., 3) predicted translations -> s R t."""
        return self.s * np.asarray(t_pred, dtype=np.float64) @ self.R.T


def fit_scale_rotation(
    t_pred: np.ndarray,
    t_true: np.ndarray,
    *,
    eps: float = 1e-12,
    min_pairs: int = 3,
    min_translation: float = 1e-6,
) -> ScaleRotation:
    """Fit ``s, R`` with ``t_true ~ s R t_pred`` (eq:sim3_solution).

    :param t_pred: (K, 3) predicted (up-to-scale) translations.
    :param t_true: (K, 3) ground-truth translations in the same (camera) frame, metres.
    :param eps: the small constant of eq:sim3_solution added to the denominator of s (units of t_pred^2).
    :param min_pairs: fewest pairs with non-zero translations (both predicted and true) to accept.
    :param min_translation: translations shorter than this (either side) do not count as informative.
    :raises DegenerateDataError: too few pairs, (nearly) zero translations, collinear translations, NaN.
    """
    t_pred = np.asarray(t_pred, dtype=np.float64)
    t_true = np.asarray(t_true, dtype=np.float64)
    if t_pred.ndim != 2 or t_pred.shape[1] != 3 or t_pred.shape != t_true.shape:
        raise ValueError(f"expected two (K, 3) arrays of equal shape, got {t_pred.shape} and {t_true.shape}")
    bad = ~(np.isfinite(t_pred).all(axis=1) & np.isfinite(t_true).all(axis=1))
    if bad.any():
        raise DegenerateDataError(f"{int(bad.sum())} of {len(t_pred)} pairs contain NaN or inf; drop them first")
    informative = (np.linalg.norm(t_pred, axis=1) >= min_translation) & (
        np.linalg.norm(t_true, axis=1) >= min_translation
    )
    n_inf = int(informative.sum())
    if len(t_pred) < min_pairs or n_inf < min_pairs:
        raise DegenerateDataError(
            f"need at least {min_pairs} pairs with non-zero translations (|t| >= {min_translation:g}) to fit a "
            f"scale and a rotation, got {n_inf} of {len(t_pred)} pairs; record images farther from the reference "
            "or lower min_pairs"
        )
    H = t_pred.T @ t_true  # sum_k t_hat_k t_k^T
    U, S, Vt = np.linalg.svd(H)
    if S[0] <= 0 or S[1] / S[0] < COLLINEAR_RATIO:
        raise DegenerateDataError(
            f"the translations are collinear (singular values of H: {S.tolist()}), so the rotation about their "
            "common direction is undetermined; use data that moves along more than one direction"
        )
    V = Vt.T
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(V @ U.T)) or 1.0])
    R = V @ D @ U.T
    s = float(np.sum((t_pred @ R.T) * t_true) / (np.sum(t_pred**2) + eps))
    if not s > 0:
        raise DegenerateDataError(
            f"the fitted scale is {s:.3g} (not > 0): predicted and true translations do not agree in direction"
        )
    return ScaleRotation(s=s, R=R, singular_values=S, n_pairs=len(t_pred))


def fit_scale_only(t_pred: np.ndarray, t_true: np.ndarray, eps: float = 1e-12) -> float:
    """Least-squares scale with R = I (the 'after scale alignment' baseline)."""
    t_pred = np.asarray(t_pred, dtype=np.float64)
    t_true = np.asarray(t_true, dtype=np.float64)
    return float(np.sum(t_pred * t_true) / (np.sum(t_pred**2) + eps))
