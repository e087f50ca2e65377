"""Registration, configs and the latency bench command of the IBVS plugin."""

from __future__ import annotations

from pathlib import Path

import pytest

from vgmvs.config import ConfigError, load_run_config, resolve_run_config

CONFIGS = Path(__file__).resolve().parents[3] / "configs"


def test_components_registered(registry):
    """ibvs controller, orb_ibvs and artvs estimators come from the ibvs plugin."""
    assert registry.get("controller", "ibvs").plugin == "ibvs"
    assert registry.get("estimator", "orb_ibvs").plugin == "ibvs"
    assert registry.get("estimator", "artvs").plugin == "ibvs"


def test_artvs_requires_an_explicit_descriptor(registry):
    """artvs without `descriptor` is refused, so every result.json says which backend made it."""
    from vgmvs.config import parse_run_config

    cfg = parse_run_config({"scene": {"type": "kinematic_scene"}, "robot": {"type": "kinematic"},
                            "estimator": {"type": "artvs"}, "controller": {"type": "ibvs"}})
    with pytest.raises(ConfigError, match="estimator.descriptor"):
        resolve_run_config(cfg, registry)


@pytest.mark.parametrize("name", ["ram_insertion", "cable_picking", "cable_insertion"])
@pytest.mark.parametrize("method", ["orb_ibvs", "artvs"])
def test_scene_configs_validate(registry, name, method):
    """The six baseline configs validate against the registered components (where the scene plugin loads)."""
    if "pybullet_scene" not in registry.names("scene"):
        pytest.skip("vgmvs_pybullet not available")
    cfg = load_run_config(CONFIGS / f"{name}_{method}.yaml")
    resolved = resolve_run_config(cfg, registry)
    assert resolved["controller"].entry.name == "ibvs"
    if method == "artvs":
        assert cfg.estimator.options()["descriptor"]["type"] == "dense_sift"


def test_bench_runs_and_reports_positive_latency():
    """`ibvs-bench` rows: one per estimator and size, positive times, ART-VS rows carry the weight-free label."""
    from vgmvs_ibvs.bench import run_bench

    rows = run_bench([(120, 160)], 2, ["orb_ibvs", "artvs_coarse", "artvs_tiled"], threads=1)
    assert [r["estimator"] for r in rows] == ["orb_ibvs", "artvs_coarse", "artvs_tiled"]
    assert all(r["median_ms"] > 0 and r["n_points"] >= 4 for r in rows)
    assert rows[2]["phase"] == "tiled" and rows[1]["phase"] == "coarse"
    assert "weight-free" in rows[1]["label"]
