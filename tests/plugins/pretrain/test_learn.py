"""``vgmvs learn``: the recipe's translation into a scene-train config, the resumable steps, the one-line errors, and
the whole command on a tiny peg board (vgmvs_pretrain/learn.py, learn_recipe.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vgmvs.config import ConfigError
from vgmvs.resources import folder

pytest.importorskip("torch")

RECIPE = folder("configs") / "learn" / "target.yaml"
TINY_RECIPE = Path(__file__).resolve().parents[2] / "data" / "learn" / "tiny_recipe.yaml"  # 10 views, seconds


def _recipe(overrides=()):
    from vgmvs_pretrain.learn_recipe import load_recipe

    return load_recipe(RECIPE, list(overrides))


def test_the_recipe_becomes_a_scene_train_config_with_the_task_the_input_size_and_the_budget_left():
    """data.tasks, data.model_hw and train.time_budget_min are filled in; the rest is the recipe's, the cell's
    values over it on a cell; the budget left is --budget-min less the recipe's estimate of the other steps."""
    from vgmvs_pretrain.config import StandInConfig
    from vgmvs_pretrain.learn_recipe import n_views, pretrain_config

    recipe = _recipe()
    cfg = StandInConfig.model_validate(pretrain_config(recipe, task="peg", run_config="/x/run.yaml", budget_min=60,
                                                       cell=False, init="/m.safetensors", model_hw=(48, 64)))
    assert cfg.data.tasks == {"peg": "/x/run.yaml"} and tuple(cfg.data.model_hw) == (48, 64)
    assert tuple(cfg.extra_data["orbit"].model_hw) == (48, 64)  # every view set at the one input size
    assert cfg.train.init == "/m.safetensors" and cfg.train.lr == pytest.approx(2e-4)
    assert cfg.train.p_rotation == 0.25 and cfg.train.anneal_fraction == 0.6
    assert tuple(cfg.train.eps_point_mm) == (2.0, 0.3) and tuple(cfg.train.eps_rot_deg) == (1.0, 0.3)
    assert n_views(cfg) == (6 + 1 + 2 + 4) * 500
    e = recipe.estimate
    onloop = sum(r.shards * r.starts_per_shard for r in recipe.rounds) * e.s_per_start / 60
    fits = sum(e.adapter_min.values())
    others = n_views(cfg) / e.render_views_per_s / 60 + onloop + e.anchor_min + e.spiral_min + fits
    first_share = 1 - sum(r.budget_share for r in recipe.rounds)
    assert cfg.train.time_budget_min == pytest.approx((60 - others) * first_share, abs=1e-3)

    cell = StandInConfig.model_validate(pretrain_config(recipe, task="peg", run_config="/x/run.yaml", budget_min=60,
                                                        cell=True, init="/m.safetensors"))
    assert cell.train.p_rotation == 0.0 and cell.data.views_per_shard == recipe.cell.pretrain["data"]["views_per_shard"]
    assert cell.data.p_approach == cfg.data.p_approach and cell.extra_data["orbit"].p_orbit == 0.7  # merged, kept
    others = n_views(cell) * recipe.cell.estimate.s_per_view / 60 + e.anchor_min + recipe.cell.estimate.spiral_min \
        + fits  # no on-loop views on a cell: its first stage takes the whole training budget
    assert cell.train.time_budget_min == pytest.approx(60 - others, abs=1e-3)


def test_the_recipe_refuses_what_the_command_sets_and_rotations_on_a_cell():
    from vgmvs_pretrain.learn_recipe import pretrain_config

    with pytest.raises(ConfigError, match="pretrain.train.time_budget_min: vgmvs learn sets it"):
        _recipe(["pretrain.train.time_budget_min=5"])
    with pytest.raises(ConfigError, match="a real cell has no wide render"):
        pretrain_config(_recipe(["cell.pretrain.train.p_rotation=0.25"]), task="t", run_config="r.yaml",
                        budget_min=60, cell=True)
    # the message names every part of the estimate (their values are the shipped recipe's, measured)
    with pytest.raises(ConfigError, match=r"--budget-min 8: not above the other steps' estimate \([\d.]+ min: "
                                          r"views [\d.]+, on-loop views [\d.]+, .*sim3 [\d.]+, finetune [\d.]+"):
        pretrain_config(_recipe(), task="t", run_config="r.yaml", budget_min=8, cell=False)


