"""The real-robot sequence rehearsed on a simulated cell (scripts/rehearsal.py, scripts/rehearsal_cell.py): the
franka plugin drives a PyBullet Thor arm in the RAM-insertion scene through a fake of franky.Robot, and the
realsense plugin reads the arm's renders through librealsense's software device, 480x640 at 30 Hz with
global-time stamps. The six documented steps, each reading the previous step's files."""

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
import rehearsal  # noqa: E402

LATENCY_S = 0.012


def test_the_six_steps_on_one_cell(tmp_path, capsys):
    """robot check -> calibrate hand-eye -> teach --collect -> adapt (sim3) -> run --dry-run -> run."""
    s = rehearsal.rehearse(tmp_path, poses=7, latency_s=LATENCY_S)
    out = capsys.readouterr().out
    # 1. the connection, the camera's rate and its latency on the robot's clock
    check = s["robot_check"]
    assert check["camera_rate_hz"] == pytest.approx(30.0, rel=1e-3)
    assert check["exposure_to_frame_ms"]["median"] == pytest.approx(LATENCY_S * 1000.0, abs=0.01)
    assert check["camera"]["mode"] == "480x640@30 rgb8"
    # 2. the hand-eye file brings the mount within a fraction of the bracket's error of the simulated camera
    nominal_mm, nominal_deg = s["hand_eye"]["nominal_vs_true_mm_deg"]
    cal_mm, cal_deg = s["hand_eye"]["calibrated_vs_true_mm_deg"]
    assert nominal_mm > 2.5 and cal_mm < 0.8 and cal_deg < 0.3, s["hand_eye"]
    # 3. the teach and the run read that file as their mount
    for name in ("teach.yaml", "run.yaml"):
        assert yaml.safe_load((tmp_path / name).read_text())["robot"]["mount"] == str(tmp_path / "hand_eye.yaml")
    taught = yaml.safe_load((tmp_path / "taught" / "taught.yaml").read_text())
    T_e_c_cal = yaml.safe_load((tmp_path / "hand_eye.yaml").read_text())["T_e_c"]
    assert taught["T_e_c"]["position"] == pytest.approx([row[3] for row in T_e_c_cal[:3]], abs=1e-8)
    assert s["dataset_frames"] == 31
    # 4. the Sim(3) fitted on that spiral is the run's adapter
    assert (tmp_path / "taught" / "sim3.json").is_file()
    # 5. a dry run: live images, commands printed, the arm does not move (a real arm is not reset either)
    assert "the arm stays where it is" in out and re.search(r"dry run: \d+ commands not sent, .* ended by timeout", out)
    assert s["dry_run_moved_mm"] < 1e-2
    # 6. the run: to a start near the taught target, then VGM-VS back to it
    run = s["run"]
    assert run["reason"] == "converged" and run["start_e_t_mm"] > 5.0
    assert run["e_t_mm"] < 1.0 and run["e_R_deg"] < 0.5, run
    t_mm, r_deg = s["final_vs_taught_mm_deg"]
    assert t_mm < 1.0 and r_deg < 0.5
    assert json.loads((tmp_path / "summary.json").read_text())["run"] == run
