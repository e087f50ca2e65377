"""References drawn over the workspace (``references.py``, the held-out draw of ``scripts/heldout_bench.py``),
a moved dynamic body, and bundled stand-in configs loaded by name."""

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")
torch = pytest.importorskip("torch")

from vgmvs_pretrain.config import ReferenceSpread, load_stand_in_config  # noqa: E402
from vgmvs_pretrain.references import sample_reference  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.resources import folder  # noqa: E402

SMALL_CAMERA = ["robot.camera.height=60", "robot.camera.width=80"]


def _project(T_w_c, K, point_w):
    p = se3.inv(T_w_c) @ np.append(point_w, 1.0)
    return np.array([K[0, 0] * p[0] / p[2] + K[0, 2], K[1, 1] * p[1] / p[2] + K[1, 2]]), p[2]


def test_references_move_the_target_within_the_spread_and_keep_it_in_sight():
    # a downward camera 0.15 m above a look-at point, mount 5 cm along the TCP's y
    look_at = np.array([0.5, 0.0, 0.0])
    T_w_c0 = se3.look_at(look_at + [0.0, 0.0, 0.15], look_at, up=np.array([1.0, 0.0, 0.0]))
    T_e_c = se3.make(t=np.array([0.0, 0.05, 0.0]))
    K = np.array([[100.0, 0, 80], [0, 100.0, 64], [0, 0, 1]])
    axis = np.array([0.0, 0.0, -1.0])
    uv0, _ = _project(T_w_c0, K, look_at)
    spread = ReferenceSpread(p_other_part=0.0, tilt_deg=10.0)
    rng = np.random.default_rng(0)
    factors, yaws = [], []
    for _ in range(200):
        ref = sample_reference(T_w_c0, T_e_c, look_at, axis, [], spread, rng)
        shift = ref.look_at - look_at
        assert abs(shift[2]) < 1e-12  # across the approach axis only
        shift_e = T_w_c0[:3, :3].T @ shift  # in the TCP frame (the mount is a pure translation here)
        assert np.all(np.abs(shift_e[:2]) <= np.array([spread.along_mm, spread.across_mm]) / 1e3 + 1e-12)
        # the new target is where the task's reference saw its own (rotations and the standoff are about it)
        uv, depth = _project(ref.T_w_c0, K, ref.look_at)
        assert np.linalg.norm(uv - uv0) < 1e-6
        factors.append(depth / 0.15)
        yaws.append(math.degrees(se3.angle(ref.T_w_c0[:3, :3].T @ T_w_c0[:3, :3])))
    assert 0.5 - 1e-9 <= min(factors) < 0.6 and 1.8 < max(factors) <= 2.0 + 1e-9
    assert max(yaws) > 150.0  # any yaw about the approach axis


def test_other_part_references_look_at_that_part():
    look_at = np.zeros(3)
    T_w_c0 = se3.look_at(np.array([0.0, 0.0, 0.2]), look_at, up=np.array([1.0, 0.0, 0.0]))
    part = np.array([0.08, -0.03, 0.01])
    spread = ReferenceSpread(p_other_part=1.0, standoff=(1.0, 1.0), yaw_deg=0.0, tilt_deg=0.0)
    ref = sample_reference(T_w_c0, np.eye(4), look_at, np.array([0.0, 0.0, -1.0]), [("slot2", part)], spread,
                           np.random.default_rng(1))
    assert ref.kind == "other_part:slot2"
    np.testing.assert_allclose(ref.look_at, [0.08, -0.03, 0.0], atol=1e-12)  # height kept: standoff unchanged
    np.testing.assert_allclose(ref.T_w_c0[:3, 3], [0.08, -0.03, 0.2], atol=1e-12)


def test_a_moved_target_view_at_the_reference_shows_the_object_where_the_reference_does():
    from vgmvs_pretrain.scene_rig import TaskSceneRig

    rig = TaskSceneRig(str(folder("configs") / "cable_insertion_oracle.yaml"), SMALL_CAMERA)
    try:
        scene = rig.scene
        _, _, seg = rig.camera.render_raw(rig.T_w_c0, segmentation=True)
        on_object = np.isin(seg & ((1 << 24) - 1), scene.target_object_ids()) & ~rig.tool.mask
        ref, _ = rig.render(rig.T_w_c0)
        D = se3.make(t=np.array([0.04, -0.02, 0.0]))  # a shift (no yaw: the world light keeps the shading)
        scene.move_dynamic_group(D)
        moved, _ = rig.render(D @ rig.T_w_c0)
        scene.restore()
        back, _ = rig.render(rig.T_w_c0)
    finally:
        rig.close()
    diff = np.abs(moved.astype(int) - ref.astype(int)).max(axis=2)
    assert on_object.sum() > 200
    assert diff[on_object].mean() < 1.0  # the object, relative to the camera, did not move
    assert diff[~on_object].mean() > 2.0 * diff[on_object].mean() + 1.0  # the rest of the scene did
    np.testing.assert_array_equal(back, ref)  # restore() puts the object back


def test_stand_in_configs_load_by_name_from_any_folder(tmp_path, monkeypatch):
    from pathlib import Path

    from vgmvs.config import ConfigError

    monkeypatch.chdir(tmp_path)  # not the checkout: the run configs and weights must come from the bundled data
    cfg = load_stand_in_config("pretrain/vggt_omega_small_scenes")
    assert all(Path(p).is_file() for p in cfg.data.tasks.values())
    assert Path(cfg.train.init).is_file()
    with pytest.raises(ConfigError, match="no_such_config"):
        load_stand_in_config("pretrain/no_such_config")