ROUNDS = ('rounds=[{name: a, shards: 2, starts_per_shard: 5, seed: 1, kind_probs: [0.2, 0.4, 0.4], view_weight: 0.3, '
          'budget_share: 0.4, train: {lr: 1.5e-4, seed: 7}}, {name: b, shards: 1, starts_per_shard: 10, seed: 2, '
          'kind_probs: [0, 0.5, 0.5], view_weight: 0.2, budget_share: 0.25, train: {eps_point_mm: [1, 0.3]}}]')


def test_the_rounds_split_the_training_budget_by_their_shares_and_their_starts_count_in_the_estimate():
    """Training minutes = budget less the other steps (the on-loop starts at s_per_start among them); round k
    gets its budget_share of them, the first stage the rest; on a cell there are no rounds."""
    from vgmvs_pretrain.config import StandInConfig
    from vgmvs_pretrain.learn_recipe import other_steps_min, stage_configs

    recipe = _recipe([ROUNDS])
    cfgs = stage_configs(recipe, task="peg", run_config="/x/run.yaml", budget_min=60, cell=False,
                         init="/m.safetensors", round_inits=["/w1.safetensors", "/w2.safetensors"])
    others = other_steps_min(recipe, StandInConfig.model_validate(cfgs[0]), cell=False)
    assert others["on-loop views"] == pytest.approx((2 * 5 + 10) * recipe.estimate.s_per_start / 60)
    train_min = 60 - sum(others.values())
    minutes = [c["train"]["time_budget_min"] for c in cfgs]
    assert minutes == pytest.approx([train_min * 0.35, train_min * 0.4, train_min * 0.25], abs=1e-3)

    cell = stage_configs(recipe, task="peg", run_config="/x/run.yaml", budget_min=60, cell=True,
                         init="/m.safetensors", round_inits=[])
    cell_others = other_steps_min(recipe, StandInConfig.model_validate(cell[0]), cell=True)
    assert len(cell) == 1 and cell_others["on-loop views"] == 0
    assert cell[0]["train"]["time_budget_min"] == pytest.approx(60 - sum(cell_others.values()), abs=1e-3)
    with pytest.raises(ConfigError, match="budget_share values sum to 1 or more"):
        _recipe([ROUNDS.replace("budget_share: 0.25", "budget_share: 0.6")])


def test_round_k_trains_from_the_previous_weights_on_every_earlier_on_loop_set_with_its_weight():
    """Round k's scene-train config: the first stage's view sets plus the on-loop sets of rounds 1..k, each with
    its view_weight; the round's train fields over the first stage's; the given start weights."""
    from vgmvs_pretrain.learn_recipe import stage_configs

    recipe = _recipe([ROUNDS])
    first, one, two = stage_configs(recipe, task="peg", run_config="/x/run.yaml", budget_min=60, cell=False,
                                    init="/m.safetensors", round_inits=["/w1.safetensors", "/w2.safetensors"])
    assert first["extra_views"] == [] and first["train"]["view_weights"] == {}
    assert one["extra_views"] == ["a"] and one["train"]["view_weights"] == {"a": 0.3}
    assert two["extra_views"] == ["a", "b"] and two["train"]["view_weights"] == {"a": 0.3, "b": 0.2}
    assert (one["train"]["init"], two["train"]["init"]) == ("/w1.safetensors", "/w2.safetensors")
    assert one["train"]["lr"] == pytest.approx(1.5e-4) and one["train"]["seed"] == 7
    assert two["train"]["lr"] == first["train"]["lr"] and two["train"]["eps_point_mm"] == [1.0, 0.3]
    assert two["train"]["batch_size"] == first["train"]["batch_size"] and two["extra_data"] == first["extra_data"]
    heavy = ROUNDS.replace("view_weight: 0.2", "view_weight: 0.8")  # 0.3 + 0.8: no share left for the views
    with pytest.raises(ConfigError, match=r"rounds\[1\].*view_weights: the shares sum to 1 or more"):
        stage_configs(_recipe([heavy]), task="peg", run_config="/x/run.yaml", budget_min=60, cell=False,
                      init="/m.safetensors", round_inits=["/w1.safetensors", "/w2.safetensors"])
    with pytest.raises(ConfigError, match=r"rounds\.0\.train: .*init: vgmvs learn sets it"):
        _recipe([ROUNDS.replace("train: {lr: 1.5e-4", "train: {init: x.safetensors, lr: 1.5e-4")])
    with pytest.raises(ConfigError, match="orbit is already a view set of pretrain"):
        _recipe([ROUNDS.replace("name: a,", "name: orbit,")])


