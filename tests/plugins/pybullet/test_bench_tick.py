"""`vgmvs sim bench --json` prints JSON only: what the EGL plugin prints from C goes to stderr."""

import json
import subprocess
import sys

import pytest

pytest.importorskip("pybullet")


def test_tick_bench_json_parses_with_both_renderers():
    cmd = [sys.executable, "-m", "vgmvs_pybullet.bench_tick", "--scene", "cable_insertion", "--sizes", "48x64",
           "--renderers", "tiny", "egl", "--ticks", "2", "--json"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=True)
    rows = json.loads(done.stdout)
    assert [(r["requested"], r["hw"], r["ticks"]) for r in rows] == [("tiny", "48x64", 2), ("egl", "48x64", 2)]
    assert all(r["median_tick_ms"] >= r["median_render_ms"] > 0 for r in rows)
