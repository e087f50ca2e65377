"""`vgmvs vggt bench` modes the GPU check uses: --compile (wiring, with dynamo's eager backend so no compiler
runs) and --train (the pre-training step's throughput)."""

from __future__ import annotations

import argparse
import json

import pytest

torch = pytest.importorskip("torch")

from vgmvs_vggt.bench import bench, format_report  # noqa: E402
from vgmvs_vggt.cli import add_commands  # noqa: E402


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="vgmvs")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_compiled_step_is_timed_and_checked_against_eager():
    """The compiled step replaces the model's calls, times its first call, gives the eager pose, is undone."""
    r = bench(preset="vggt_omega_tiny", height=48, width=64, iters=1, warmup=1, compile_mode="reduce-overhead",
              compile_backend="eager", pair=False)
    comp = r["compile"]
    assert comp["mode"] == "reduce-overhead" and comp["backend"] == "eager" and "_restore" not in comp
    assert comp["first_call_ms"] > 0
    assert comp["max_abs_diff_vs_eager"] < 1e-6  # tracing only: the same kernels run
    assert "torch.compile mode reduce-overhead: first call (compiling)" in format_report(r)
    json.dumps(r)
    with pytest.raises(ValueError, match="compile mode 'fast'"):
        bench(preset="vggt_omega_tiny", height=48, width=64, iters=1, warmup=0, compile_mode="fast", pair=False)


def test_train_mode_reports_pairs_per_second(capsys):
    argv = ["vggt", "bench", "--train", "--preset", "vggt_omega_tiny", "--height", "48", "--width", "64", "--batch",
            "4", "--iters", "2", "--warmup", "1", "--json"]
    assert _run(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["batch_pairs"] == 4 and r["input_hw"] == [48, 64] and r["loss_finite"]
    assert r["pairs_per_s"] == pytest.approx(4 * 1000.0 / r["step"]["median_ms"])
    assert r["step"]["median_ms"] > 0 and r["parameters"] > 500_000


def test_vs_modules_times_both_step_paths_and_compares_their_poses(data_dir, capsys):
    """--vs-modules times the default (fused) step and the module path interleaved, with their pose difference;
    --checkpoint times a given model (its preset detected)."""
    ckpt = str(data_dir / "vggt_omega_tiny" / "model.safetensors")
    argv = ["vggt", "bench", "--checkpoint", ckpt, "--height", "48", "--width", "64", "--iters", "2", "--warmup",
            "1", "--no-pair", "--vs-modules", "--json"]
    assert _run(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["checkpoint"] == ckpt and r["preset"] == "vggt_omega_tiny" and r["step_path"] == "fused"
    assert r["step_modules"]["median_ms"] > 0 and r["plain_over_modules"]["median_ms"] > 0
    assert r["max_abs_diff_vs_modules"] < 1e-5
    assert "servo step, module path:" in format_report(r)
    compiled = bench(preset="vggt_omega_tiny", height=48, width=64, iters=1, warmup=0, compile_mode="default",
                     compile_backend="eager", pair=False)
    assert compiled["step_path"] == "modules"  # --compile wraps the module path's calls


def test_images_time_and_compare_on_given_views(data_dir, tmp_path):
    """--images takes a reference-set shard: the input size is its images', the poses are compared on all views."""
    import numpy as np

    rng = np.random.default_rng(0)
    shard = tmp_path / "ref.npz"
    np.savez(shard, reference=rng.integers(0, 256, (48, 64, 3), dtype=np.uint8),
             images=rng.integers(0, 256, (5, 48, 64, 3), dtype=np.uint8))
    r = bench(checkpoint=str(data_dir / "vggt_omega_tiny" / "model.safetensors"), images=str(shard), iters=1,
              warmup=0, pair=False, vs_modules=True)
    assert r["input_hw"] == [48, 64] and r["compared_views"] == 5 and r["max_abs_diff_vs_modules"] < 1e-5
    assert "5 views of" in format_report(r)


def test_anchored_times_the_anchored_step_beside_the_plain_one(capsys):
    argv = ["vggt", "bench", "--preset", "vggt_omega_tiny", "--height", "48", "--width", "64", "--iters", "2",
            "--warmup", "1", "--no-pair", "--anchored", "--json"]
    assert _run(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["step_anchored"]["median_ms"] > 0 and r["anchored_over_plain"]["cpu_median_ms"] > 0
    assert "servo step, anchored:" in format_report(r)
