"""`vgmvs run` exit codes: done, not converged / task failed, safety stop / robot error / crash, bad config,
Ctrl-C; documented in `vgmvs run --help`; a bench records every ending as a result."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vgmvs.cli import main
from vgmvs.exit_codes import DONE, FAULT, INTERRUPTED, NOT_CONVERGED, run_exit_code
from vgmvs.types import RunResult

ROOT = Path(__file__).resolve().parents[1]
ORACLE = str(ROOT / "configs/kinematic_oracle.yaml")


def _run(tmp_path, *sets: str) -> tuple[int, dict]:
    rc = main(["run", ORACLE, "--out", str(tmp_path), "--set", "record.plot=false", *[f"--set={s}" for s in sets]])
    return rc, json.loads((tmp_path / "result.json").read_text())


def test_converged_with_the_task_done_exits_0(tmp_path):
    rc, result = _run(tmp_path)
    assert (rc, result["reason"], result["success"]) == (DONE, "converged", True)


def test_timeout_exits_3(tmp_path):
    rc, result = _run(tmp_path, "loop.timeout_s=0.1")
    assert (rc, result["reason"]) == (NOT_CONVERGED, "timeout")


def test_a_safety_stop_exits_4(tmp_path):
    rc, result = _run(tmp_path, "safety.max_linear_speed=0.01")
    assert rc == FAULT and result["reason"].startswith("safety: the TCP moved at"), result["reason"]


def test_a_component_exception_exits_4_without_a_traceback(tmp_path, monkeypatch, capsys):
    from vgmvs_reference.oracle import OracleEstimator

    def crash(self, frame):
        raise RuntimeError("estimator went rogue")

    monkeypatch.setattr(OracleEstimator, "estimate", crash)
    rc, result = _run(tmp_path)
    err = capsys.readouterr()
    assert (rc, result["reason"]) == (FAULT, "error")
    assert "error: RuntimeError: estimator went rogue" in err.out and "Traceback" not in err.err


def test_a_robot_error_exits_4(tmp_path, monkeypatch):
    from vgmvs_reference.kinematic_robot import KinematicRobot

    from vgmvs.types import RobotError

    calls = []

    def reflex(self, T_w_e_goal):
        calls.append(T_w_e_goal)
        raise RobotError("libfranka: cartesian_reflex", reason="reflex")

    monkeypatch.setattr(KinematicRobot, "command", reflex)
    rc, result = _run(tmp_path)
    assert (rc, result["reason"]) == (FAULT, "reflex") and len(calls) == 1


def test_a_bad_config_exits_2_and_ctrl_c_130(tmp_path, monkeypatch):
    assert main(["run", ORACLE, "--out", str(tmp_path), "--set", "loop.tau_t_mm=-1"]) == 2
    from vgmvs_reference.oracle import OracleEstimator

    def interrupted(self, frame):
        raise KeyboardInterrupt

    monkeypatch.setattr(OracleEstimator, "estimate", interrupted)
    assert main(["run", ORACLE, "--out", str(tmp_path)]) == INTERRUPTED


def test_a_converged_trial_whose_task_failed_exits_3_and_a_dry_run_0():
    def result(reason: str, success: bool | None) -> RunResult:
        return RunResult(converged=reason == "converged", reason=reason, iterations=1, e_t_mm=0.1, e_R_deg=0.1,
                         success=success, steps=[], T_w_e_final=np.eye(4), T_w_e0=np.eye(4), sim_time_s=1.0,
                         wall_time_s=1.0)

    assert run_exit_code(result("converged", False)) == NOT_CONVERGED
    assert run_exit_code(result("converged", None)) == DONE  # a scene without a task check
    assert run_exit_code(result("timeout", None), dry_run=True) == DONE  # a dry run ends by timeout
    assert run_exit_code(result("safety: command leaves the workspace box", None), dry_run=True) == FAULT
    assert run_exit_code(result("collision", False)) == NOT_CONVERGED  # a simulated arm's refusal is an outcome


def test_run_help_lists_the_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for code in ("0 converged and the task done", "3 not converged or the task failed", "4 a safety stop",
                 "2 bad config", "130 interrupted"):
        assert code in text


def test_bench_takes_set_and_no_parser_takes_abbreviations(capsys):
    from vgmvs.commands.bench import _load

    assert main(["bench", "bench/ci", "--set", "seed=8123", "--dry-run"]) == 0
    assert "OK" in capsys.readouterr().out
    assert _load("bench/ci", ["seed=8123"]).seed == 8123 != _load("bench/ci", []).seed
    with pytest.raises(SystemExit) as exit_:
        main(["bench", "bench/ci", "--sett", "large", "--dry-run"])  # once read as --settings
    assert exit_.value.code == 2
    with pytest.raises(SystemExit):
        main(["run", ORACLE, "--dry"])  # not --dry-run


# ----- vgmvs collect and vgmvs teach --collect: the same codes (vgmvs.exit_codes.collect_exit_code) -----

SWEEP = {"scene": {"type": "kinematic_scene"},
         "robot": {"type": "kinematic", "max_linear_speed": 2.0, "max_angular_speed": 5.0, "image_hw": [12, 16]},
         "spiral": {"r_max_mm": 20, "length_mm": 60, "turns": 2, "duration_s": 1.0, "camera_fps": 20, "seed": 7},
         "capture": {"control_hz": 240, "progress": False}}


def _sweep_config(tmp_path, **sections) -> str:
    import yaml

    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({**SWEEP, **sections}))
    return str(path)


def test_collect_exits_0_when_recorded_or_stopped_at_max_frames(tmp_path, capsys):
    config = _sweep_config(tmp_path)
    assert main(["collect", config, "--out", str(tmp_path / "a")]) == DONE
    assert "complete: 21/21 frames" in capsys.readouterr().out
    assert main(["collect", config, "--out", str(tmp_path / "b"), "--set", "capture.max_frames=5"]) == DONE
    assert "stopped at capture.max_frames=5" in capsys.readouterr().out


def test_collect_and_teach_collect_exit_4_on_a_safety_stop(tmp_path, capsys):
    config = _sweep_config(tmp_path, safety={"max_distance_m": 0.01})
    assert main(["collect", config, "--out", str(tmp_path / "ds")]) == FAULT
    err = capsys.readouterr().err
    assert "error: robot_error: safety: command is 0.0" in err and "Traceback" not in err
    assert json.loads((tmp_path / "ds" / "meta.json").read_text())["status"].startswith("robot_error: safety")
    assert main(["teach", config, "--out", str(tmp_path / "taught"), "--now", "--collect"]) == FAULT
    assert "error: robot_error: safety: command is 0.0" in capsys.readouterr().err
    assert (tmp_path / "taught" / "taught.yaml").is_file()  # the target was taught before the sweep stopped


def test_collect_and_teach_exit_4_on_a_component_exception_without_a_traceback(tmp_path, monkeypatch, capsys):
    from vgmvs_reference.kinematic_robot import KinematicRobot

    capture = KinematicRobot.capture
    calls = []

    def flaky(self):
        calls.append(1)
        if len(calls) > 3:
            raise RuntimeError("camera driver crashed")
        return capture(self)

    monkeypatch.setattr(KinematicRobot, "capture", flaky)
    config = _sweep_config(tmp_path)
    assert main(["collect", config, "--out", str(tmp_path / "ds")]) == FAULT
    err = capsys.readouterr().err
    assert "error: RuntimeError: camera driver crashed" in err and "Traceback" not in err
    calls.clear()
    assert main(["teach", config, "--out", str(tmp_path / "taught"), "--now", "--collect"]) == FAULT
    assert "error: RuntimeError: camera driver crashed" in capsys.readouterr().err


def test_collect_exit_code_of_each_status():
    from vgmvs.exit_codes import collect_exit_code

    assert collect_exit_code("complete") == DONE
    assert collect_exit_code("partial", at_limit=True) == DONE
    assert collect_exit_code("partial") == NOT_CONVERGED  # the sweep ended before its frames
    assert collect_exit_code("tracking_error: the TCP is 12 mm off the spiral") == NOT_CONVERGED
    assert collect_exit_code("robot_error: unreachable: goal at [1, 0, 0] m (at t = 0.2 s of 1 s)") == NOT_CONVERGED
    assert collect_exit_code("robot_error: reflex: libfranka: cartesian_reflex (at t = 0.2 s of 1 s)") == FAULT
    assert collect_exit_code("robot_error: safety: the TCP moved at 0.4 m/s (at t = 0.2 s of 1 s)") == FAULT
    assert collect_exit_code("error: RuntimeError: boom") == FAULT
    assert collect_exit_code("interrupted") == INTERRUPTED


def test_collect_and_teach_help_list_the_exit_codes(capsys):
    for command in ("collect", "teach"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        for code in ("3 the sweep ended early", "4 a safety stop", "2 bad config", "130 interrupted"):
            assert code in text, (command, code)


def test_a_refused_move_to_the_start_is_the_trial_s_reason(tmp_path, monkeypatch, capsys):
    """A hardware arm's reflex on the way to the start ends the run with that reason (exit 4), not a traceback."""
    from vgmvs_reference.kinematic_robot import KinematicRobot

    from vgmvs.types import RobotError

    reset = KinematicRobot.reset
    calls = []

    def reflex_on_the_second(self, T_w_e):  # the first reset takes the reference
        calls.append(1)
        if len(calls) > 1:
            raise RobotError("libfranka: goal is unreachable", reason="reflex")
        return reset(self, T_w_e)

    monkeypatch.setattr(KinematicRobot, "reset", reflex_on_the_second)
    rc, result = _run(tmp_path)
    assert (rc, result["reason"], result["iterations"]) == (FAULT, "reflex", 0)
    assert "error: the move to the start failed: reflex: libfranka: goal is unreachable" in capsys.readouterr().err
