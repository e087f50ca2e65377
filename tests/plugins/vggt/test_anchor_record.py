"""``vgmvs vggt anchor``: the anchor is the reference view a run of the same config captures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from vgmvs_vggt.anchor import list_anchors, read_anchor  # noqa: E402
from vgmvs_vggt.anchor_record import record_anchor  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]


def test_the_anchor_is_the_runs_reference_view(tmp_path):
    """On the kinematic robot (no simulator): the image, K and pose a run's reference would have, no model
    input size for a non-VGGT estimator."""
    from vgmvs.config import load_run_config
    from vgmvs.runner import build_components, capture_reference

    config = ROOT / "configs" / "kinematic_oracle.yaml"
    path = record_anchor(config, tmp_path, name="kin")
    anchor = read_anchor(path)
    parts = build_components(load_run_config(config))
    try:
        frame, T_w_e0 = capture_reference(parts)
    finally:
        parts.close()
    np.testing.assert_array_equal(anchor.rgb, frame.rgb)
    np.testing.assert_allclose(anchor.K, frame.K)
    np.testing.assert_allclose(anchor.meta["T_w_e"], T_w_e0)
    assert anchor.input_hw is None and "vgmvs vggt anchor" in anchor.meta["made_by"]


def test_the_shipped_ram_insertion_anchor_is_what_its_config_renders(tmp_path):
    """The stand-in's shipped anchor is the view configs/ram_insertion.yaml renders today (a renderer or scene
    change that moves it must record the anchor again), at the model input size the estimator reads."""
    pytest.importorskip("pybullet")
    model = ROOT / "models" / "vggt_omega_small_scenes" / "model.safetensors"
    assert list_anchors(model) == ["ram_insertion"]
    shipped = read_anchor(model.parent / "anchors" / "ram_insertion.json")
    fresh = read_anchor(record_anchor(ROOT / "configs" / "ram_insertion.yaml", tmp_path))
    assert shipped.input_hw == fresh.input_hw == (128, 160)
    np.testing.assert_allclose(shipped.K, fresh.K)
    diff = np.abs(shipped.rgb.astype(np.int16) - fresh.rgb.astype(np.int16))
    assert diff.mean() < 0.5 and np.percentile(diff, 99) <= 3  # rounding across CPUs, not another view
