"""Bundled data found through the import system, configs by name, and how relative paths in a config resolve."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vgmvs import resources
from vgmvs.cli import main
from vgmvs.config import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def test_bundled_folders_are_the_checkouts_folders_in_an_editable_install():
    for name in resources.FOLDERS:
        assert resources.folder(name) == (ROOT / name).resolve()
    assert resources.bundled_path("models/vggt_omega_small_sim/model.safetensors").is_file()
    assert resources.bundled_path("models/nope.safetensors") is None
    assert resources.bundled_path("elsewhere/model.safetensors") is None


def test_configs_by_name():
    names = resources.config_names()
    assert {"ram_insertion_oracle", "kinematic_oracle", "bench/table1", "collect/kinematic"} <= set(names)
    for arg in ("ram_insertion_oracle", "ram_insertion_oracle.yaml", "configs/ram_insertion_oracle.yaml"):
        assert resources.config_path(arg) == ROOT / "configs" / "ram_insertion_oracle.yaml"
    with pytest.raises(ConfigError, match="did you mean .*ram_insertion_oracle"):
        resources.config_path("ram_insertion_orcale")
    with pytest.raises(ConfigError, match="no bundled config"):
        resources.config_path("../pyproject")


def test_relative_paths_resolve_from_config_folder_then_cwd_then_bundled(tmp_path, monkeypatch):
    cfg_dir, cwd = tmp_path / "cfg", tmp_path / "cwd"
    (cfg_dir / "models").mkdir(parents=True)
    cwd.mkdir()
    (cfg_dir / "mine.safetensors").write_bytes(b"x")
    (cwd / "here.json").write_text("{}")
    (cfg_dir / "models" / "shadow.json").write_text("{}")
    monkeypatch.chdir(cwd)
    data = {"estimator": {"type": "e", "checkpoint": "mine.safetensors", "other": "here.json",
                          "model": "models/vggt_omega_small_sim/model.safetensors", "gone": "gone/x.json",
                          "shadow": "models/shadow.json", "nested": [{"p": "mine.safetensors"}],
                          "word": "mine", "template": "artifacts/{task}/sim3.json"},
            "record": {"rerun": "mine.safetensors"}}
    out = resources.resolve_config_paths(data, cfg_dir, ("estimator",))
    est = out["estimator"]
    assert est["checkpoint"] == str((cfg_dir / "mine.safetensors").resolve())  # 1. the config's folder
    assert est["other"] == "here.json"  # 2. the current directory (left relative: it already resolves)
    assert est["model"] == str(ROOT / "models" / "vggt_omega_small_sim" / "model.safetensors")  # 3. bundled
    assert est["shadow"] == str((cfg_dir / "models" / "shadow.json").resolve())  # the config's folder wins
    assert est["gone"] == "gone/x.json"  # nowhere: left as written, for the component to report
    assert est["nested"] == [{"p": str((cfg_dir / "mine.safetensors").resolve())}]
    assert est["word"] == "mine" and est["template"] == "artifacts/{task}/sim3.json"
    assert out["record"] == data["record"]  # only the sections asked for


def test_run_by_name_from_any_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "kinematic_oracle", "--out", "run", "--set", "record.plot=false"]) == 0
    assert json.loads((tmp_path / "run" / "result.json").read_text())["converged"] is True
    assert "converged" in capsys.readouterr().out


def test_configs_copy_then_run_the_copy(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["configs", "copy", "ram_insertion", "mine"]) == 0
    copied = tmp_path / "mine" / "ram_insertion.yaml"
    assert copied.read_text() == (ROOT / "configs" / "ram_insertion.yaml").read_text()
    assert main(["validate", str(copied)]) == 0  # models/... and artifacts/... resolve to the bundled files
    assert main(["configs", "copy", "ram_insertion", "mine"]) == 2  # no silent overwrite
    assert "--force" in capsys.readouterr().err
    assert main(["configs", "copy", "bench", "all_bench"]) == 0
    assert sorted(p.name for p in (tmp_path / "all_bench" / "bench").iterdir()) == \
        sorted(p.name for p in (ROOT / "configs" / "bench").glob("*.yaml"))
    assert main(["configs", "list"]) == 0
    listing = capsys.readouterr().out
    assert "ram_insertion_oracle" in listing and "bench/table1" in listing
