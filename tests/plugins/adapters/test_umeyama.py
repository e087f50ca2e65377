"""The closed-form scale + rotation fit (eq:sim3_solution) against known ground truth."""

import numpy as np
import pytest
from vgmvs_adapters.umeyama import DegenerateDataError, fit_scale_only, fit_scale_rotation

from vgmvs import se3


def _distorted(rng, n=200, s=2.7, rotvec=(0.2, -0.4, 0.3), noise=0.0):
    t_true = rng.uniform(-0.1, 0.1, (n, 3))
    R = se3.rotvec_to_matrix(np.array(rotvec))
    # t_true = s R t_pred  <=>  t_pred = R^T t_true / s
    t_pred = t_true @ R / s + rng.normal(0, noise, (n, 3))
    return t_pred, t_true, s, R


def test_recovers_known_scale_and_rotation_with_noise():
    """Noisy synthetic data: s and R come back to within the noise level."""
    rng = np.random.default_rng(1)
    t_pred, t_true, s, R = _distorted(rng, n=500, noise=2e-4)
    fit = fit_scale_rotation(t_pred, t_true)
    assert fit.s == pytest.approx(s, rel=5e-3)
    assert np.degrees(se3.angle_between(fit.R, R)) < 0.3
    assert np.linalg.det(fit.R) == pytest.approx(1.0)


def test_exact_data_is_fitted_exactly():
    rng = np.random.default_rng(2)
    t_pred, t_true, s, R = _distorted(rng, n=20, s=0.37, rotvec=(1.0, 2.0, -0.5))
    fit = fit_scale_rotation(t_pred, t_true)
    np.testing.assert_allclose(fit.apply_translation(t_pred), t_true, atol=1e-9)
    assert fit.s == pytest.approx(0.37, rel=1e-9)


def test_reflection_is_not_returned_for_planar_data():
    """Coplanar translations: the det correction keeps R a proper rotation (not a mirror)."""
    rng = np.random.default_rng(3)
    t_true = np.c_[rng.uniform(-0.1, 0.1, (50, 2)), np.zeros(50)]
    R = se3.rotvec_to_matrix([0.0, 0.3, 0.0])
    fit = fit_scale_rotation(t_true @ R / 2.0, t_true)
    assert np.linalg.det(fit.R) > 0
    assert np.degrees(se3.angle_between(fit.R, R)) < 1e-6


def test_refuses_too_few_pairs():
    rng = np.random.default_rng(4)
    t_pred, t_true, *_ = _distorted(rng, n=2)
    with pytest.raises(DegenerateDataError, match="at least 3 pairs"):
        fit_scale_rotation(t_pred, t_true)


def test_refuses_zero_translations():
    with pytest.raises(DegenerateDataError, match="non-zero translations"):
        fit_scale_rotation(np.zeros((30, 3)), np.zeros((30, 3)))
    rng = np.random.default_rng(5)
    with pytest.raises(DegenerateDataError, match="non-zero translations"):
        fit_scale_rotation(rng.normal(size=(30, 3)), np.zeros((30, 3)))


def test_refuses_collinear_translations():
    d = np.array([0.3, -0.2, 0.9])
    k = np.linspace(-1, 1, 30)[:, None]
    with pytest.raises(DegenerateDataError, match="collinear"):
        fit_scale_rotation(k * d, 2 * k * d)


def test_refuses_nan():
    t = np.random.default_rng(6).normal(size=(10, 3))
    t[3, 1] = np.nan
    with pytest.raises(DegenerateDataError, match="NaN"):
        fit_scale_rotation(t, t)


def test_scale_only_is_least_squares():
    rng = np.random.default_rng(7)
    t = rng.normal(size=(40, 3))
    assert fit_scale_only(t, 3.0 * t) == pytest.approx(3.0)
