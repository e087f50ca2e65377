"""The sim3 adapter: fit from a dataset with an estimator, apply, save/load, `vgmvs adapt`, and a servo run."""

import json

import numpy as np
import pytest
import yaml
from adapters_helpers import T_E_C_NOMINAL, adapt_cli, collect_kinematic, write_dataset
from vgmvs_adapters.sim3 import Sim3Adapter, Sim3Config
from vgmvs_adapters.umeyama import DegenerateDataError
from vgmvs_reference import OracleConfig, OracleEstimator

from vgmvs import se3
from vgmvs.dataset import SceneDataset
from vgmvs.types import RelativePose

R_MOUNT = se3.rotvec_to_matrix(np.radians([3.0, -2.0, 1.5]))


def test_fit_recovers_oracle_scale_and_mount_rotation(tmp_path):
    """Oracle with scale 0.37 behind a camera whose mount is rotated: the fit finds s = 1/0.37 and R = mount error."""
    ds = SceneDataset(write_dataset(tmp_path / "d", n=80, T_e_c_true=T_E_C_NOMINAL @ se3.make(R_MOUNT)))
    est = OracleEstimator(OracleConfig(scale=0.37, metric=False, translation_noise_mm=0.1, seed=3))
    ad = Sim3Adapter(Sim3Config(val_fraction=0.2, val_block=5))
    report = ad.fit(est, ds, ds.T_e_c, progress=False)
    assert ad.s == pytest.approx(1 / 0.37, rel=5e-3)
    assert np.degrees(se3.angle_between(ad.R, R_MOUNT)) < 0.1
    assert report["R_vs_true_mount_rotation_deg"] == pytest.approx(np.degrees(se3.angle_between(ad.R, R_MOUNT)))
    val = report["residuals"]["val"]
    assert val["translation_mm"]["sim3"]["n"] > 0
    assert val["translation_mm"]["sim3"]["mean"] < 0.5  # noise level: 0.1 mm per axis in model units
    assert val["translation_mm_ee"]["sim3"]["mean"] < 0.5  # the same in the end-effector frame
    assert val["translation_mm_ee"]["raw"]["mean"] > 10.0
    assert val["translation_mm"]["raw"]["mean"] > 10.0  # the distortion the fit removes
    assert val["translation_mm"]["scale_only"]["mean"] > val["translation_mm"]["sim3"]["mean"]
    assert val["rotation_deg"]["sim3"]["max"] < 0.1  # only the fitted R's own (noise) error remains
    assert val["rotation_deg"]["raw"]["mean"] > 0.1


def test_scale_only_option_keeps_R_identity(tmp_path):
    """fit_rotation: false fits the scale alone (R = I); the rotation fit's angle is still reported."""
    ds = SceneDataset(write_dataset(tmp_path / "d", n=80, T_e_c_true=T_E_C_NOMINAL @ se3.make(R_MOUNT)))
    est = OracleEstimator(OracleConfig(scale=0.37, metric=False, translation_noise_mm=0.1, seed=3))
    ad = Sim3Adapter(Sim3Config(val_fraction=0.2, val_block=5, fit_rotation=False))
    report = ad.fit(est, ds, ds.T_e_c, progress=False)
    np.testing.assert_array_equal(ad.R, np.eye(3))
    assert ad.s == pytest.approx(report["scale_only_s"]) and ad.s == pytest.approx(1 / 0.37, rel=2e-2)
    assert report["fit_rotation"] is False
    assert report["fitted_R_angle_deg"] == pytest.approx(np.degrees(se3.angle(R_MOUNT)), abs=0.1)
    val = report["residuals"]["val"]["translation_mm"]
    assert val["sim3"]["mean"] == pytest.approx(val["scale_only"]["mean"])


def test_apply_inverts_the_distortion_it_was_fitted_on():
    """A pose distorted by (s, R) -- t_hat = R^T t / s, R_hat = R^T R_true R -- maps back exactly."""
    rng = np.random.default_rng(0)
    R = se3.rotvec_to_matrix([0.3, -0.1, 0.7])
    ad = Sim3Adapter(s=2.5, R=R)
    for _ in range(10):
        T = se3.exp(rng.normal(0, 0.3, 6))
        distorted = se3.make(R.T @ T[:3, :3] @ R, R.T @ T[:3, 3] / 2.5)
        out = ad.apply(RelativePose(distorted, metric=False))
        assert out.metric
        np.testing.assert_allclose(out.T_c_c0, T, atol=1e-12)


def test_save_load_roundtrip_is_readable_json(tmp_path):
    ds = SceneDataset(write_dataset(tmp_path / "d", n=30))
    ad = Sim3Adapter(Sim3Config(val_fraction=0.2, val_block=3, min_pairs=5))
    ad.fit(OracleEstimator(OracleConfig(scale=2.0, metric=False)), ds, ds.T_e_c, progress=False)
    ad.save(tmp_path / "sim3.json")
    doc = json.loads((tmp_path / "sim3.json").read_text())
    assert doc["format"] == "vgmvs-sim3/1"
    assert doc["s"] == pytest.approx(0.5)
    assert doc["dataset"]["path"] == str((tmp_path / "d").resolve())
    assert {"train", "val"} <= set(doc["residuals"])
    loaded = Sim3Adapter(Sim3Config(path=str(tmp_path / "sim3.json")))
    assert loaded.s == pytest.approx(ad.s)
    np.testing.assert_allclose(loaded.R, ad.R)


