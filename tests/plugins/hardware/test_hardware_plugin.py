"""The hardware plugin's registration, its extras, and the fakes' faithfulness to the installed SDKs."""

from __future__ import annotations

import inspect
import json
import re

import pytest

from vgmvs.cli import main


def test_plugins_lists_the_hardware_components_with_their_extras(capsys):
    assert main(["plugins", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    found = {e["name"]: e["extra"] for kind in ("robot", "camera") for e in doc["components"][kind]}
    assert found["franka"]["name"] == "franka" and found["ur"]["name"] == "ur"
    assert found["realsense"]["pip"] == 'pip install "vgmvs[realsense]"'
    assert found["kinematic"] is None  # no extra needed
    assert main(["plugins"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"cameras:\n  realsense .*\[vgmvs\[realsense\] (installed|not installed: pip install)", text)


@pytest.mark.parametrize("section, missing, extra", [
    ({"type": "franka", "host": "127.0.0.1", "mount": {}}, {"franky"}, "franka"),
    ({"type": "ur", "host": "127.0.0.1", "mount": {}}, {"rtde_control"}, "ur"),
    ({"type": "franka", "host": "127.0.0.1", "mount": {}, "camera": {"type": "realsense"}}, {"pyrealsense2"},
     "realsense"),
])
def test_without_the_extra_choosing_it_is_one_line_naming_the_pip_install(tmp_path, monkeypatch, capsys, section,
                                                                          missing, extra):
    import yaml

    from vgmvs import extras

    findable = extras._findable
    monkeypatch.setattr(extras, "_findable", lambda m: m not in missing and findable(m))  # as if not installed
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"scene": {"type": "kinematic_scene"}, "estimator": {"type": "oracle"},
                                    "robot": section}))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert f'install it with: pip install "vgmvs[{extra}]"' in err[0] and str(path) in err[0]


SIGNATURES = [("franky", "Robot", "__init__", "FakeFrankyRobot"), ("franky", "Robot", "move", "FakeFrankyRobot"),
              ("franky", "Robot", "join_motion", "FakeFrankyRobot"),
              ("franky", "Robot", "poll_motion", "FakeFrankyRobot"),
              ("franky", "Robot", "recover_from_errors", "FakeFrankyRobot"),
              ("franky", "Robot", "stop", "FakeFrankyRobot"),
              ("franky", "DoubleDynamicsLimit", "set", "FakeLimit")]
for method in ("__init__", "servoL", "servoStop", "moveL", "initPeriod", "waitPeriod", "isConnected", "reconnect",
               "isProgramRunning", "reuploadScript", "stopScript", "disconnect"):
    SIGNATURES.append(("rtde_control", "RTDEControlInterface", method, "FakeRTDEControl"))
for method in ("__init__", "getActualTCPPose", "isProtectiveStopped", "isEmergencyStopped", "isConnected",
               "reconnect", "disconnect"):
    SIGNATURES.append(("rtde_receive", "RTDEReceiveInterface", method, "FakeRTDEReceive"))
for method in ("__init__", "connect", "closeSafetyPopup", "unlockProtectiveStop", "disconnect"):
    SIGNATURES.append(("dashboard_client", "DashboardClient", method, "FakeDashboardClient"))


def _sdk_params(doc: str, method: str) -> list[list[str]]:
    """Parameter names of each overload in a pybind11 docstring (``name(self: T, a: int = 1) -> R``)."""
    out = []
    for line in doc.splitlines():
        m = re.match(rf"^(?:\d+\. )?{re.escape(method)}\((.*)\)( ->.*)?$", line.strip())
        if m:
            names = [p.split(":")[0].strip() for p in re.split(r",\s*(?![^\[]*\])", m.group(1)) if p.strip()]
            out.append([n for n in names if n != "self"])
    return out


@pytest.mark.parametrize("module, cls, method, fake", SIGNATURES, ids=lambda v: v if isinstance(v, str) else "")
def test_fakes_have_the_installed_sdks_signatures(module, cls, method, fake):
    """Each faked method takes the same parameters, by name and order, as one overload of the real one."""
    import fakes

    sdk = pytest.importorskip(module)
    real = getattr(getattr(sdk, cls), method)
    if cls == "Robot" and method == "__init__":
        real = sdk._franky._RobotInternal.__init__
    overloads = _sdk_params(real.__doc__ or "", method)
    assert overloads, f"no signature in {module}.{cls}.{method}.__doc__"
    ours = [p for p in inspect.signature(getattr(getattr(fakes, fake), method)).parameters if p != "self"]
    assert ours in overloads, f"{fake}.{method}{ours} vs {module}.{cls}.{method} {overloads}"


@pytest.mark.parametrize("vendor", ["franka", "ur"])
def test_the_example_configs_validate(vendor, registry, capsys):
    """configs/real/: the run config validates as `vgmvs validate` does; the teach config as `vgmvs teach` reads it."""
    from pathlib import Path

    import yaml

    from vgmvs.commands.teach import _parse
    from vgmvs.config import resolve_component

    real = Path(__file__).resolve().parents[3] / "configs" / "real"
    assert main(["validate", str(real / f"{vendor}.yaml")]) == 0
    assert f"robot      {vendor}" in capsys.readouterr().out
    data = yaml.safe_load((real / f"{vendor}_teach.yaml").read_text())
    cfg, safety, has_scene = _parse(data, "teach.yaml")  # what `vgmvs teach` reads
    assert safety.workspace_min is not None  # a box of the cell, not the default around the target
    assert not has_scene  # the real world: nothing to build
    robot = resolve_component("robot", cfg.robot, registry, "teach.yaml")
    assert robot.config.camera.type == "realsense" and robot.config.host == "127.0.0.1"
    run = yaml.safe_load((real / f"{vendor}.yaml").read_text())
    assert run["robot"]["mount"] == data["robot"]["mount"]  # the run servoes with the mount the dataset has
