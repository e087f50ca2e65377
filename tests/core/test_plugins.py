"""Plugin discovery through entry points, the registry's refusals, and load-failure reports."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vgmvs.plugins import Registry, RegistryError, build_registry, plugin_manager

HERE = Path(__file__).resolve().parent
EXAMPLE = HERE.parent / "thirdparty_plugin"


def test_first_party_components_are_registered(registry):
    assert "oracle" in registry.names("estimator")
    assert "kinematic" in registry.names("robot")
    assert "pbvs" in registry.names("controller")
    assert registry.get("estimator", "oracle").distribution == "vgmvs"


def test_unknown_name_lists_the_available_ones(registry):
    with pytest.raises(RegistryError, match=r"unknown estimator type 'nope'; available estimators: .*oracle"):
        registry.get("estimator", "nope")


def test_duplicate_registration_is_refused():
    registry = Registry()
    registry.add_estimator("x", object, object)
    with pytest.raises(RegistryError, match="registered by both"):
        registry.add_estimator("x", object, object)


def test_a_broken_plugin_is_reported_and_the_rest_load():
    from vgmvs.hookspecs import hookimpl

    class Broken:
        @hookimpl
        def vgmvs_register(self, registry):
            raise RuntimeError("boom")

    pm, report = plugin_manager(extra_plugins=[("broken", Broken())])
    registry = build_registry(pm, report)
    assert ("broken", "RuntimeError in vgmvs_register: boom") in registry.report.failed
    assert "oracle" in registry.names("estimator")


@pytest.fixture(scope="module")
def installed_example(tmp_path_factory):
    """Build and install the example plugin from tests/ into a private folder (real entry-point metadata)."""
    import shutil

    source = tmp_path_factory.mktemp("src") / "plugin"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    target = tmp_path_factory.mktemp("site")  # a copy, so the build leaves nothing in the source tree
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(source)], check=True, capture_output=True)
    return target


def _vgmvs(args, target, autoload=True, cwd=None):
    env = {**os.environ, "PYTHONPATH": str(target)}
    env.pop("VGMVS_DISABLE_PLUGIN_AUTOLOAD", None)
    if not autoload:
        env["VGMVS_DISABLE_PLUGIN_AUTOLOAD"] = "1"
    return subprocess.run([sys.executable, "-m", "vgmvs.cli", *args], env=env, capture_output=True, text=True,
                          cwd=cwd)


def test_third_party_plugin_is_discovered_through_entry_points(installed_example):
    out = _vgmvs(["plugins", "--json"], installed_example)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    names = {e["name"]: e for e in doc["components"]["estimator"]}
    assert names["translation_oracle"]["distribution"] == "vgmvs-example-plugin"
    assert names["oracle"]["distribution"] == "vgmvs"
    assert "pbvs" in {e["name"] for e in doc["components"]["controller"]}
    assert "kinematic" in {e["name"] for e in doc["components"]["robot"]}


def test_autoload_can_be_disabled_for_third_party_plugins(installed_example):
    out = _vgmvs(["plugins", "--json"], installed_example, autoload=False)
    doc = json.loads(out.stdout)
    names = {e["name"] for e in doc["components"]["estimator"]}
    assert "translation_oracle" not in names and "oracle" in names


def test_third_party_estimator_runs_a_trial(installed_example, tmp_path):
    """The example plugin drives a real run: translation-only, so it converges without rotation error."""
    cfg = tmp_path / "run.yaml"
    cfg.write_text("scene: {type: kinematic_scene}\nrobot: {type: kinematic}\n"
                   "estimator: {type: translation_oracle}\ntrial: {perturbation: none}\n"
                   "record: {plot: false}\n")
    out = _vgmvs(["run", str(cfg), "--out", str(tmp_path / "out"), "--set", "estimator.gain=0.5"], installed_example)
    assert out.returncode == 0, out.stderr
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["converged"] and result["e_t_mm"] < 0.3
    assert result["config"]["estimator"]["gain"] == 0.5
