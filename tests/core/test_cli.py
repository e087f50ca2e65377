"""The `vgmvs` command line: run writes result.json/steps.csv, validate, exit codes."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

from vgmvs.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_run_kinematic_oracle_writes_results(tmp_path, capsys):
    rc = main(["run", str(ROOT / "configs/kinematic_oracle.yaml"), "--out", str(tmp_path)])
    assert rc == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["converged"] is True and result["reason"] == "converged"
    assert result["e_t_mm"] < 0.3 and result["e_R_deg"] < 0.3
    assert result["success"] is True
    assert result["config"]["estimator"]["type"] == "oracle"
    rows = list(csv.DictReader(open(tmp_path / "steps.csv")))
    assert len(rows) == result["iterations"]
    assert (tmp_path / "plot.png").stat().st_size > 1000
    assert "terminal error" in capsys.readouterr().out


def test_non_converged_trial_is_a_result_not_a_crash(tmp_path):
    rc = main(["run", str(ROOT / "configs/kinematic_oracle.yaml"), "--out", str(tmp_path),
               "--set", "estimator.failure_rate=1.0", "--set", "record.plot=false"])
    assert rc == 3  # not converged: a result, with its own exit code (tests/test_exit_codes.py)
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["converged"] is False and result["reason"] == "estimator_failed"


def test_validate_reports_bad_type_with_exit_code_2(tmp_path, capsys):
    assert main(["validate", str(ROOT / "configs/kinematic_oracle.yaml")]) == 0
    assert main(["validate", str(ROOT / "configs/kinematic_oracle.yaml"), "--set", "estimator.type=nope"]) == 2
    err = capsys.readouterr().err
    assert "nope" in err and "oracle" in err


def test_import_vgmvs_is_light():
    """`import vgmvs` and the core loop import no torch, pybullet, cv2 or rerun."""
    code = ("import sys, vgmvs, vgmvs.runner, vgmvs.loop, vgmvs.config, vgmvs.se3; "
            "print(sorted(m for m in ('torch', 'pybullet', 'cv2', 'rerun') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_missing_artifact_names_the_command_that_makes_it(tmp_path, capsys):
    """A run whose adapter file is missing says which `vgmvs` command makes it."""
    from vgmvs.artifacts import hint_for

    hint = hint_for("artifacts/cable_picking/standin/sim3.json: not found", start=ROOT)
    assert "vgmvs collect configs/collect/cable_picking.yaml" in hint
    assert "--out artifacts/cable_picking/standin/sim3.json" in hint
    assert hint_for("some/other/file: not found", start=ROOT) is None
    assert "vgmvs collect" in hint_for(f"[Errno 2] No such file: '{ROOT}/data/ram_insertion/meta.json'", start=ROOT)
    # a run folder's own data/ is not the manifest's data/{scene}
    assert hint_for("[Errno 2] No such file: 'runs/x/data/val/ram_insertion/reference.npz'", start=ROOT) is None


def test_the_cli_runs_numpy_with_one_openblas_thread():
    """vgmvs sets OPENBLAS_NUM_THREADS=1 before numpy loads (a single bench worker included); a user's value wins."""
    code = ("import os, vgmvs.cli, numpy; "
            "print(os.environ['OPENBLAS_NUM_THREADS'], len(os.listdir('/proc/self/task')))")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    value, threads = out.stdout.split()
    assert value == "1"
    if os.path.isdir("/proc/self/task"):
        assert int(threads) == 1  # the interpreter's own thread only: no OpenBLAS worker threads
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert out.stdout.split()[0] == "2"
