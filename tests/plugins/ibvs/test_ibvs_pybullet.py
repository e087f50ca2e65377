"""ORB-IBVS and weight-free ART-VS in the PyBullet RAM-insertion scene (Thor approximation), against ground truth."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("pybullet")

from vgmvs.config import load_run_config  # noqa: E402
from vgmvs.runner import build_components, run_trial  # noqa: E402
from vgmvs.types import REASONS  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[3] / "configs"


def _run(name: str, overrides: list[str], registry):
    if "pybullet_scene" not in registry.names("scene"):
        pytest.skip("vgmvs_pybullet is not registered")
    cfg = load_run_config(CONFIGS / name, overrides)
    parts = build_components(cfg, registry)
    try:
        return run_trial(cfg, parts)
    finally:
        parts.close()


def test_orb_ibvs_converges_in_ram_insertion_from_small_perturbation(registry):
    """Small perturbation, seed 0 (about 3 cm / 14 deg): converged, terminal error < 0.6 mm and < 0.6 deg.

    Measured 0.18 mm / 0.32 deg in 26 iterations (gain 30/s at 30 Hz, homography RANSAC, automatic tool mask)."""
    result = _run("ram_insertion_orb_ibvs.yaml", ["trial.perturbation=small", "trial.seed=0", "loop.timeout_s=10"],
                  registry)
    assert result.converged, (result.reason, result.iterations)
    assert result.info["start_e_t_mm"] > 20
    assert result.e_t_mm < 0.6
    assert result.e_R_deg < 0.6


def test_artvs_weight_free_runs_a_trial_in_ram_insertion(registry):
    """Weight-free ART-VS runs a (short) trial end to end; whatever happens is a reason, not a crash."""
    result = _run("ram_insertion_artvs.yaml", ["trial.perturbation=small", "trial.seed=0", "loop.timeout_s=0.3"],
                  registry)
    assert result.reason in REASONS
    assert result.iterations >= 1
    assert all(s.ok or s.failure for s in result.steps)
