"""`vgmvs calibrate hand-eye` in PyBullet: the Panda's wrist camera, mounted off its nominal pose by the
config's mount error, looks at the rendered ChArUco board of scenes/charuco_board.yaml; the solved T_e_c is
compared with the mount the simulator renders from. Small and fast: 8 poses, no supersampling, so the
tolerance is looser than the 20-pose figure in docs/hand_eye.md (0.12 mm / 0.02 deg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vgmvs.cli import main

pytest.importorskip("pybullet")
pytest.importorskip("cv2")
ROOT = Path(__file__).resolve().parents[3]
CONFIG = str(ROOT / "configs" / "calibrate" / "hand_eye_panda.yaml")
# no supersampling; joints set exactly (drive: kinematic), so a short settle leaves the arm at rest: with the
# PD motors an arm 20 ms after a reset still sags, and the TCP pose read after the image is off the exposure's
FAST = ["--set", "robot.camera.supersample=1", "--set", "robot.drive=kinematic", "--set", "plan.settle_s=0.02",
        "--set", "plan.spares=2"]


def _true_mount() -> tuple[np.ndarray, np.ndarray]:
    """(nominal, true) T_e_c of the config's robot, as the simulator builds it."""
    from vgmvs_pybullet.config import PandaConfig
    from vgmvs_pybullet.panda import PandaRobot

    from vgmvs.config import load_yaml

    robot_cfg = {k: v for k, v in load_yaml(CONFIG)["robot"].items() if k != "type"}
    robot = PandaRobot(PandaConfig.model_validate({**robot_cfg, "camera": {"render": False}}))
    try:
        return robot.T_e_c, robot.T_e_c_true
    finally:
        robot.close()


def test_recovers_the_true_mount(tmp_path, capsys):
    """8 planned poses: the result is within 0.8 mm / 0.3 deg of the true mount, at most a third of the
    nominal mount's error, and every pose was usable; the file's T_e_c is the reported one."""
    from vgmvs import se3
    from vgmvs.calibration.procedure import load_hand_eye
    from vgmvs.config import load_yaml

    out = tmp_path / "hand_eye.yaml"
    assert main(["calibrate", "hand-eye", CONFIG, "--poses", "8", *FAST, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "vs the simulator's true mount" in printed and str(out) in printed
    T_nominal, T_true = _true_mount()
    T = load_hand_eye(out)
    err_t = np.linalg.norm(T[:3, 3] - T_true[:3, 3]) * 1000.0
    err_R = np.degrees(se3.angle_between(T[:3, :3], T_true[:3, :3]))
    before_t = np.linalg.norm(T_nominal[:3, 3] - T_true[:3, 3]) * 1000.0
    before_R = np.degrees(se3.angle_between(T_nominal[:3, :3], T_true[:3, :3]))
    assert before_t > 2.0 and before_R > 1.0  # the config's mount error is there to be found
    assert err_t < 0.8 and err_R < 0.3, (err_t, err_R)
    assert err_t < before_t / 3 and err_R < before_R / 3
    doc = load_yaml(out)
    assert doc["poses"]["used"] == 8 and doc["poses"]["min_pair_deg"] >= 15.0
    assert abs(doc["vs_true"]["result"]["dt_norm_mm"] - err_t) < 1e-3
    rows = [r for r in doc["per_pose"] if r["status"] == "ok"]
    assert len(rows) == 8 and all(r["corners"] >= 8 and r["reprojection_px"] < 0.5 for r in rows)
    assert all(r["residual_mm"] < 1.0 and r["residual_deg"] < 0.5 for r in rows)


def test_planned_poses_stay_inside_the_safety_limits(tmp_path):
    """A safety box that cuts off the board's +y side: the planner refuses those poses ("safety") and no
    visited TCP pose leaves the box."""
    from vgmvs.config import load_yaml

    out = tmp_path / "he.yaml"
    box = ["--set", "safety.workspace_min=[0.2,-0.5,0.0]", "--set", "safety.workspace_max=[0.8,0.02,0.6]"]
    assert main(["calibrate", "hand-eye", CONFIG, "--poses", "6", *FAST, *box, "--out", str(out)]) == 0
    doc = load_yaml(out)
    assert doc["poses"]["refused"].get("safety", 0) > 0
    visited = [r["T_w_e"]["position_mm"] for r in doc["per_pose"] if r["status"] == "ok"]
    assert len(visited) == 6 and all(p[1] <= 20.0 for p in visited)


@pytest.mark.parametrize("args, message", [
    (["--poses", "2"], "plan.poses"),
    (["--set", "safety.dry_run=true"], "safety.dry_run"),
    (["--set", "board.dictionary=DICT_4X4_50"], "board: not detected from the start pose"),
    (["--poses", "3", "--set", "min_poses=3", "--set", "detect.max_reprojection_px=0.001"],
     "board: usable in only 0 of 5 poses"),  # 3 planned + 2 spares
])
def test_bad_setups_end_in_one_error_line(tmp_path, capsys, args, message):
    """Too few poses, a board the camera cannot find, poses that all fail: exit 2, one `error:` line."""
    code = main(["calibrate", "hand-eye", CONFIG, *FAST, *args, "--out", str(tmp_path / "he.yaml")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err
    assert "hand_eye_panda.yaml" in err[0]
    assert not (tmp_path / "he.yaml").exists()
