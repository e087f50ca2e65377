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
