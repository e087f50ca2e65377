"""Data-parallel fine-tuning: two CPU processes with gloo under torchrun end with identical weights on both
ranks, and match a single-process run on the same data and global batch."""

import os
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from adapters_helpers import adapt_cli, finetune_config, read_head, write_dataset  # noqa: E402
from vgmvs_adapters.finetune import read_artifact_meta  # noqa: E402

# Single- and two-process runs differ only in float reduction order (per-rank means averaged by DDP versus one
# mean over the global batch, smaller matmuls): after 4 AdamW steps at lr 1e-3 the weights agree to this.
ATOL = 1e-5


def test_two_gloo_processes_match_each_other_and_one_process(tmp_path):
    data = write_dataset(tmp_path / "data", n=24, hw=(32, 32))
    cfg = finetune_config(tmp_path / "ft.yaml", epochs=2, batch_size=4, steps_per_epoch=2, backend="gloo")
    single = tmp_path / "single.safetensors"
    assert adapt_cli(["adapt", str(cfg), "--dataset", str(data), "--out", str(single)]) == 0

    ddp = tmp_path / "ddp.safetensors"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "VGMVS_DISABLE_PLUGIN_AUTOLOAD": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "vgmvs.commands.adapt", str(cfg), "--dataset", str(data), "--out", str(ddp)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]

    meta = read_artifact_meta(ddp)
    assert meta["ddp"]["world_size"] == 2
    assert meta["ddp"]["max_abs_diff_across_ranks"] == 0.0  # both ranks hold bit-identical weights
    a, b = read_head(single), read_head(ddp)
    assert a.keys() == b.keys()
    diff = max(float((a[k] - b[k]).abs().max()) for k in a)
    assert diff < ATOL, f"single vs DDP weights differ by {diff}"
    np.testing.assert_allclose(meta["T_e_c"], read_artifact_meta(single)["T_e_c"], atol=ATOL)
    # ... and the runs did train: the weights moved from the random initialisation by far more than ATOL
    from vgmvs_vggt.estimator import VggtOmegaEstimator
    from vgmvs_vggt.estimator_config import VggtOmegaConfig

    init = VggtOmegaEstimator(VggtOmegaConfig(preset="vggt_omega_tiny", allow_random_weights=True, device="cpu"))
    moved = max(float((a[f"camera_head.{k}"] - v).abs().max()) for k, v in init.model.camera_head.state_dict().items())
    assert moved > 100 * ATOL
    print(f"single vs two-process max |dw| = {diff:.3g}; max |dw| from init = {moved:.3g}")