def test_the_adapters_are_the_recipes_and_run_adapter_must_be_one_of_them():
    recipe = _recipe()
    assert list(recipe.adapters) == ["sim3", "finetune"] and recipe.run_adapter == "finetune"
    assert (recipe.adapters["sim3"].file, recipe.adapters["finetune"].file) == ("sim3.json", "finetune.safetensors")
    with pytest.raises(ConfigError, match="run_adapter: 'nope' is not one of adapters"):
        _recipe(["run_adapter=nope"])
    with pytest.raises(ConfigError, match="estimate.adapter_min: no minutes for adapter"):
        _recipe(["estimate.adapter_min={sim3: 1.4}"])


def _weights(path: Path) -> Path:
    """A complete safetensors file (what the done checks read; no model needed)."""
    import numpy as np
    from safetensors.numpy import save_file

    path.parent.mkdir(parents=True, exist_ok=True)
    save_file({"w": np.arange(4, dtype=np.float32) + len(str(path))}, str(path))
    return path


def _stage_outputs(folder: Path) -> None:
    _weights(folder / "model.safetensors")
    (folder / "summary.json").write_text("{}")


def _onloop_shards(folder: Path, shards: int) -> None:
    from vgmvs_pretrain.scene_data import shard_file

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "reference.npz").write_bytes(b"")
    for k in range(shards):
        shard_file(folder, k).write_bytes(b"")


def test_resume_skips_the_finished_round_and_the_next_one_is_driven_and_started_by_its_weights(
        tmp_path, monkeypatch, capsys):
    """A folder whose first stage and round 1 are done (as an interrupted run leaves it): the command skips
    them, makes round 2's on-loop views with round 1's weights, trains round 2 from them on both on-loop sets,
    copies round 2's weights as the model, fits every adapter of the recipe, and writes run.yaml with
    run_adapter's and run_<other>.yaml (scene-dagger, scene-train and vgmvs adapt replaced by recorders here;
    the whole command runs in the slow test below)."""
    import argparse

    import yaml
    from vgmvs_pretrain import dagger, scene_train
    from vgmvs_pretrain.learn import LearnArgs, learn

    from vgmvs.commands import adapt
    from vgmvs.config import load_run_config

    two = ('recipe.rounds=[{name: loop_a, shards: 1, starts_per_shard: 1, seed: 5, kind_probs: [1, 0, 0], '
           'view_weight: 0.3, budget_share: 0.3, train: {seed: 3}}, {name: loop_b, shards: 2, starts_per_shard: 1, '
           'seed: 6, kind_probs: [1, 0, 0], view_weight: 0.2, budget_share: 0.3, train: {lr: 1.0e-4}}]')
    out = tmp_path / "peg"
    args = LearnArgs(config="peg_board_oracle", out=str(out), budget_min=1.0, recipe=str(TINY_RECIPE),
                     init=str(_weights(tmp_path / "init.safetensors")), overrides=[two], progress=False)
    # what the finished steps left: the anchor, the views, the spiral, the first stage, round 1
    (out / "anchors").mkdir(parents=True)
    (out / "anchors" / "peg_board.json").write_text(json.dumps({"input_hw": [48, 64]}))
    for view_set, n in (("train", 1), ("val", 1), ("orbit", 1), ("loop_a", 1)):
        _onloop_shards(out / "data" / view_set / "peg_board", n)
    (out / "spiral").mkdir()
    (out / "spiral" / "meta.json").write_text(json.dumps({"status": "complete"}))
    _stage_outputs(out / "work" / "train")
    _stage_outputs(out / "work" / "round_1")

    driven, trained, fitted = [], [], []

    def fake_collect(run_config, weights, task_dir, shards, **kw):
        driven.append((weights, task_dir, shards, kw["seed"]))
        _onloop_shards(task_dir, shards)
        return {"starts": shards, "views": 3, "seconds": 0.0, "ended": {"stopped": shards}}

    def fake_train(cfg, data_dir, out_dir, progress=True):
        trained.append((cfg, data_dir, out_dir))
        _stage_outputs(out_dir)

    def fake_adapt(ns: argparse.Namespace) -> int:
        fitted.append(ns)
        if ns.out.endswith(".json"):
            Path(ns.out).write_text(json.dumps({"format": "x"}))
        else:
            _weights(Path(ns.out))
        return 0

    monkeypatch.setattr(dagger, "collect", fake_collect)
    monkeypatch.setattr(scene_train, "train", fake_train)
    monkeypatch.setattr(adapt, "cmd_adapt", fake_adapt)
    assert learn(args) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    heads = {line.split("] ")[1].split(": ")[0]: line for line in printed.splitlines() if line.startswith("[")}
    assert list(heads) == ["anchor", "views", "spiral", "train", "round_1.views", "round_1.train", "round_2.views",
                           "round_2.train", "model", "fit.sim3", "fit.finetune"]
    assert [n for n, line in heads.items() if line.endswith("already there, skipped")] == list(heads)[:6]
    assert driven == [(str((out / "work/round_1/model.safetensors").resolve()), out / "data/loop_b/peg_board", 2, 6)]
    [(cfg, data_dir, out_dir)] = trained
    assert data_dir == out / "data" and out_dir == out / "work" / "round_2"
    assert cfg.extra_views == ["loop_a", "loop_b"] and cfg.train.view_weights == {"loop_a": 0.3, "loop_b": 0.2}
    assert cfg.train.init == str((out / "work/round_1/model.safetensors").resolve()) and cfg.train.lr == 1e-4
    assert yaml.safe_load((out / "work/round_2/pretrain.yaml").read_text())["extra_views"] == ["loop_a", "loop_b"]
    assert (out / "model.safetensors").read_bytes() == (out / "work/round_2/model.safetensors").read_bytes()
    assert [Path(ns.out).name for ns in fitted] == ["sim3.json", "finetune.safetensors"]
    assert [ns.config for ns in fitted] == ["adapt/sim3_vggt_omega_small", "adapt/finetune_vggt_omega_small_standin"]
    est = json.loads(fitted[1].overrides[0].removeprefix("estimator="))
    assert est["checkpoint"] == str((out / "model.safetensors").resolve()) and est["anchor"] == "peg_board"
    assert "adapter.train.epochs=1" in fitted[1].overrides  # the recipe's overrides of the adapt config
    run, sim3 = load_run_config(out / "run.yaml"), load_run_config(out / "run_sim3.yaml")
    assert (run.adapter.type, run.adapter.options()["path"]) == ("finetune", "finetune.safetensors")
    assert (sim3.adapter.type, sim3.adapter.options()["path"]) == ("sim3", "sim3.json")
    assert run.estimator.options()["checkpoint"] == "model.safetensors"
    card = (out / "MODEL_CARD.md").read_text()
    for line in ("### `train`", "### `round_1` (on-loop round `loop_a`)", "### `round_2` (on-loop round `loop_b`)",
                 "- `sim3` (sim3): `sim3.json`", "- `finetune` (finetune): `finetune.safetensors`",
                 "| round_2.train |", "| fit.finetune |"):
        assert line in card, line


