"""Wrist camera: intrinsics match the renderer to the pixel; depth is metric."""

import numpy as np
import pytest
from vgmvs_pybullet.camera import Renderer, backproject, downsampled_intrinsics, project
from vgmvs_pybullet.config import CameraConfig

from vgmvs import se3

p = pytest.importorskip("pybullet")


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(physicsClientId=cid)


def _marker(cid, center, half=0.004):
    vs = p.createVisualShape(p.GEOM_BOX, halfExtents=[half, half, 0.0002], rgbaColor=[1, 1, 1, 1], physicsClientId=cid)
    return p.createMultiBody(0, -1, vs, list(center), physicsClientId=cid)


def _camera_above(height=0.2):
    return se3.make(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, height])  # looking down, OpenCV axes


@pytest.mark.parametrize("renderer,supersample", [("tiny", 1), ("tiny", 2), ("egl", 1)])
def test_known_points_project_within_half_a_pixel(client, renderer, supersample):
    """White squares at known 3-D points: their image centroids match K's projection within 0.5 px."""
    cam = Renderer(client, CameraConfig(height=120, width=160, renderer=renderer, supersample=supersample,
                                        depth=False))  # before the bodies: EGL draws only later ones
    bg = p.createVisualShape(p.GEOM_BOX, halfExtents=[1, 1, 0.0005], rgbaColor=[0, 0, 0, 1], physicsClientId=client)
    p.createMultiBody(0, -1, bg, [0, 0, -0.01], physicsClientId=client)
    T_w_c = _camera_above()
    rng = np.random.default_rng(1)
    errors = []
    for _ in range(8):
        center = np.array([*rng.uniform(-0.04, 0.04, 2), 0.0])
        body = _marker(client, center)
        rgb, _ = cam.render([T_w_c])
        p.removeBody(body, physicsClientId=client)
        grey = rgb.astype(float).mean(-1)
        w = (grey > 127).astype(float)
        v, u = np.mgrid[0:grey.shape[0], 0:grey.shape[1]]
        found = np.array([(w * u).sum(), (w * v).sum()]) / w.sum()
        uv, _ = project(cam.K, T_w_c, center[None])
        errors.append(found - uv[0])
    errors = np.array(errors)
    assert np.abs(errors.mean(0)).max() < 0.15, f"principal point off by {errors.mean(0)} px ({cam.renderer})"
    assert np.abs(errors).max() < 0.5, f"max error {np.abs(errors).max():.3f} px ({cam.renderer})"


def test_principal_point_formulas():
    """TinyRenderer cy = h/2 - 1, EGL half a pixel from it in both axes; downsampling keeps pixel centres."""
    from vgmvs_pybullet.camera import intrinsics_from_projection, projection_matrix

    P = projection_matrix(240, 320, 58.0, 0.01, 2.0)
    Kt = intrinsics_from_projection(P, 240, 320, "tiny")
    Ke = intrinsics_from_projection(P, 240, 320, "egl")
    assert (Kt[0, 2], Kt[1, 2]) == (160.0, 119.0)
    assert (Ke[0, 2], Ke[1, 2]) == (159.5, 119.5)
    K2 = downsampled_intrinsics(Kt, 2)
    assert K2[0, 2] == pytest.approx((160.0 - 0.5) / 2) and K2[0, 0] == pytest.approx(Kt[0, 0] / 2)


@pytest.mark.parametrize("supersample", [1, 2])
def test_backprojected_depth_on_a_tilted_plane(client, supersample):
    """Back-projected depth lies on a tilted flat surface within 0.1 mm."""
    n = se3.rotvec_to_matrix([0.3, -0.2, 0.0])
    vs = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.5, 0.5, 0.001], rgbaColor=[0.5, 0.5, 0.5, 1],
                             physicsClientId=client)
    pos, quat = se3.to_pos_quat_xyzw(se3.make(n, [0.0, 0.0, 0.0]))
    p.createMultiBody(0, -1, vs, pos.tolist(), quat.tolist(), physicsClientId=client)
    cam = Renderer(client, CameraConfig(height=60, width=80, supersample=supersample))
    T_w_c = _camera_above(0.25)
    _, depth = cam.render([T_w_c])
    pts_c = backproject(cam.K, depth).reshape(-1, 3)
    pts_w = pts_c @ T_w_c[:3, :3].T + T_w_c[:3, 3]
    normal, top = n[:, 2], n[:, 2] * 0.001  # the box's top face
    dist = (pts_w - top) @ normal
    assert np.abs(dist).max() < 1e-4, f"depth off the plane by {np.abs(dist).max() * 1000:.3f} mm"
