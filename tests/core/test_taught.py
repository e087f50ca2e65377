"""Taught targets without a simulator: vgmvs teach with the kinematic robot, the taught scene, its errors."""

import json

import numpy as np
import pytest
import yaml

from vgmvs import se3
from vgmvs.cli import main
from vgmvs.config import ConfigError, parse_run_config
from vgmvs.runner import build_components, run_trial
from vgmvs.taught import TaughtScene, TaughtSceneConfig, load_taught


def teach(tmp_path, *extra):
    out = tmp_path / "taught"
    assert main(["teach", "configs/kinematic_oracle.yaml", "--out", str(out), "--now", *extra]) == 0
    return out


def test_teach_saves_pose_image_and_intrinsics(tmp_path):
    out = teach(tmp_path, "--goto-target")
    taught = load_taught(out)
    target = np.array([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0.3], [0, 0, 0, 1]])  # kinematic_scene's default
    assert np.allclose(taught.T_w_e, target, atol=1e-12)
    assert taught.reference.rgb.shape == (48, 64, 3) and taught.reference.K[0, 0] == 60.0
    assert (out / "reference.png").is_file() and taught.look_at_w is not None


def test_teach_refuses_to_overwrite_and_to_wait_without_a_terminal(tmp_path, capsys):
    out = teach(tmp_path)
    assert main(["teach", "configs/kinematic_oracle.yaml", "--out", str(out), "--now"]) == 2
    assert "a taught target is already there; pass --force" in capsys.readouterr().err
    assert main(["teach", "configs/kinematic_oracle.yaml", "--out", str(tmp_path / "b")]) == 2  # stdin: not a TTY
    assert "pass --now" in capsys.readouterr().err


def test_run_against_the_taught_target_converges_to_it(tmp_path, registry):
    """Taught 5 cm beside the scene's own target: the run servoes to the taught pose, errors are against it."""
    out = teach(tmp_path, "--goto-target", "--set", "scene.target.position=[0.05, 0.0, 0.3]")
    cfg = parse_run_config({"scene": {"type": "taught", "path": str(out)}, "robot": {"type": "kinematic"},
                            "estimator": {"type": "oracle"}, "trial": {"seed": 2}})
    parts = build_components(cfg, registry)
    try:
        result = run_trial(cfg, parts)
    finally:
        parts.close()
    assert result.converged, result.reason
    assert np.isclose(result.T_w_e0[0, 3], 0.05) and result.e_t_mm < 0.3
    d = se3.inv(load_taught(out).T_w_e) @ result.T_w_e_final
    assert np.isclose(result.e_t_mm, se3.translation_norm(d) * 1000.0)  # forward kinematics against the taught pose
    assert result.success is None  # no task unless configured


def test_taught_folder_errors_are_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"taught.yaml: taught target not found; make it with: vgmvs teach"):
        TaughtScene(TaughtSceneConfig(path=str(tmp_path)))
    out = teach(tmp_path)
    (out / "reference.png").unlink()
    with pytest.raises(ConfigError, match="reference image is missing"):
        load_taught(out)
    (out / "taught.yaml").write_text(yaml.safe_dump({"format": "something else"}))
    with pytest.raises(ConfigError, match="not a taught target"):
        load_taught(out)


def test_teach_without_a_scene_records_the_spiral_around_the_taught_pose(tmp_path, capsys):
    """Hardware needs no scene section: the spiral's apex is the taught pose; --goto-target then has no target."""
    config = tmp_path / "robot.yaml"
    config.write_text(yaml.safe_dump({"robot": {"type": "kinematic"}, "capture": {"progress": False},
                                      "spiral": {"duration_s": 0.5, "camera_fps": 4, "length_mm": 20, "r_max_mm": 5}}))
    out = tmp_path / "taught"
    assert main(["teach", str(config), "--out", str(out), "--now", "--collect"]) == 0
    meta = json.loads((out / "dataset" / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["n_frames"] == 3  # the reference + 0.5 s at 4 Hz
    assert np.allclose(np.array(meta["T_w_e0"]).reshape(4, 4), load_taught(out).T_w_e)
    assert main(["teach", str(config), "--out", str(tmp_path / "b"), "--now", "--goto-target"]) == 2
    assert "--goto-target needs a scene section" in capsys.readouterr().err
