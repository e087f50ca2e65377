"""Hand–eye calibration without a simulator: AX = XB on exact and noisy synthetic poses, the reprojection
refinement, the pose planner's rotation diversity, the result file, config errors, and the bundled board."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.calibration.config import METHODS, PlanConfig, parse_hand_eye_config
from vgmvs.calibration.solve import consistency, pose_difference, refine_reprojection, rotation_spread, solve_hand_eye
from vgmvs.config import ConfigError, load_yaml

cv2 = pytest.importorskip("cv2")
ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "calibrate" / "hand_eye_panda.yaml"
K = np.array([[430.0, 0.0, 320.0], [0.0, 430.0, 240.0], [0.0, 0.0, 1.0]])


def _random_rotation(rng, max_deg):
    axis = rng.normal(size=3)
    return se3.rotvec_to_matrix(axis / np.linalg.norm(axis) * np.radians(rng.uniform(0, max_deg)))


def _scene(rng, n=12):
    """True X = T_e_c, board pose T_w_b, and n TCP poses whose cameras look at the board from ~0.35 m."""
    X = se3.look_at(np.array([0.065, 0.0, -0.095]), np.array([0.0, 0.0, 0.05]), up=np.array([1.0, 0, 0]))
    T_w_b = se3.make(np.diag([1.0, -1.0, -1.0]), [0.4, 0.08, 0.0])
    centre = T_w_b @ np.array([0.0875, 0.0625, 0.0, 1.0])
    T_w_e = []
    for _ in range(n):
        eye = centre[:3] + np.array([*rng.uniform(-0.15, 0.15, 2), 0.33])
        T_w_c = se3.look_at(eye, centre[:3], up=np.array([1.0, 0, 0]))
        T_w_c[:3, :3] = T_w_c[:3, :3] @ _random_rotation(rng, 20)
        T_w_e.append(T_w_c @ se3.inv(X))
    return X, T_w_b, T_w_e


def test_every_method_recovers_exact_poses():
    """Noise-free board poses: each cv2.calibrateHandEye method returns the true mount (to 1e-3 mm / deg)."""
    rng = np.random.default_rng(0)
    X, T_w_b, T_w_e = _scene(rng)
    T_c_b = [se3.inv(T @ X) @ T_w_b for T in T_w_e]
    for method in METHODS:
        _, dt, dR = pose_difference(X, solve_hand_eye(T_w_e, T_c_b, method))
        assert dt < 1e-3 and dR < 1e-3, (method, dt, dR)
    c = consistency(T_w_e, T_c_b, X, np.array([0.0875, 0.0625, 0.0]))
    assert c.rms_mm < 1e-6 and c.rms_deg < 1e-6
    assert np.allclose(c.T_w_b, T_w_b, atol=1e-9)


def test_consistency_flags_a_bad_pose():
    """One pose whose board pose is 2 mm off carries the largest AX = XB residual."""
    rng = np.random.default_rng(1)
    X, T_w_b, T_w_e = _scene(rng, n=8)
    T_c_b = [se3.inv(T @ X) @ T_w_b for T in T_w_e]
    T_c_b[5] = se3.make(t=[0.002, 0.0, 0.0]) @ T_c_b[5]
    c = consistency(T_w_e, T_c_b, X, np.array([0.0875, 0.0625, 0.0]))
    assert int(np.argmax(c.residual_mm)) == 5
    assert 1.2 < c.residual_mm[5] < 2.0  # 2 mm off one of eight: 7/8 of it from the mean


def test_refinement_beats_the_linear_solution_on_noisy_corners():
    """Corners with 0.2 px noise: PnP per image + Tsai is off; refining on all corners gets within 0.3 mm /
    0.1 deg of the truth and closer than Tsai."""
    from vgmvs.calibration.charuco import make_board
    from vgmvs.calibration.config import BoardConfig

    rng = np.random.default_rng(2)
    X, T_w_b, T_w_e = _scene(rng, n=12)
    points_b = make_board(BoardConfig()).getChessboardCorners().astype(np.float64)
    pixels, T_c_b = [], []
    for T in T_w_e:
        Tcb = se3.inv(T @ X) @ T_w_b
        pc = points_b @ Tcb[:3, :3].T + Tcb[:3, 3]
        px = pc[:, :2] / pc[:, 2:] * [K[0, 0], K[1, 1]] + K[:2, 2] + rng.normal(0, 0.2, (len(pc), 2))
        pixels.append(px)
        ok, rvec, tvec = cv2.solvePnP(points_b, px, K, np.zeros(5), flags=cv2.SOLVEPNP_IPPE)
        rvec, tvec = cv2.solvePnPRefineLM(points_b, px, K, np.zeros(5), rvec, tvec)
        T_c_b.append(se3.make(cv2.Rodrigues(rvec)[0], tvec.ravel()))
    X_tsai = solve_hand_eye(T_w_e, T_c_b, "tsai")
    T_w_b0 = consistency(T_w_e, T_c_b, X_tsai, np.zeros(3)).T_w_b
    X_ref, _, rms = refine_reprojection(T_w_e, [points_b] * len(T_w_e), pixels, [K] * len(T_w_e),
                                        [None] * len(T_w_e), X_tsai, T_w_b0)
    _, dt_tsai, dR_tsai = pose_difference(X, X_tsai)
    _, dt_ref, dR_ref = pose_difference(X, X_ref)
    assert dt_ref < 0.3 and dR_ref < 0.1, (dt_ref, dR_ref)
    assert dt_ref < dt_tsai
    assert 0.2 < rms < 0.35  # the noise put in (0.2 px per axis: 0.28 px per corner)


def test_planner_spreads_rotations_and_skips_refused_poses():
    """The plan starts at the start pose, keeps the board inside the image region, has >= 15 deg between any
    two poses, and a pose the robot refuses is replaced (never returned)."""
    from vgmvs.calibration.config import BoardConfig
    from vgmvs.calibration.plan import board_in_view, plan_poses

    board = BoardConfig(squares=(7, 5), square_mm=25.0, marker_mm=18.0)
    X = se3.look_at(np.array([0.065, 0.0, -0.095]), np.array([0.0, 0.0, 0.05]), up=np.array([1.0, 0, 0]))
    T_w_b = se3.make(np.diag([1.0, -1.0, -1.0]), [0.4125, 0.0625, 0.0])  # centre at (0.5, 0, 0)
    T_w_c0 = se3.look_at(np.array([0.5, 0.0, 0.36]), np.array([0.5, 0.0, 0.0]), up=np.array([1.0, 0, 0]))
    cfg = PlanConfig(poses=20, roll_deg=20.0)
    refused = []

    def check(T_w_e):
        if T_w_e[1, 3] > 0.12:  # pretend the arm cannot reach far to +y
            refused.append(T_w_e)
            return "unreachable"
        return None

    plan = plan_poses(T_w_c0 @ se3.inv(X), X, T_w_b, board, K, (480, 640), cfg, check)
    assert len(plan.poses) == 20
    assert np.allclose(plan.poses[0].T_w_c, T_w_c0)
    assert refused and plan.refused == {"unreachable": len(refused)}
    assert all(p.T_w_e[1, 3] <= 0.12 for p in plan.poses)
    assert all(board_in_view(p.T_w_c, T_w_b, board, K, (480, 640), cfg.image_region) for p in plan.poses)
    spread = rotation_spread([p.T_w_c for p in plan.poses])
    assert spread["min_pair_deg"] >= 15.0, spread
    assert spread["axis_spread"] > 0.2, spread  # rotation axes not all parallel


def test_result_file_round_trip(tmp_path):
    """write_hand_eye -> load_hand_eye gives the solved T_e_c back; a file without one is a ConfigError."""
    from vgmvs.calibration.procedure import load_hand_eye, write_hand_eye

    T = se3.make(se3.rotvec_to_matrix(np.array([0.1, -0.2, 1.5])), [0.066, 0.002, -0.093])
    doc = {"T_e_c": T.tolist(), "method": "tsai"}
    path = write_hand_eye(doc, tmp_path / "he.yaml", ["vgmvs", "calibrate", "hand-eye", "x.yaml"])
    assert np.allclose(load_hand_eye(path), T, atol=1e-12)
    assert load_yaml(path)["method"] == "tsai"
    (tmp_path / "bad.yaml").write_text("method: tsai\n")
    with pytest.raises(ConfigError, match="T_e_c is not a 4x4 pose"):
        load_hand_eye(tmp_path / "bad.yaml")
    with pytest.raises(ConfigError, match="not found"):
        load_hand_eye(tmp_path / "missing.yaml")


def test_config_errors():
    """Bad hand-eye configs name the field."""
    base = load_yaml(CONFIG)
    with pytest.raises(ConfigError, match="board.marker_mm"):
        parse_hand_eye_config({**base, "board": {**base["board"], "marker_mm": 30.0}}, "x.yaml")
    with pytest.raises(ConfigError, match="plan.poses"):
        parse_hand_eye_config({**base, "plan": {**base["plan"], "poses": 2}}, "x.yaml")
    with pytest.raises(ConfigError, match="min_poses"):
        parse_hand_eye_config({**base, "min_poses": 30}, "x.yaml")
    with pytest.raises(ConfigError, match="plan.start 'scene' needs a scene"):
        parse_hand_eye_config({k: v for k, v in base.items() if k != "scene"}, "x.yaml")
    from vgmvs.calibration.charuco import make_board

    cfg = parse_hand_eye_config({**base, "board": {**base["board"], "dictionary": "DICT_5X5_10"}}, "x.yaml")
    with pytest.raises(ConfigError, match="not an OpenCV ArUco dictionary"):
        make_board(cfg.board)


def test_bundled_board_assets_match_the_config():
    """scenes/charuco_board.{png,obj} are what `vgmvs calibrate board` makes from the bundled config's board."""
    from vgmvs.calibration.charuco import board_image, board_mesh_obj

    board = parse_hand_eye_config(load_yaml(CONFIG)).board
    png = cv2.imread(str(ROOT / "scenes" / "charuco_board.png"), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(png, board_image(board, 8.0))
    assert (ROOT / "scenes" / "charuco_board.obj").read_text() == board_mesh_obj(board)


@pytest.mark.parametrize("name", ["hand_eye_panda", "hand_eye_franka"])
def test_bundled_configs_validate(registry, name):
    """The bundled hand-eye configs parse, and their robot (and scene) sections validate against the registry."""
    from vgmvs.config import resolve_component

    if name == "hand_eye_franka":
        pytest.importorskip("franky")  # the robot type needs its extra, vgmvs[franka]
    path = ROOT / "configs" / "calibrate" / f"{name}.yaml"
    cfg = parse_hand_eye_config(load_yaml(path), str(path))
    assert resolve_component("robot", cfg.robot, registry, str(path)).entry.name in ("pybullet_panda", "franka")
    if cfg.scene is not None:
        resolve_component("scene", cfg.scene, registry, str(path))
    assert cfg.plan.poses <= 20


def test_a_robot_mount_can_name_the_calibration_file(tmp_path, capsys):
    """`robot: {mount: he.yaml}` (relative to the run config): the robot's T_e_c is the file's; a missing file
    is one error line naming the field."""
    import yaml

    from vgmvs.calibration.procedure import write_hand_eye
    from vgmvs.cli import load_run_config_arg, main
    from vgmvs.runner import build_components

    T = se3.make(se3.rotvec_to_matrix(np.array([0.02, -0.01, 0.03])), [0.001, 0.052, -0.002])
    write_hand_eye({"T_e_c": T.tolist()}, tmp_path / "he.yaml")
    run = load_yaml(ROOT / "configs" / "kinematic_oracle.yaml")
    run["robot"]["mount"] = "he.yaml"
    (tmp_path / "run.yaml").write_text(yaml.safe_dump(run))
    cfg, _ = load_run_config_arg(str(tmp_path / "run.yaml"), [])
    parts = build_components(cfg)
    try:
        np.testing.assert_allclose(parts.robot.T_e_c, T, atol=1e-9)
    finally:
        parts.close()
    run["robot"]["mount"] = "missing_he.yaml"
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(run))
    assert main(["validate", str(tmp_path / "bad.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robot.mount" in err[0] and "missing_he.yaml" in err[0], err


def test_a_robot_error_exits_with_the_runs_fault_code(tmp_path, monkeypatch, capsys):
    """A robot error or safety stop during the calibration is exit 4 (vgmvs/exit_codes.py), the robot closed."""
    import vgmvs.calibration.procedure as procedure
    import vgmvs.runner as runner
    from vgmvs.cli import main
    from vgmvs.exit_codes import FAULT
    from vgmvs.types import RobotError

    closed = []

    class Robot:
        def close(self):
            closed.append(True)

    def calibrate(*args, **kwargs):
        raise RobotError("the arm stopped", reason="protective_stop")

    monkeypatch.setattr(runner, "build_world", lambda *args: (Robot(), None))
    monkeypatch.setattr(procedure, "calibrate", calibrate)
    out = tmp_path / "hand_eye.yaml"
    assert main(["calibrate", "hand-eye", str(CONFIG), "--out", str(out)]) == FAULT
    assert closed == [True] and not out.exists()
    assert "robot_error: protective_stop: the arm stopped" in capsys.readouterr().err