def test_steps_whose_output_is_there_are_skipped_and_an_interrupted_step_runs_again(tmp_path):
    """The second run skips the step that finished, reruns the interrupted one, and the log sums both runs."""
    from vgmvs_pretrain.learn import LearnLog, Step, run_steps

    ran: list[str] = []

    def step(name, fail=None):
        def run():
            ran.append(name)
            if fail and fail.pop():
                raise KeyboardInterrupt
            (tmp_path / name).write_text("done")
        return Step(name, name, (tmp_path / name).is_file, run)

    interrupt = [True]
    steps = [step("a"), step("b", interrupt), step("c")]
    log = LearnLog(tmp_path / "learn.json", {"x": 1}, "vgmvs learn ...")
    with pytest.raises(KeyboardInterrupt):
        run_steps(steps, log, echo=lambda line: None)
    assert ran == ["a", "b"]
    again = LearnLog(tmp_path / "learn.json", {"x": 1}, "vgmvs learn ...")
    lines: list[str] = []
    run_steps(steps, again, echo=lines.append)
    assert ran == ["a", "b", "b", "c"]
    assert lines[0] == "[1/3] a: a: already there, skipped"
    doc = json.loads((tmp_path / "learn.json").read_text())
    assert {k: v["runs"] for k, v in doc["steps"].items()} == {"a": 1, "b": 2, "c": 1}
    assert all(v["wall_s"] >= 0 and v["cpu_s"] >= 0 for v in doc["steps"].values())


