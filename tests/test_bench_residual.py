"""The residual bench's plan: seeded residuals normal to the task axis, the same for every mode; the table."""

import math

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.bench.residual import format_table, load_residual_bench, sample_residual, trial_seed
from vgmvs.config import ConfigError


def test_residual_is_in_range_and_normal_to_the_axis():
    axis = np.array([0.0, 0.0, 1.0])
    for seed in range(20):
        T = sample_residual(np.random.default_rng(seed), (0.6, 1.0), (0.05, 0.2), axis)
        t_mm = T[:3, 3] * 1000
        assert 0.6 <= np.linalg.norm(t_mm) <= 1.0
        assert abs(t_mm @ axis) < 1e-9
        assert 0.05 - 1e-9 <= math.degrees(se3.angle(T)) <= 0.2 + 1e-9


def test_same_seed_same_residual_and_seeds_differ_by_trial():
    s = trial_seed(0, "ram_insertion", 1, 3)
    a = sample_residual(np.random.default_rng(s), (0.1, 0.3), (0.05, 1.0), np.array([0, 0, 1.0]))
    b = sample_residual(np.random.default_rng(s), (0.1, 0.3), (0.05, 1.0), np.array([0, 0, 1.0]))
    assert np.array_equal(a, b)
    assert len({trial_seed(0, "ram_insertion", 1, i) for i in range(50)}) == 50


def test_bundled_configs_load_and_the_table_counts():
    bench = load_residual_bench("contact/residual")
    assert set(bench.tasks) == {"ram_insertion", "cable_insertion"}
    assert load_residual_bench("contact/residual_tilt").angle_deg == (0.2, 1.0)
    rows = [{"task": "ram_insertion", "mode": "force_guided", "bin": [0.1, 0.3], "success": ok} for ok in (1, 1, 0)]
    table = format_table(bench, rows)
    assert "| RAM insertion | force guided | 67 % (2/3) |" in table


def test_bad_config_is_one_error(tmp_path):
    p = tmp_path / "b.yaml"
    p.write_text("tasks: {}\ntrials: 0\n")
    with pytest.raises(ConfigError, match="trials"):
        load_residual_bench(p)
