"""Bad input through the real `vgmvs` command: exit code 2, one `error:` line naming the file or field, no
traceback. Each case is something a user causes with a typo or a wrong file; a traceback here is a bug."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
ORACLE = ROOT / "configs" / "ram_insertion_oracle.yaml"
KINEMATIC = ROOT / "configs" / "kinematic_oracle.yaml"
MODEL = ROOT / "models" / "vggt_omega_small_sim" / "model.safetensors"


def _write(path: Path, text: str) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def _with(base: Path, tmp: Path, name: str, edit) -> str:
    """A copy of config ``base`` with ``edit(data)`` applied, written to tmp/name."""
    data = yaml.safe_load(base.read_text())
    edit(data)
    return _write(tmp / name, yaml.safe_dump(data))


def _vggt_config(tmp: Path, name: str, checkpoint: str) -> str:
    return _with(ROOT / "configs" / "ram_insertion.yaml", tmp, name,
                 lambda d: (d["estimator"].update(checkpoint=checkpoint), d.pop("adapter")))


def _cases(tmp: Path) -> dict[str, tuple[list[str], str]]:
    """name -> (argv after `vgmvs`, a string the error line must contain: the file or the field)."""
    half = tmp / "half.safetensors"
    data = MODEL.read_bytes()
    half.write_bytes(data[: len(data) // 2])
    not_st = tmp / "notes.safetensors"
    not_st.write_text("these are my notes, not tensors\n")
    (tmp / "empty_dataset").mkdir()
    bad_scene = yaml.safe_load((ROOT / "scenes" / "ram_insertion.yaml").read_text())
    bad_scene["bodies"][-1]["parent"] = "no_such_body"
    scene_yaml = _write(tmp / "bad_scene.yaml", yaml.safe_dump(bad_scene))
    return {
        "missing config file": (["validate", str(tmp / "missing.yaml")], "missing.yaml"),
        "YAML syntax": (["validate", _write(tmp / "syntax.yaml", "scene: {type: kinematic_scene\nrobot: [\n")],
                        "syntax.yaml"),
        "list at top level": (["validate", _write(tmp / "list.yaml", "- scene\n- robot\n")], "list.yaml"),
        "unknown section": (["validate", _with(KINEMATIC, tmp, "section.yaml", lambda d: d.update(servo={}))],
                            "servo"),
        "unknown field": (["validate", _with(KINEMATIC, tmp, "field.yaml", lambda d: d.update(loop={"tau_t": 1}))],
                          "loop.tau_t"),
        "wrong type": (["validate", _with(KINEMATIC, tmp, "type.yaml", lambda d: d.update(loop={"rate_hz": "fast"}))],
                       "loop.rate_hz"),
        "negative rate": (["validate", str(KINEMATIC), "--set", "loop.rate_hz=-30"], "loop.rate_hz"),
        "bad enum": (["validate", str(KINEMATIC), "--set", "trial.perturbation=huge"], "trial.perturbation"),
        "unknown component type": (["validate", str(KINEMATIC), "--set", "estimator.type=orcale"], "estimator.type"),
        "unknown --set field": (["validate", str(KINEMATIC), "--set", "loop.tau_t_cm=0.1"], "loop.tau_t_cm"),
        "--set without =": (["validate", str(KINEMATIC), "--set", "loop.rate_hz"], "loop.rate_hz"),
        "unknown bundled config name": (["run", "ram_insertoin_oracle", "--out", str(tmp / "r")],
                                        "ram_insertoin_oracle"),
        "unknown bundled scene": (["validate", str(ORACLE), "--set", "scene.name=ram_insertoin"], "scene.name"),
        "scene YAML: body with a missing parent": (
            ["run", str(ORACLE), "--set", "scene.name=null", "--set", f"scene.path={scene_yaml}",
             "--out", str(tmp / "r")], "no_such_body"),
        "missing checkpoint": (["run", _vggt_config(tmp, "ckpt.yaml", str(tmp / "nope.safetensors")),
                                "--out", str(tmp / "r")], "nope.safetensors"),
        "checkpoint not a safetensors file": (["validate", _vggt_config(tmp, "notst.yaml", str(not_st))],
                                              "estimator.checkpoint"),
        "checkpoint cut in half": (["validate", _vggt_config(tmp, "half.yaml", str(half))], "estimator.checkpoint"),
        "missing adapter artifact": (["run", str(ROOT / "configs" / "ram_insertion.yaml"), "--set",
                                      f"adapter.path={tmp / 'gone.safetensors'}", "--out", str(tmp / "r")],
                                     "gone.safetensors"),
        "adapter artifact of the wrong kind": (["run", str(ROOT / "configs" / "ram_insertion.yaml"), "--set",
                                                f"adapter.path={MODEL}", "--out", str(tmp / "r")],
                                               "model.safetensors"),
        "bench: unknown method in --methods": (["bench", str(ROOT / "configs" / "bench" / "kinematic.yaml"),
                                                "--methods", "orcale", "--dry-run"], "orcale"),
        "adapt: a folder that is not a dataset": (
            ["adapt", str(ROOT / "configs" / "adapt" / "sim3_kinematic_oracle.yaml"), "--dataset",
             str(tmp / "empty_dataset"), "--out", str(tmp / "sim3.json")], "empty_dataset"),
        "collect: unknown --set field": (["collect", str(ROOT / "configs" / "collect" / "kinematic.yaml"), "--set",
                                          "capture.max_frame=3", "--out", str(tmp / "ds")], "capture.max_frame"),
        "configs copy: unknown name": (["configs", "copy", "tabel1", str(tmp)], "tabel1"),
    }


def _case_names() -> list[str]:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return list(_cases(Path(d)))


@pytest.mark.parametrize("case", _case_names())
def test_bad_input_is_one_error_line_and_exit_2(tmp_path, case):
    argv, must_name = _cases(tmp_path)[case]
    env = {**os.environ, "VGMVS_DISABLE_PLUGIN_AUTOLOAD": "1"}
    proc = subprocess.run([sys.executable, "-m", "vgmvs.cli", *argv], capture_output=True, text=True, cwd=tmp_path,
                          env=env, timeout=120)
    err_lines = [line for line in proc.stderr.splitlines() if line.strip() and "pybullet build time" not in line]
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(err_lines) == 1, err_lines
    assert err_lines[0].startswith("error: ") and must_name in err_lines[0], err_lines[0]


def test_there_are_at_least_17_kinds_of_bad_input():
    assert len(_case_names()) >= 17