def test_refuses_degenerate_datasets(tmp_path):
    """All images at the reference (zero translations), or too few images: a clear error, no fit."""
    from adapters_helpers import T_W_E0

    ds = SceneDataset(write_dataset(tmp_path / "zero", n=30, poses=np.array([T_W_E0] * 30)))
    with pytest.raises(DegenerateDataError, match="non-zero translations"):
        Sim3Adapter(Sim3Config(val_fraction=0)).fit(OracleEstimator(OracleConfig()), ds, ds.T_e_c, progress=False)
    ds = SceneDataset(write_dataset(tmp_path / "few", n=6))
    with pytest.raises(DegenerateDataError, match="at least 10 pairs"):
        Sim3Adapter(Sim3Config(val_fraction=0)).fit(OracleEstimator(OracleConfig()), ds, ds.T_e_c, progress=False)


def test_adapt_command_reports_degenerate_data_as_bad_input(tmp_path):
    """`vgmvs adapt` on a dataset that cannot determine a fit: a ConfigError naming the dataset (exit code 2)."""
    from adapters_helpers import T_W_E0

    from vgmvs.config import ConfigError

    data = write_dataset(tmp_path / "zero", n=20, poses=np.array([T_W_E0] * 20))
    (tmp_path / "a.yaml").write_text(yaml.safe_dump({"estimator": {"type": "oracle"}, "adapter": {"type": "sim3"}}))
    with pytest.raises(ConfigError, match="zero.*non-zero translations"):
        adapt_cli(["adapt", str(tmp_path / "a.yaml"), "--dataset", str(data), "--out", str(tmp_path / "s.json")])


def test_missing_or_unfitted_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="vgmvs adapt"):
        Sim3Adapter(Sim3Config(path=str(tmp_path / "nope.json")))
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(ValueError, match="not a sim3 file"):
        Sim3Adapter(Sim3Config(path=str(tmp_path / "bad.json")))
    with pytest.raises(RuntimeError, match="not fitted"):
        Sim3Adapter().apply(RelativePose(np.eye(4)))


def test_vgmvs_adapt_then_servo_with_the_fitted_file(tmp_path):
    """`vgmvs adapt` on a kinematic-robot dataset, then a trial that loads it with adapter: {type: sim3, path}."""
    from vgmvs.config import load_run_config
    from vgmvs.loop import pose_error
    from vgmvs.runner import build_components, capture_reference, run_trial

    mount_err = (2.0, -3.0, 1.0)
    data = collect_kinematic(tmp_path / "data", n=60, mount_error_deg=mount_err)
    cfg = {"estimator": {"type": "oracle", "scale": 0.37, "metric": False},
           "adapter": {"type": "sim3", "val_fraction": 0.2, "val_block": 5}}
    (tmp_path / "adapt.yaml").write_text(yaml.safe_dump(cfg))
    out = tmp_path / "sim3.json"
    assert adapt_cli(["adapt", str(tmp_path / "adapt.yaml"), "--dataset", str(data), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["s"] == pytest.approx(1 / 0.37, rel=1e-6)
    assert doc["R_rotvec_deg"] == pytest.approx(list(mount_err), abs=1e-6)
    assert doc["estimator"]["type"] == "oracle"

    run = yaml.safe_load(open("configs/kinematic_oracle.yaml"))
    run["estimator"].update(scale=0.37, metric=False)
    run["robot"]["mount_error_deg"] = list(mount_err)
    run["adapter"] = {"type": "sim3", "path": str(out)}
    (tmp_path / "run.yaml").write_text(yaml.safe_dump(run))
    rc = load_run_config(tmp_path / "run.yaml")
    parts = build_components(rc)
    try:
        assert isinstance(parts.adapter, Sim3Adapter)
        ref = capture_reference(parts)
        # the adapted estimate is the truth in the nominal camera frame, where the controller works
        parts.robot.reset(ref[1] @ se3.make(se3.rotvec_to_matrix([0.05, 0.0, 0.1]), [0.02, -0.01, 0.03]))
        est = parts.adapter.apply(parts.estimator.estimate(parts.robot.capture()))
        T_c = parts.robot.T_e_c
        truth = se3.inv(T_c) @ se3.inv(parts.robot.ee_pose()) @ ref[1] @ T_c
        np.testing.assert_allclose(est.T_c_c0, truth, atol=1e-9)
        result = run_trial(rc, parts, reference=ref)
    finally:
        parts.close()
    assert result.converged
    e_t, _ = pose_error(result.T_w_e_final, ref[1])
    assert e_t < 0.3
