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
    assert n_views(cfg) == (6 + 1 + 2 + 1) * 500
    e = recipe.estimate
    others = 5000 / e.render_views_per_s / 60 + e.anchor_min + e.spiral_min + e.fit_min
    assert cfg.train.time_budget_min == pytest.approx(60 - others, abs=1e-3)

    cell = StandInConfig.model_validate(pretrain_config(recipe, task="peg", run_config="/x/run.yaml", budget_min=60,
                                                        cell=True, init="/m.safetensors"))
    assert cell.train.p_rotation == 0.0 and cell.data.views_per_shard == recipe.cell.pretrain["data"]["views_per_shard"]
    assert cell.data.p_approach == cfg.data.p_approach and cell.extra_data["orbit"].p_orbit == 0.7  # merged, kept
    others = n_views(cell) * recipe.cell.estimate.s_per_view / 60 + e.anchor_min + recipe.cell.estimate.spiral_min \
        + e.fit_min
    assert cell.train.time_budget_min == pytest.approx(60 - others, abs=1e-3)


def test_the_recipe_refuses_what_the_command_sets_and_rotations_on_a_cell():
    from vgmvs_pretrain.learn_recipe import pretrain_config

    with pytest.raises(ConfigError, match="pretrain.train.time_budget_min: vgmvs learn sets it"):
        _recipe(["pretrain.train.time_budget_min=5"])
    with pytest.raises(ConfigError, match="a real cell has no wide render"):
        pretrain_config(_recipe(["cell.pretrain.train.p_rotation=0.25"]), task="t", run_config="r.yaml",
                        budget_min=60, cell=True)
    with pytest.raises(ConfigError, match=r"--budget-min 8: not above the other steps' estimate \(8\.8 min"):
        pretrain_config(_recipe(), task="t", run_config="r.yaml", budget_min=8, cell=False)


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


TINY_RECIPE = Path(__file__).resolve().parents[2] / "data" / "learn" / "tiny_recipe.yaml"  # 10 views, seconds


@pytest.mark.slow
def test_learn_makes_a_servoable_model_folder_and_resumes_without_redoing_a_step(tmp_path, capsys):
    """The tiny peg board (48x64 camera, 10 views, ~3 s of training): model, anchor, Sim(3), run.yaml and card;
    the same command with --resume finds every step done and changes no output."""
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
    for name in ("model.safetensors", "anchors/peg_board.json", "anchors/peg_board.png", "sim3.json", "run.yaml",
                 "MODEL_CARD.md", "eval_log.jsonl"):
        assert (out / name).is_file(), name
    run = load_run_config(out / "run.yaml")
    assert run.estimator.options()["checkpoint"] == "model.safetensors" and run.estimator.options()["anchored"]
    assert run.estimator.options()["anchor"] == "peg_board" and run.adapter.options()["path"] == "sim3.json"
    assert json.loads((out / "anchors/peg_board.json").read_text())["input_hw"] == [48, 64]
    card = (out / "MODEL_CARD.md").read_text()
    assert "Specific to this scene and target" in card and "| train |" in card and "| 0 |" in card
    steps = json.loads((out / "learn.json").read_text())["steps"]
    assert set(steps) == {"anchor", "views", "spiral", "train", "fit"}

    stamps = {p: p.stat().st_mtime_ns for p in (out / "model.safetensors", out / "sim3.json", out / "spiral/meta.json")}
    assert main(argv) == 2 and "add --resume" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 0
    assert capsys.readouterr().out.count("already there, skipped") == 5
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert json.loads((out / "learn.json").read_text())["steps"] == steps  # nothing ran, nothing timed
