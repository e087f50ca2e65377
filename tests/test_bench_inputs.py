"""`vgmvs bench` inputs: a bundled bench config by name from any folder, its models/... and artifacts/... paths
resolved like `vgmvs run`'s, and an incomplete .safetensors file refused in one line before any trial runs."""

from pathlib import Path

import yaml

from vgmvs import resources
from vgmvs.bench import load_bench_config, plan_trials
from vgmvs.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_bench_by_name_from_another_folder(tmp_path, monkeypatch, capsys):
    """`vgmvs bench bench/kinematic` outside the checkout finds the bundled config and runs it."""
    monkeypatch.chdir(tmp_path)
    assert main(["bench", "bench/kinematic", "--dry-run"]) == 0
    assert "OK, 60 trials in 6 cells" in capsys.readouterr().out
    assert main(["bench", "bench/kinematic", "--trials", "1", "--methods", "oracle", "--out", "b",
                 "--no-progress"]) == 0
    assert (tmp_path / "b" / "results.json").is_file()
    assert main(["bench", "bench/kinematik", "--dry-run"]) == 2
    assert "did you mean bench/kinematic" in capsys.readouterr().err


def test_bench_model_and_artifact_paths_resolve_to_the_bundled_files(tmp_path, monkeypatch, registry):
    """From a folder without models/ and artifacts/, the trials' checkpoint and {task} artifact paths are the
    bundled files (absolute); from the checkout root they stay as written (a running bench's fingerprint)."""
    monkeypatch.chdir(tmp_path)
    plan = plan_trials(load_bench_config("bench/table1"), registry, trials=1, tasks=["ram_insertion"],
                       settings=["small"], methods=["vgmvs_sim3"])
    run = plan[0].run
    want = resources.folder("models") / "vggt_omega_small_scenes" / "model.safetensors"
    assert run["estimator"]["checkpoint"] == str(want)
    assert Path(run["adapter"]["path"]) == resources.folder("artifacts") / "ram_insertion" / "standin" / "sim3.json"
    assert Path(run["adapter"]["path"]).is_file()
    monkeypatch.chdir(ROOT)
    plan = plan_trials(load_bench_config("configs/bench/table1.yaml"), registry, trials=1, tasks=["ram_insertion"],
                       settings=["small"], methods=["vgmvs_sim3"])
    assert plan[0].run["estimator"]["checkpoint"] == "models/vggt_omega_small_scenes/model.safetensors"
    assert plan[0].run["adapter"]["path"] == "artifacts/ram_insertion/standin/sim3.json"


def test_bench_refuses_a_broken_checkpoint_in_one_line(tmp_path, monkeypatch, capsys):
    """A truncated or non-safetensors checkpoint: exit 2, one `error:` line per cell naming the field, no trial."""
    monkeypatch.chdir(tmp_path)
    good = (resources.folder("models") / "vggt_omega_small_sim" / "model.safetensors").read_bytes()
    (tmp_path / "cut.safetensors").write_bytes(good[: len(good) // 2])
    (tmp_path / "text.safetensors").write_text("not a checkpoint at all\n")
    doc = yaml.safe_load((ROOT / "configs" / "bench" / "kinematic.yaml").read_text())
    doc["methods"] = {
        "cut": {"label": "Cut", "estimator": {"type": "vggt_omega", "checkpoint": "cut.safetensors"}},
        "text": {"label": "Text", "estimator": {"type": "vggt_omega", "checkpoint": "text.safetensors"}},
    }
    doc["tasks"]["kinematic"]["methods"] = ["cut", "text"]
    cfg = tmp_path / "bench.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    for extra in (["--dry-run"], ["--out", "b", "--no-progress", "--trials", "1"]):
        assert main(["bench", str(cfg), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 2, err
        assert all(line.startswith("error: ") and "estimator.checkpoint" in line for line in err), err
        assert "truncated safetensors file" in err[0] and "not a safetensors file" in err[1]
    assert not (tmp_path / "b" / "results.json").exists()
