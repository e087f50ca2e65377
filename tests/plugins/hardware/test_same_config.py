"""Done-when of issue 25: the same VGM-VS run config drives PyBullet and, with its robot block swapped, the
franka and ur plugins (on the fakes); the collect spiral runs on them through the Robot interface too."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.config import parse_run_config
from vgmvs.runner import build_components, run_trial

ROOT = Path(__file__).resolve().parents[3]
MOUNT = {"position": [0.0, 0.05, 0.0], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]}
# VGM-VS: the bundled VGGT-Ω stand-in, a Sim(3) metric adapter, PBVS; a scene that needs no simulator
VGMVS = {
    "scene": {"type": "kinematic_scene", "target": {"position": [0.45, 0.0, 0.35], "quat_xyzw": [1, 0, 0, 0]}},
    "robot": {"type": "pybullet_panda", "camera": {"height": 48, "width": 64}},
    "estimator": {"type": "vggt_omega", "checkpoint": str(ROOT / "models/vggt_omega_small_sim/model.safetensors"),
                  "long_side": 64, "threads": 1},
    "adapter": {"type": "sim3", "path": str(ROOT / "artifacts/ram_insertion/standin/sim3.json")},
    "controller": {"type": "pbvs"},
    "loop": {"rate_hz": 30, "timeout_s": 0.2},
    "trial": {"perturbation": "small", "seed": 3},
}
ARMS = {
    "franka": {"type": "franka", "host": "127.0.0.1", "mount": MOUNT, "camera": {"type": "fake_camera", "fps": 90}},
    "ur": {"type": "ur", "host": "127.0.0.1", "mount": MOUNT, "camera": {"type": "fake_camera", "fps": 90}},
}


def _run(data, registry):
    cfg = parse_run_config(data)
    parts = build_components(cfg, registry)
    try:
        return run_trial(cfg, parts), parts
    finally:
        parts.close()


@pytest.mark.slow
def test_the_vgmvs_config_drives_pybullet_and_with_the_robot_block_swapped_the_fakes(fake_franky, ur_box,
                                                                                   hw_registry):
    result, _ = _run(VGMVS, hw_registry)  # PyBullet
    assert result.iterations >= 2 and result.steps[0].ok
    assert any(s.T_w_e_cmd is not None for s in result.steps)

    for name, robot in ARMS.items():
        data = copy.deepcopy(VGMVS)
        data["robot"] = robot  # the only change
        result, parts = _run(data, hw_registry)
        commanded = [s.T_w_e_cmd for s in result.steps if s.T_w_e_cmd is not None]
        assert result.iterations >= 2 and all(s.ok for s in result.steps), result.reason
        assert commanded, result.reason
        if name == "franka":  # each commanded goal reached franky as a held Cartesian motion, in order
            sent = [T for _, T, asynchronous, holds in fake_franky.last.moves if holds and asynchronous]
            np.testing.assert_allclose(np.array(sent), np.array(commanded), atol=1e-12)
        else:  # servoL setpoints at 500 Hz, rate-limited, head for the commanded goals
            # the servo thread streams all along (the simulated clock moves only in the test's sleeps)
            assert len(ur_box.servo) >= 16 * (len(commanded) - 1), len(ur_box.servo)
            first, last = (se3.make(se3.rotvec_to_matrix(np.array(p[3:])), np.array(p[:3]))
                           for p in (ur_box.servo[0][1], ur_box.servo[-1][1]))
            for part in (se3.translation_norm, se3.angle):
                assert part(se3.inv(last) @ commanded[-1]) < part(se3.inv(first) @ commanded[-1])
        T_start = result.steps[0].T_w_e  # the trial started where the sampler put it, on the robot's clock
        assert se3.translation_norm(se3.inv(T_start) @ parts.scene.target_ee_pose()) > 1e-3


@pytest.mark.parametrize("arm", ["franka", "ur"])
def test_collect_spiral_runs_on_a_hardware_arm_through_the_robot_interface(fake_franky, ur_box, hw_registry, tmp_path,
                                                                           arm):
    from vgmvs.collect import collect, parse_collect_config
    from vgmvs.dataset import SceneDataset

    cfg = parse_collect_config({
        "scene": {"type": "kinematic_scene", "target": {"position": [0.45, 0.0, 0.35], "quat_xyzw": [1, 0, 0, 0]}},
        "robot": {**ARMS[arm], "max_linear_speed": 0.1},
        "spiral": {"r_max_mm": 20, "length_mm": 40, "turns": 1, "duration_s": 2.0, "camera_fps": 10},
        "capture": {"control_hz": 100, "progress": False, "max_path_error_mm": 5.0},
    })
    summary = collect(cfg, tmp_path / "ds", registry=hw_registry)
    assert summary.complete, summary.status
    ds = SceneDataset(tmp_path / "ds")
    assert len(ds) == cfg.n_planned() == 21
    if arm == "franka":  # the spiral streamed as held Cartesian targets at 100 Hz
        assert len([m for m in fake_franky.last.moves if m[3]]) >= 150
    else:  # ... as servoL setpoints at 500 Hz
        assert len(ur_box.servo) >= 750
    # the labels (measured TCP poses at exposure) follow the planned spiral
    assert max(row["path_error_mm"] for row in ds.rows) < 5.0


def test_teach_and_collect_with_the_example_teach_config_on_the_fake(fake_franky, hw_registry, monkeypatch, tmp_path,
                                                                    capsys):
    """configs/real/franka_teach.yaml (no scene) on the franka fake: the taught target, then the spiral."""
    from vgmvs import plugins
    from vgmvs.cli import main
    from vgmvs.dataset import SceneDataset

    monkeypatch.setattr(plugins, "_DEFAULT", hw_registry)
    small = ["robot.camera={type: fake_camera, fps: 10}", "spiral.duration_s=1.0", "spiral.camera_fps=10",
             "spiral.r_max_mm=10", "spiral.length_mm=20", "spiral.turns=1", "capture.control_hz=50",
             "capture.progress=false"]
    out = tmp_path / "taught"
    rc = main(["teach", str(ROOT / "configs/real/franka_teach.yaml"), "--out", str(out), "--now", "--collect",
               *[f"--set={s}" for s in small]])
    printed = capsys.readouterr()
    assert rc == 0, printed.err
    assert (out / "taught.yaml").is_file() and (out / "reference.png").is_file()
    assert len(SceneDataset(out / "dataset")) == 11  # the reference + 1 s at 10 Hz
    assert "taught: TCP at [0.4500, 0.0000, 0.3500] m" in printed.out
