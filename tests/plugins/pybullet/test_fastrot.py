"""The hot-path rotation helpers agree with vgmvs.se3 (the reference) to float64 rounding."""

import numpy as np
from scipy.spatial.transform import Rotation
from vgmvs_pybullet import fastrot

from vgmvs import se3


def test_matrix_to_quat_matches_se3_on_every_branch():
    """Random rotations plus the 180-degree turns about x, y, z (Shepperd's three non-trace branches, w = 0)."""
    Rs = [*Rotation.random(500, random_state=3).as_matrix(), np.eye(3),
          np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    for R in Rs:
        got, want = np.array(fastrot.matrix_to_quat_xyzw(R)), se3.matrix_to_quat_xyzw(R)
        assert got[3] >= 0.0
        if want[3] < 1e-9:  # w = 0: q and -q are the same rotation and both have w >= 0
            got = got if got @ want >= 0 else -got
        np.testing.assert_allclose(got, want, atol=1e-12)  # 1e-12 on unit-norm values: ~4500 ulps of slack
        np.testing.assert_allclose(fastrot.quat_xyzw_to_matrix(got), R, atol=1e-12)


def test_pos_quat_of_a_pose():
    T = se3.make(Rotation.from_rotvec([0.3, -1.2, 2.0]).as_matrix(), [0.1, -0.2, 0.3])
    pos, quat = fastrot.pos_quat_xyzw(T)
    p_ref, q_ref = se3.to_pos_quat_xyzw(T)
    assert pos == list(p_ref) and isinstance(quat, list)
    np.testing.assert_allclose(quat, q_ref, atol=1e-12)
