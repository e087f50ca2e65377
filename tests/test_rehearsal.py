"""The real-robot sequence rehearsed on a simulated cell (scripts/rehearsal_cell.py): the franka plugin drives a
PyBullet Thor arm in the RAM-insertion scene through a fake of franky.Robot, and the realsense plugin reads the
arm's renders through librealsense's software device, 480x640 at 30 Hz with global-time stamps."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("franky")
pytest.importorskip("pyrealsense2")
pytest.importorskip("pybullet")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from rehearsal_cell import Cell  # noqa: E402

LATENCY_S = 0.012


@pytest.fixture
def cell(monkeypatch):
    from vgmvs_pybullet.config import PybulletSceneConfig, ThorConfig
    from vgmvs_pybullet.scene import PybulletScene
    from vgmvs_pybullet.thor import ThorRobot

    # the robot of configs/ram_insertion_sim3.yaml at the D405's 480x640 (its mount off the nominal one)
    arm = ThorRobot(ThorConfig(camera={"height": 480, "width": 640, "depth": False}, physics_hz=500,
                               gripper_opening=0.004, mount_error_mm=[2.0, -1.0, 1.5],
                               mount_error_deg=[0.5, -0.3, 0.4]))
    scene = PybulletScene(PybulletSceneConfig(name="ram_insertion"))
    scene.build(arm)
    arm.reset(scene.target_ee_pose())  # where the user jogged the arm
    c = Cell(arm, scene, fps=30, latency_s=LATENCY_S)
    with c.install(monkeypatch):
        yield c
    arm.close()


def _config(tmp_path, cell, **extra) -> Path:
    from vgmvs import se3

    p, q = se3.to_pos_quat_xyzw(cell.arm.T_e_c)
    doc = {"robot": {"type": "franka", "host": "127.0.0.1", "realtime": False,
                     "mount": {"position": p.tolist(), "quat_xyzw": q.tolist()},
                     "camera": {"type": "realsense", "image_hw": [480, 640], "fps": 30, "settle_frames": 0}},
           **extra}
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


STANDIN = str(ROOT / "models/vggt_omega_small_scenes/model.safetensors")
ESTIMATOR = {"type": "vggt_omega", "checkpoint": STANDIN, "long_side": 160, "threads": 1}


def test_the_sequence_on_the_cell(tmp_path, cell, capsys):
    """robot check -> teach --collect -> adapt (sim3) -> run --dry-run -> run, each reading the last one's files.
    Not rehearsed here: calibrate hand-eye (the RAM scene has no ChArUco board; the run uses the nominal mount)."""
    from vgmvs import se3
    from vgmvs.cli import main
    from vgmvs.dataset import SceneDataset

    taught = tmp_path / "taught"
    teach = _config(tmp_path, cell, spiral={"r_max_mm": 40, "length_mm": 80, "turns": 2, "duration_s": 3.0,
                                           "camera_fps": 10, "seed": 0},
                    capture={"control_hz": 100, "progress": False})
    # 1. the connection, the camera's rate and its latency on the robot's clock
    assert main(["robot", "check", str(teach), "--frames", "5", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["camera_rate_hz"] == pytest.approx(30.0, rel=1e-3)
    assert report["exposure_to_frame_ms"]["median"] == pytest.approx(LATENCY_S * 1000.0, abs=0.01)
    assert report["camera"]["mode"] == "480x640@30 rgb8"
    # 3. the target where the arm stands (jogged there), then the spiral around it
    assert main(["teach", str(teach), "--out", str(taught), "--now", "--collect"]) == 0
    assert "complete: 31/31 frames" in capsys.readouterr().out
    assert len(SceneDataset(taught / "dataset")) == 31
    # 4. the metric scale from that dataset
    adapt = tmp_path / "adapt.yaml"
    adapt.write_text(yaml.safe_dump({"estimator": ESTIMATOR, "adapter": {"type": "sim3", "val_fraction": 0.0}}))
    assert main(["adapt", str(adapt), "--dataset", str(taught / "dataset"), "--out", str(taught / "sim3.json")]) == 0
    capsys.readouterr()
    run = _config(tmp_path, cell, scene={"type": "taught", "path": str(taught)}, estimator=ESTIMATOR,
                  adapter={"type": "sim3", "path": str(taught / "sim3.json")}, controller={"type": "pbvs"},
                  loop={"rate_hz": 30, "timeout_s": 10}, trial={"perturbation": "small", "seed": 0},
                  record={"plot": False})
    # 5. a dry run: live images, commands printed, the arm does not move (a real arm is not reset either)
    T_before = cell.arm.ee_pose()
    assert main(["run", str(run), "--dry-run", "--set", "loop.timeout_s=0.3", "--out", str(tmp_path / "dry")]) == 0
    dry = capsys.readouterr().out
    assert "the arm stays where it is" in dry and re.search(r"dry run: \d+ commands not sent, .* ended by timeout", dry)
    assert se3.translation_norm(se3.inv(T_before) @ cell.arm.ee_pose()) < 1e-5
    # 6. the run: to a start near the taught target, then VGM-VS back to it
    assert main(["run", str(run), "--out", str(tmp_path / "run")]) == 0
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["reason"] == "converged" and result["start_e_t_mm"] > 5.0
    assert result["e_t_mm"] < 1.0 and result["e_R_deg"] < 0.5, (result["e_t_mm"], result["e_R_deg"])
