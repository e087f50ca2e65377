import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from vgmvs import se3

floats = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(floats, floats, floats).map(np.array)
angles = st.floats(0.0, 3.1, allow_nan=False)


@st.composite
def poses(draw):
    axis = draw(vec3)
    axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-3 else np.array([0.0, 0.0, 1.0])
    return se3.make(se3.rotvec_to_matrix(axis * draw(angles)), draw(vec3))


@given(poses())
def test_inverse_composes_to_identity(T):
    """T @ inv(T) is the identity."""
    np.testing.assert_allclose(T @ se3.inv(T), np.eye(4), atol=1e-12)


@given(poses(), poses(), poses())
def test_composition_is_associative(A, B, C):
    """compose(A, B, C) equals (A B) C and A (B C)."""
    np.testing.assert_allclose(se3.compose(A, B, C), (A @ B) @ C, atol=1e-12)
    np.testing.assert_allclose((A @ B) @ C, A @ (B @ C), atol=1e-12)


@given(poses())
def test_quaternion_round_trip_and_sign(T):
    """matrix -> XYZW (w >= 0) -> matrix is the identity map."""
    q = se3.matrix_to_quat_xyzw(T[:3, :3])
    assert q[3] >= 0
    np.testing.assert_allclose(se3.quat_xyzw_to_matrix(q), T[:3, :3], atol=1e-10)


def test_quaternion_is_xyzw():
    """90 deg about z is (0, 0, sin45, cos45) in XYZW."""
    q = se3.matrix_to_quat_xyzw(Rotation.from_euler("z", 90, degrees=True).as_matrix())
    np.testing.assert_allclose(q, [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)


def test_non_unit_quaternion_is_refused():
    import pytest

    with pytest.raises(ValueError, match="unit norm"):
        se3.quat_xyzw_to_matrix([0, 0, 0, 2.0])


@given(poses())
@settings(max_examples=50)
def test_exp_log_round_trip(T):
    """exp(log(T)) == T for rotations below pi."""
    np.testing.assert_allclose(se3.exp(se3.log(T)), T, atol=1e-9)


@given(poses())
def test_angle_of_identity_relative_is_zero(T):
    # not == 0.0: R^T R is I only to the last bit of the BLAS kernel's rounding; 1e-12 rad is still ~1e6 times
    # below the smallest rotation any test or config uses
    assert se3.angle_between(T, T) < 1e-12
    assert abs(se3.angle(T @ se3.inv(T))) < 1e-12


def test_angle_matches_construction():
    R = se3.rotvec_to_matrix([0.0, 0.3, 0.0])
    assert abs(se3.angle(R) - 0.3) < 1e-12


@given(poses(), poses())
def test_interpolation_endpoints_and_midpoint(A, B):
    """alpha=0 gives A, alpha=1 gives B; the midpoint halves the relative rotation."""
    np.testing.assert_allclose(se3.interpolate(A, B, 0.0), A, atol=1e-9)
    np.testing.assert_allclose(se3.interpolate(A, B, 1.0), B, atol=1e-9)
    M = se3.interpolate(A, B, 0.5)
    assert abs(se3.angle_between(A, M) - se3.angle_between(M, B)) < 1e-7
    np.testing.assert_allclose(M[:3, 3], (A[:3, 3] + B[:3, 3]) / 2, atol=1e-12)


def test_look_at_points_the_optical_axis_at_the_target():
    T_w_c = se3.look_at([0.3, 0.1, 0.5], [0.0, 0.0, 0.0])
    target_c = se3.inv(T_w_c) @ np.array([0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(target_c[:2], 0.0, atol=1e-12)
    assert target_c[2] > 0
    assert np.linalg.det(T_w_c[:3, :3]) > 0.999999
    # world up appears up in the image: camera -y has a positive world-z component
    assert -T_w_c[2, 1] > 0


def test_integrate_twist_pure_translation_and_rotation():
    """A twist held for dt moves v*dt for pure translation and rotates w*dt for pure rotation."""
    T = se3.integrate_twist([0.1, -0.2, 0.05, 0, 0, 0], 0.5)
    np.testing.assert_allclose(T[:3, 3], [0.05, -0.1, 0.025], atol=1e-12)
    T = se3.integrate_twist([0, 0, 0, 0, 0, 0.4], 0.5)
    assert abs(se3.angle(T) - 0.2) < 1e-12
    np.testing.assert_allclose(T[:3, 3], 0.0, atol=1e-12)


def test_integrate_twist_matches_fine_euler_steps():
    """exp(xi dt) equals many small body-frame steps of the same twist."""
    xi = np.array([0.1, 0.02, -0.05, 0.3, -0.2, 0.5])
    T = np.eye(4)
    n = 20000
    for _ in range(n):
        T = T @ se3.make(np.eye(3) + se3._skew(xi[3:] / n), xi[:3] / n)
    np.testing.assert_allclose(se3.integrate_twist(xi, 1.0), T, atol=1e-4)


def test_scale_motion_keeps_direction():
    T = se3.make(se3.rotvec_to_matrix([0.2, 0, 0]), [0.1, 0.0, 0.0])
    S = se3.scale_motion(T, 0.5)
    np.testing.assert_allclose(S[:3, 3], [0.05, 0, 0])
    assert abs(se3.angle(S) - 0.1) < 1e-12