def _one_error(capsys, argv, code=2) -> str:
    from vgmvs.cli import main

    assert main(argv) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    out = str(tmp_path / "out")
    assert "run config nope.yaml: no such file" in _one_error(capsys, ["learn", "nope.yaml", "--out", out])
    assert "--budget-min 5: not above the other steps' estimate" in _one_error(
        capsys, ["learn", "peg_board_oracle", "--out", out, "--budget-min", "5"])
    (tmp_path / "empty_model").mkdir()
    assert "a model folder without weights" in _one_error(
        capsys, ["learn", "peg_board_oracle", "--out", out, "--init", str(tmp_path / "empty_model")])
    assert "holds no learn run" in _one_error(capsys, ["learn", "peg_board_oracle", "--out", out, "--resume"])
    assert "target.yaml: pretrain.data.nope: unknown field" in _one_error(
        capsys, ["learn", "peg_board_oracle", "--out", out, "--set", "recipe.pretrain.data.nope=1"])
    assert "taught/target/taught.yaml: taught target not found" in _one_error(  # a cell's target, read first
        capsys, ["learn", "real/franka", "--out", out])
    assert not Path(out).exists()  # nothing was made



@pytest.mark.slow
def test_learn_makes_a_servoable_model_folder_and_resumes_without_redoing_a_step(tmp_path, capsys):
    """The tiny peg board (48x64 camera, 10 views, one on-loop round of 1 start, ~3 s of training): model,
    anchor, both adapters, run.yaml (the fine-tune) and run_sim3.yaml, card; the same command with --resume finds
    every step done and changes no output."""
    pytest.importorskip("pybullet")
    from vgmvs_pretrain.checkpoint import write_weights
    from vgmvs_vggt import build_model, init_random_weights, preset

    from vgmvs.cli import main
    from vgmvs.config import load_run_config

    init = tmp_path / "tiny.safetensors"
    write_weights(init_random_weights(build_model(preset("vggt_omega_tiny")), seed=0).state_dict(), init,
                  "vggt_omega_tiny", 0)
    recipe = TINY_RECIPE
    out = tmp_path / "peg"
    argv = ["learn", "peg_board_oracle", "--out", str(out), "--budget-min", "0.05", "--init", str(init),
            "--recipe", str(recipe), "--no-progress", "--set", "robot.camera.height=48",
            "--set", "robot.camera.width=64"]
    assert main(argv) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert printed.splitlines()[-1] == f"servo with it: vgmvs run {out / 'run.yaml'}"
    for name in ("model.safetensors", "anchors/peg_board.json", "anchors/peg_board.png", "sim3.json",
                 "finetune.safetensors", "run.yaml", "run_sim3.yaml", "MODEL_CARD.md", "work/train/eval_log.jsonl",
                 "work/round_1/eval_log.jsonl", "work/round_1/pretrain.yaml", "data/loop_a/peg_board/shard_000000.npz"):
        assert (out / name).is_file(), name
    assert (out / "model.safetensors").read_bytes() == (out / "work/round_1/model.safetensors").read_bytes()
    run, sim3 = load_run_config(out / "run.yaml"), load_run_config(out / "run_sim3.yaml")
    assert run.estimator.options()["checkpoint"] == "model.safetensors" and run.estimator.options()["anchored"]
    assert run.estimator.options()["anchor"] == "peg_board"
    assert (run.adapter.type, run.adapter.options()["path"]) == ("finetune", "finetune.safetensors")
    assert (sim3.adapter.type, sim3.adapter.options()["path"]) == ("sim3", "sim3.json")
    assert json.loads((out / "anchors/peg_board.json").read_text())["input_hw"] == [48, 64]
    card = (out / "MODEL_CARD.md").read_text()
    assert "Specific to this scene and target" in card and "| train |" in card and "| round_1.train |" in card
    assert "### `round_1` (on-loop round `loop_a`)" in card and "| 0 |" in card
    steps = json.loads((out / "learn.json").read_text())["steps"]
    assert list(steps) == ["anchor", "views", "spiral", "train", "round_1.views", "round_1.train", "model",
                           "fit.sim3", "fit.finetune"]

    stamps = {p: p.stat().st_mtime_ns for p in (out / "model.safetensors", out / "sim3.json",
                                                out / "finetune.safetensors", out / "spiral/meta.json",
                                                out / "work/round_1/model.safetensors")}
    assert main(argv) == 2 and "add --resume" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 0
    assert capsys.readouterr().out.count("already there, skipped") == len(steps)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert json.loads((out / "learn.json").read_text())["steps"] == steps  # nothing ran, nothing timed
