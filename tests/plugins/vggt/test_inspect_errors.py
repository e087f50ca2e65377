"""`vgmvs vggt inspect` on a file that is not a complete checkpoint: one `error:` line and exit 2, no traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("torch")


def _inspect(path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vgmvs.cli", "vggt", "inspect", str(path)], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("kind", ["truncated", "text", "empty", "suffix"])
def test_inspect_broken_file_is_one_error_line(kind, data_dir, tmp_path):
    good = (data_dir / "vggt_omega_tiny" / "model.safetensors").read_bytes()
    path = tmp_path / ("model.txt" if kind == "suffix" else "model.safetensors")
    path.write_bytes({"truncated": good[: len(good) // 2], "text": b"hello\n" * 10, "empty": b"",
                      "suffix": good}[kind])
    res = _inspect(path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {path}: "), res.stderr
    assert "Traceback" not in res.stderr
    want = {"truncated": "truncated safetensors file", "text": "not a safetensors file",
            "empty": "not a safetensors file", "suffix": "unknown checkpoint type"}[kind]
    assert want in lines[0]
