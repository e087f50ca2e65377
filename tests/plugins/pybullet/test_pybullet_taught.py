"""vgmvs teach in PyBullet, then a run against the taught scene: the oracle converges to the taught TCP pose."""

import numpy as np
import pytest
import yaml

from vgmvs import se3
from vgmvs.cli import main
from vgmvs.config import load_run_config
from vgmvs.runner import build_components, run_trial
from vgmvs.taught import load_taught

pytest.importorskip("pybullet")

CONFIG = "configs/ram_insertion_oracle.yaml"
TINY_SPIRAL = ["spiral.length_mm=30", "spiral.r_max_mm=10", "spiral.turns=1", "spiral.duration_s=1",
               "spiral.camera_fps=5", "capture.progress=false"]


def test_teach_then_run_the_taught_scene(tmp_path, registry):
    taught_dir = tmp_path / "taught"
    argv = ["teach", CONFIG, "--out", str(taught_dir), "--now", "--goto-target", "--collect",
            "--set", "robot.camera.render=false", *[a for s in TINY_SPIRAL for a in ("--set", s)]]
    assert main(argv) == 0
    taught = load_taught(taught_dir)
    parts0 = build_components(load_run_config(CONFIG, ["robot.camera.render=false"]), registry)
    T_scene = parts0.scene.target_ee_pose()
    parts0.close()
    d = se3.inv(T_scene) @ taught.T_w_e
    assert se3.translation_norm(d) < 1e-3  # taught where --goto-target put the arm (FK, within 1 mm)
    meta = yaml.safe_load((taught_dir / "dataset" / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["n_frames"] == 6  # reference + 1 s at 5 Hz

    run_cfg = tmp_path / "taught_run.yaml"
    data = yaml.safe_load(open(CONFIG).read())
    data["scene"] = {"type": "taught", "path": str(taught_dir), "world": {"type": "pybullet_scene",
                                                                         "name": "ram_insertion"}}
    run_cfg.write_text(yaml.safe_dump(data))
    cfg = load_run_config(run_cfg, ["robot.camera.render=false", "trial.seed=3"])
    parts = build_components(cfg, registry)
    try:
        result = run_trial(cfg, parts)
        ref_T_w_c = parts.estimator._T_w_c0
    finally:
        parts.close()
    assert result.converged, result.reason
    assert np.allclose(result.T_w_e0, taught.T_w_e)  # errors are against the taught pose
    assert result.info["start_e_t_mm"] > 100.0 and result.e_t_mm < 0.1 and result.e_R_deg < 0.1
    assert result.success is None  # no task motion unless the taught scene configures one
    assert np.allclose(ref_T_w_c, taught.reference.T_w_c)  # the reference was the taught frame, not a new capture
