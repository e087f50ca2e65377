"""Correspondence reading: anchor points from depth, their labels in a moved view, PnP back to the pose."""

import numpy as np
import pytest
import torch
from vgmvs_vggt.correspondence import (
    AnchorPoints,
    CorrespondenceHead,
    correspondence_labels,
    patch_centres,
    pose_from_correspondences,
)

from vgmvs import se3

K = np.array([[110.0, 0.0, 79.5], [0.0, 110.0, 63.5], [0.0, 0.0, 1.0]])


def _points() -> AnchorPoints:
    rng = np.random.default_rng(0)
    depth = 0.12 + 0.03 * rng.random((128, 160))  # a bumpy scene 12-15 cm away: parallax for PnP
    return AnchorPoints.from_depth(depth, K, (128, 160), 16)


def test_patch_centres_are_row_major_pixel_centres():
    c = patch_centres((32, 48), 16)
    assert c.tolist() == [[7.5, 7.5], [23.5, 7.5], [39.5, 7.5], [7.5, 23.5], [23.5, 23.5], [39.5, 23.5]]


def test_labels_and_pnp_recover_the_pose_exactly():
    points = _points()
    T = se3.make(se3.rotvec_to_matrix(np.radians([1.5, -2.0, 4.0])), np.array([0.004, -0.003, 0.01]))
    uv, ok = correspondence_labels(points, T[None])
    assert ok.sum() > 60
    uv_all = uv[0].copy()
    uv_all[~ok[0]] = -1.0  # outside: PnP must not use them
    T_hat, inliers = pose_from_correspondences(points, uv_all)
    assert inliers == ok.sum()
    assert np.linalg.norm(T_hat[:3, 3] - T[:3, 3]) < 1e-6
    assert se3.angle_between(T_hat[:3, :3], T[:3, :3]) < 1e-6


def test_identity_labels_are_the_patch_centres():
    points = _points()
    uv, ok = correspondence_labels(points, np.eye(4)[None])
    np.testing.assert_allclose(uv[0][ok[0]], points.uv[ok[0]], atol=1e-4)


def test_the_tool_and_near_pixels_are_not_anchor_points():
    depth = np.full((128, 160), 0.13)
    depth[100:, 60:100] = 0.03  # the fingers, a few cm from the lens
    points = AnchorPoints.from_depth(depth, K, (128, 160), 16)
    tool_rows = points.uv[:, 1] > 100
    tool_cols = (points.uv[:, 0] > 60) & (points.uv[:, 0] < 100)
    assert not points.valid[tool_rows & tool_cols].any()
    assert points.valid[~(tool_rows & tool_cols)].all()


def test_too_few_points_in_the_image_is_a_one_line_error():
    points = _points()
    with pytest.raises(ValueError, match="PnP needs"):
        pose_from_correspondences(points, np.full((len(points.uv), 2), -5.0))


def test_head_shapes_and_state_dict_round_trip():
    head = CorrespondenceHead(dim_in=32, dim=8, hidden=16, patch=16, input_hw=(32, 48))
    sd = {"correspondence_head." + k: v for k, v in head.state_dict().items()}
    again = CorrespondenceHead.from_state_dict(sd, patch=16, input_hw=(32, 48))
    again.load_state_dict({k.removeprefix("correspondence_head."): v for k, v in sd.items()})
    a, c = torch.randn(2, 6, 32), torch.randn(2, 6, 32)
    uv, logits = again(a, c)
    assert uv.shape == (2, 6, 2) and logits.shape == (2, 6, 6)
    torch.testing.assert_close(uv, head(a, c)[0])
