"""`vgmvs vggt inspect` and `vgmvs vggt bench` (argparse wiring and output)."""

from __future__ import annotations

import argparse
import json

import pytest

pytest.importorskip("torch")

from vgmvs_vggt.cli import add_commands  # noqa: E402


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="vgmvs")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_inspect_reports_variant_preset_counts_dtypes(data_dir, capsys):
    assert _run(["vggt", "inspect", str(data_dir / "vggt_omega_tiny" / "model.safetensors"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["variant"], info["preset"]) == ("vggt_omega", "vggt_omega_tiny")
    cfg = json.loads((data_dir / "vggt_omega_tiny" / "config.json").read_text())
    assert info["parameters_per_module"] == cfg["num_parameters_per_top_module"]
    assert info["parameters"] == cfg["num_parameters"]
    assert set(info["dtypes"]) == {"float16", "float32"}


def test_bench_prints_latencies(capsys):
    argv = ["vggt", "bench", "--preset", "vggt_omega_tiny", "--height", "48", "--width", "64", "--iters", "2",
            "--warmup", "1", "--json"]
    assert _run(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["model_hw"] == [48, 64] and r["device"].startswith("cpu")
    for key in ("step_cached", "pair_uncached"):
        assert r[key]["median_ms"] > 0 and r[key]["p90_ms"] >= r[key]["median_ms"]
    assert r["torch"] and r["threads"] >= 1


def test_bench_symmetric_and_long_side(capsys):
    """--symmetric times the symmetric step beside the plain one; --long-side resizes before the model."""
    argv = ["vggt", "bench", "--preset", "vggt_omega_tiny", "--height", "48", "--width", "64", "--iters", "2",
            "--warmup", "1", "--long-side", "32", "--symmetric", "--no-pair", "--json"]
    assert _run(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["model_hw"] == [32, 32]  # 48x64 at long side 32 -> 24x32 -> patch multiples
    assert r["step_symmetric"]["median_ms"] > 0 and r["step_cached"]["median_ms"] > 0
    assert r["symmetric_over_plain"] == r["step_symmetric"]["median_ms"] / r["step_cached"]["median_ms"]
    assert _run(argv[:-1]) == 0 and "servo step, symmetric:" in capsys.readouterr().out
