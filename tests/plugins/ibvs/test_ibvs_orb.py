"""ORB-IBVS: matches are geometrically right, failures are data, and the loop converges on a textured plane."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from vgmvs_ibvs.config import IbvsConfig, OrbIbvsConfig
from vgmvs_ibvs.features import grid_select
from vgmvs_ibvs.orb import OrbIbvsEstimator
from vgmvs_ibvs.synthetic import PlaneCamera, looking_down

from vgmvs import se3
from vgmvs.config import LoopConfig
from vgmvs.types import EstimationError, Frame

sys.path.insert(0, str(Path(__file__).parent))
from ibvs_helpers import servo_on_plane  # noqa: E402


@pytest.fixture(scope="module")
def camera():
    return PlaneCamera((240, 320), fx=300.0)


def _reprojection_px(f, T_c1_c0: np.ndarray, fx: float) -> np.ndarray:
    """Pixel distance between each current point and its reference point moved by the true motion."""
    P0 = np.c_[f.s_star * f.Z_star[:, None], f.Z_star]
    P1 = P0 @ T_c1_c0[:3, :3].T + T_c1_c0[:3, 3]
    return np.linalg.norm(P1[:, :2] / P1[:, 2:] - f.s, axis=1) * fx


@pytest.mark.parametrize("geometric,matching", [("fundamental", "ratio"), ("homography", "cross_check")])
def test_orb_matches_follow_the_true_motion(camera, geometric, matching):
    """Kept points reproject within 2 px (median < 1 px) under the true pose; depths equal the truth."""
    T_w_c0 = looking_down(0.2)
    T_w_c1 = T_w_c0 @ se3.make(se3.rotvec_to_matrix(np.radians([3, -2, 6])), [0.01, 0.005, -0.02])
    est = OrbIbvsEstimator(OrbIbvsConfig(geometric=geometric, matching=matching))
    est.set_reference(camera.render(T_w_c0))
    f = est.estimate(camera.render(T_w_c1))
    assert len(f.s) >= 50
    err = _reprojection_px(f, se3.inv(T_w_c1) @ T_w_c0, camera.K[0, 0])
    assert np.median(err) < 1.0 and np.max(err) < 2.5, np.sort(err)[-5:]
    P1 = np.c_[f.s_star * f.Z_star[:, None], f.Z_star] @ (se3.inv(T_w_c1) @ T_w_c0)[:3, :3].T
    np.testing.assert_allclose(f.Z, P1[:, 2] + (se3.inv(T_w_c1) @ T_w_c0)[2, 3], atol=5e-4)


def test_orb_grid_spreads_points(camera):
    """No grid cell holds more than per_cell points."""
    est = OrbIbvsEstimator(OrbIbvsConfig(grid=(4, 4), per_cell=3))
    est.set_reference(camera.render(looking_down(0.2)))
    f = est.estimate(camera.render(looking_down(0.2, (0.005, 0.0))))
    cells = (np.clip(f.uv[:, 1] * 4 / 240, 0, 3).astype(int) * 4 + np.clip(f.uv[:, 0] * 4 / 320, 0, 3).astype(int))
    assert np.bincount(cells).max() <= 3
    assert len(np.unique(cells)) >= 12


def test_grid_select_keeps_best_per_cell():
    """Within a cell the lowest scores survive; the global cap keeps the best overall."""
    uv = np.array([[1, 1], [2, 2], [3, 3], [60, 60], [61, 61]], dtype=float)
    score = np.array([5.0, 1.0, 3.0, 2.0, 9.0])
    np.testing.assert_array_equal(grid_select(uv, score, (64, 64), (2, 2), 2, 10), [1, 2, 3, 4])
    np.testing.assert_array_equal(grid_select(uv, score, (64, 64), (2, 2), 2, 2), [1, 3])


def test_textureless_image_fails_as_data():
    """A uniform image has no ORB keypoints: EstimationError(reason="few_features"), no crash."""
    K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])
    blank = Frame(rgb=np.full((240, 320, 3), 128, np.uint8), K=K, timestamp=0.0)
    est = OrbIbvsEstimator(OrbIbvsConfig())
    est.set_reference(blank)
    with pytest.raises(EstimationError) as exc:
        est.estimate(blank)
    assert exc.value.reason == "few_features"


def test_orb_ibvs_converges_on_textured_plane():
    """From 2.7 cm / 6 deg, ORB-IBVS servoes to < 1.5 mm and < 0.5 deg of the true target (gain 30/s, 30 Hz)."""
    T_c0_c = se3.make(se3.rotvec_to_matrix(np.radians([3, -2, 5])), [0.015, -0.01, -0.02])
    reason, records, T_err = servo_on_plane(OrbIbvsEstimator(OrbIbvsConfig()), T_c0_c, IbvsConfig(gain=30.0),
                                            LoopConfig(timeout_s=10.0))
    assert reason == "converged", (reason, [r.failure for r in records][-3:])
    assert records[0].e_t_mm > 25
    assert se3.translation_norm(T_err) * 1000 < 1.5
    assert math.degrees(se3.angle(T_err)) < 0.5


def test_held_part_in_view_stops_orb_ibvs_short_unless_masked():
    """A textured part rigid with the camera (rows 150-240, like the held DIMM) has zero feature error at every
    pose: unmasked, ORB-IBVS 'converges' > 5 mm off; the automatic depth tool mask brings it within 2.5 mm."""
    T_c0_c = se3.make(se3.rotvec_to_matrix(np.radians([3, -2, 5])), [0.015, -0.01, -0.02])
    results = {}
    for auto in (False, True):
        est = OrbIbvsEstimator(OrbIbvsConfig(tool_mask={"auto": auto}))
        reason, _, T_err = servo_on_plane(est, T_c0_c, IbvsConfig(gain=30.0), LoopConfig(timeout_s=10.0),
                                          tool_rows=(150, 240))
        results[auto] = (reason, se3.translation_norm(T_err) * 1000, est.tool)
    assert results[False][1] > 5.0
    reason, e_t_mm, tool = results[True]
    assert reason == "converged" and e_t_mm < 2.5
    assert tool.frozen and tool.mask[150:].mean() > 0.95 and tool.mask[:140].mean() < 0.05
