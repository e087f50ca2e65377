"""Data-parallel stand-in training: two CPU processes with gloo under torchrun stay bit-identical."""

import json
import os
import subprocess
import sys

import pytest
import yaml

pytest.importorskip("pybullet")
pytest.importorskip("torch")

from vgmvs.resources import folder  # noqa: E402


def _vgmvs(args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "vgmvs.cli", *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def test_two_gloo_processes_train_in_step(tmp_path):
    run = yaml.safe_load((folder("configs") / "ram_insertion_oracle.yaml").read_text())
    run["robot"]["camera"].update(height=60, width=80)
    (tmp_path / "run.yaml").write_text(yaml.safe_dump(run))
    cfg = {
        "data": {"tasks": {"ram_insertion": str(tmp_path / "run.yaml")}, "shards_per_task": 1,
                 "views_per_shard": 4, "model_hw": [48, 64]},
        "val_shards_per_task": 1,
        "train": {"init": None, "preset": "vggt_omega_tiny", "batch_size": 4, "time_budget_min": 0.05,
                  "warmup_steps": 1, "points": 16, "eval_views": 3, "threads": 1, "backend": "gloo"},
    }
    (tmp_path / "standin.yaml").write_text(yaml.safe_dump(cfg))
    out = tmp_path / "out"
    # render once in one process, so the two ranks only train
    data = _vgmvs(["pretrain", "scene-data", str(tmp_path / "standin.yaml"), "--out", str(out), "--workers", "1"])
    assert data.returncode == 0, data.stderr[-3000:]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "VGMVS_DISABLE_PLUGIN_AUTOLOAD": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "vgmvs.cli", "pretrain", "scene-train", str(tmp_path / "standin.yaml"), "--out", str(out),
           "--workers", "1"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ddp"]["world_size"] == 2
    assert summary["ddp"]["max_abs_diff_across_ranks"] == 0.0  # DDP kept both ranks' weights identical
    assert summary["steps"] >= 1 and summary["pairs_seen"] == 4 * summary["steps"]
    assert (out / "model.safetensors").exists() and (out / "checkpoint.pt").exists()
