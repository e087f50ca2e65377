"""scene-train's correspondences objective (vgmvs_pretrain/correspondence_train.py): labels, loss, the held-out
evaluation by PnP, a resumable run that writes the head, the refusals; and `vgmvs learn --recipe
learn/correspondences` on a tiny peg board."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from vgmvs_pretrain.config import SceneDataConfig, StandInConfig, StandInTrainConfig  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.config import ConfigError  # noqa: E402
from vgmvs.resources import folder  # noqa: E402

HW = (48, 64)  # 3 x 4 patches of 16 px
K_IN = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
FAR = 2.0
CORR_RECIPE = folder("configs") / "learn" / "correspondences.yaml"
TINY_RECIPE = Path(__file__).resolve().parents[2] / "data" / "learn" / "tiny_correspondences.yaml"


def _depth() -> np.ndarray:
    """A tilted, bumpy surface 0.15-0.3 m away (not a plane: PnP is well posed), the sky (the far plane) in the
    top-left corner, and the tool over the bottom rows."""
    v, u = np.mgrid[0:HW[0], 0:HW[1]].astype(np.float64)
    d = 0.15 + 0.1 * u / HW[1] + 0.03 * np.sin(v / 5.0) + 0.02 * np.cos(u / 7.0)
    d[:16, :16] = FAR
    return d


def _tool() -> np.ndarray:
    tool = np.zeros(HW, bool)
    tool[32:, 16:48] = True  # under the centres of the bottom row's two middle patches
    return tool


def _views(task_dir: Path, n: int, seed: int, scale: float = 0.2) -> np.ndarray:
    """A task folder with a reference and one shard of ``n`` random images at poses a few mm / degrees from it;
    returns the poses T_w_c."""
    from vgmvs_pretrain.scene_data import shard_file

    task_dir.mkdir(parents=True)
    rng = np.random.default_rng(seed)
    T_w_c0 = se3.make(np.eye(3), np.array([0.1, 0.0, 0.5]))
    np.savez(task_dir / "reference.npz", image=np.random.default_rng(99).integers(0, 255, (*HW, 3), dtype=np.uint8),
             T_w_c0=T_w_c0, scale=scale, K=K_IN, depth=_depth(), tool_mask=_tool(), far=np.float64(FAR),
             look_at=np.zeros(3))
    poses = []
    for _ in range(n):
        axis = rng.normal(size=3)
        R = se3.rotvec_to_matrix(axis / np.linalg.norm(axis) * np.radians(rng.uniform(0.5, 3.0)))
        poses.append(T_w_c0 @ se3.make(R, rng.normal(0, 0.005, 3)))
    np.savez(shard_file(task_dir, 0), images=rng.integers(0, 255, (n, *HW, 3), dtype=np.uint8), T_w_c=np.stack(poses))
    return np.stack(poses)


def _data(root: Path) -> Path:
    _views(root / "train" / "t", 12, 0)
    _views(root / "val" / "t", 4, 1)
    return root


def _config(**train) -> StandInConfig:
    fields = dict(init=None, preset="vggt_omega_tiny", objective="correspondences", p_swap=0.0, batch_size=2,
                  time_budget_min=0.01, warmup_steps=1, points=16, eval_views=3, checkpoint_minutes=0.001,
                  threads=1, p_occluder=0.0)
    data = SceneDataConfig(tasks={"t": "unused.yaml"}, shards_per_task=1, views_per_shard=12, model_hw=HW)
    return StandInConfig(data=data, val_shards_per_task=1, train=StandInTrainConfig(**{**fields, **train}))


def test_the_anchor_points_leave_out_the_sky_and_the_tool_and_project_to_the_true_pixels(tmp_path):
    """Anchor points from reference.npz: the sky patch and the tool's patches are not scene; a view's labels are
    the points projected with the metric T_c_c0 (TaskViews' normalised t times the scale): back at the patch
    centres for the anchor itself, and where an independent projection puts them for a moved view."""
    from vgmvs_pretrain.correspondence_train import batch_labels, task_anchor
    from vgmvs_pretrain.scene_train import Batch, TaskViews

    poses = _views(tmp_path / "t", 3, 0)
    anchor = task_anchor(tmp_path / "t", 16, FAR)
    valid = anchor.points.valid.reshape(3, 4)
    assert not valid[0, 0]  # the sky
    assert not valid[2, 1] and not valid[2, 2]  # the tool
    assert valid.sum() == 12 - 3
    views = TaskViews(tmp_path / "t", 1, 16)
    b = Batch(images=None, swapped=np.zeros(2, bool), R=np.stack([np.eye(3, dtype=np.float32), views.R[1]]),
              t=np.stack([np.zeros(3, np.float32), views.t[1]]), points=None, depth=None, task=np.zeros(2, int))
    uv, visible = batch_labels([views], [anchor], b)
    np.testing.assert_allclose(uv[0], anchor.points.uv, atol=1e-3)  # the anchor against itself
    np.testing.assert_array_equal(visible[0], anchor.points.valid)
    T_c_c0 = se3.inv(poses[1]) @ views.T_w_c0  # metres, straight from the poses
    X = anchor.points.X @ T_c_c0[:3, :3].T + T_c_c0[:3, 3]
    expected = np.stack([K_IN[0, 0] * X[:, 0] / X[:, 2] + K_IN[0, 2], K_IN[1, 1] * X[:, 1] / X[:, 2] + K_IN[1, 2]], 1)
    np.testing.assert_allclose(uv[1][visible[1]], expected[visible[1]], atol=1e-3)
    assert np.abs(uv[1] - uv[0])[visible[1]].max() > 1.0  # it moved


def test_the_loss_is_zero_in_the_flow_term_at_the_label_and_the_cross_entropy_names_the_labels_patch():
    from vgmvs_pretrain.correspondence_train import correspondence_loss
    from vgmvs_vggt.correspondence import patch_centres

    pos = torch.tensor(patch_centres(HW, 16), dtype=torch.float32)
    label = (pos + torch.tensor([3.0, -2.0]))[None].repeat(2, 1, 1)
    visible = torch.ones(2, 12, dtype=torch.bool)
    visible[1, :6] = False
    cell = (label[..., 1] // 16) * 4 + label[..., 0] // 16
    right = torch.nn.functional.one_hot(cell.long(), 12).float() * 50.0  # logits peaked at the label's patch
    wrong = right.roll(1, dims=-1)
    for eps in (None, 0.5):
        loss, terms = correspondence_loss(label.clone(), right, label, visible, pos, 16, (3, 4), 2.0, eps, 0.5)
        assert terms["flow"].item() == 0.0 and loss.item() < 1e-6 and terms["epe"].item() == 0.0
        off, t_off = correspondence_loss(label + 1.0, wrong, label, visible, pos, 16, (3, 4), 2.0, eps, 0.5)
        assert t_off["flow"].item() > 0.1 and t_off["ce"].item() > 10 and off.item() > loss.item()
    # relative: the same pixel error costs less in a sample that moved more (flow 3.6 px vs 36 px)
    far_label = label.clone()
    far_label[1] = pos + torch.tensor([30.0, -20.0])
    _, small = correspondence_loss(label + 1.0, right, label, torch.ones(2, 12, dtype=torch.bool), pos, 16, (3, 4),
                                   2.0, 0.5, 0.5)
    _, big = correspondence_loss(far_label + 1.0, right, far_label, torch.ones(2, 12, dtype=torch.bool), pos, 16,
                                 (3, 4), 2.0, 0.5, 0.5)
    assert big["flow"].item() < small["flow"].item()


def test_a_perfect_reader_is_evaluated_at_zero_error_in_metres(tmp_path, monkeypatch):
    """The evaluation's PnP poses from the true pixels of each view (computed from T_w_c, not from the labels the
    evaluation makes) are the true poses: errors ~0 mm / deg, EPE 0, no PnP failure."""
    from vgmvs_pretrain import correspondence_train
    from vgmvs_pretrain.scene_train import TaskViews

    poses = _views(tmp_path / "t", 4, 2)
    views = TaskViews(tmp_path / "t", 1, 16)
    anchor = correspondence_train.task_anchor(tmp_path / "t", 16, FAR)

    def perfect(model, x):
        images = np.round(x[:, 1].permute(0, 2, 3, 1).numpy() * 255).astype(np.uint8)
        out = []
        for img in images:
            hit = np.flatnonzero((views.images == img).all(axis=(1, 2, 3)))
            T = se3.inv(poses[hit[0]]) @ views.T_w_c0 if len(hit) else np.eye(4)  # the anchor itself: identity
            X = anchor.points.X @ T[:3, :3].T + T[:3, 3]
            out.append(np.stack([K_IN[0, 0] * X[:, 0] / X[:, 2] + K_IN[0, 2],
                                 K_IN[1, 1] * X[:, 1] / X[:, 2] + K_IN[1, 2]], 1))
        return torch.tensor(np.stack(out), dtype=torch.float32), None

    monkeypatch.setattr(correspondence_train, "read_correspondences", perfect)
    model = torch.nn.Linear(1, 1)  # evaluate only moves it between eval and train modes
    r = correspondence_train.evaluate(torch, model, [views], [anchor], limit=4)
    assert r["views"] == 4 and r["pnp_failed"] == 0
    assert r["epe_px_median"] < 1e-3 and r["epe_px_p90"] < 1e-3
    assert r["t_err_mm_median"] < 1e-3 and r["r_err_deg_median"] < 1e-3
    assert r["identity_t_mm"] < 1e-3 and r["identity_r_deg"] < 1e-3
    assert len(r["t_rel_by_bin"]) == 6 and len(r["r_rel_by_bin"]) == 6
    assert "by_task" not in r


def test_correspondences_train_the_head_resume_and_keep_an_interrupts_steps(tmp_path, monkeypatch, capsys):
    """A few steps write model.safetensors with the correspondence head's keys (and the camera head unchanged),
    eval rows with the EPE and the PnP errors by bin; a longer budget resumes (the logs continue once); a stage
    from that model starts with its head; Ctrl-C saves the steps since the last checkpoint."""
    from safetensors.torch import load_file
    from vgmvs_pretrain import correspondence_train
    from vgmvs_pretrain.scene_train import train

    data = _data(tmp_path / "data")
    cfg = _config()
    run = tmp_path / "run"
    first = train(cfg, data, run, progress=False)
    assert first["steps"] >= 1 and first["objective"] == "correspondences"
    weights = load_file(str(run / "model.safetensors"))
    head = sorted(k for k in weights if k.startswith("correspondence_head."))
    assert "correspondence_head.proj.weight" in head and "correspondence_head.log_temp" in head
    assert weights["correspondence_head.proj.weight"].shape == (96, 128)  # dim 96 on the tiny model's 2 x 64
    # the camera head is not trained: the weights it started from (the seeded random init) are kept
    from vgmvs_vggt import build_model, init_random_weights, preset

    start = init_random_weights(build_model(preset("vggt_omega_tiny")), seed=0).state_dict()
    cam = [k for k in start if k.startswith("camera_head.")]
    assert cam and all(torch.equal(weights[k], start[k]) for k in cam)
    assert any(not torch.equal(weights[k], start[k]) for k in start if k.startswith("aggregator."))
    rows = [json.loads(line) for line in (run / "eval_log.jsonl").read_text().splitlines()]
    assert rows[0]["step"] == 0 and rows[-1]["step"] == first["steps"]
    for key in ("epe_px_median", "epe_px_p90", "pnp_failed", "t_err_mm_median", "r_err_deg_median"):
        assert key in rows[-1], key
    assert np.isfinite(rows[-1]["epe_px_median"]) and len(rows[-1]["t_rel_by_bin"]) == 6
    assert (run / "train_log.csv").read_text().splitlines()[0] == "step,elapsed_s,lr,eps_flow_px,loss,flow,ce,epe_px"
    import argparse

    from vgmvs_pretrain.cli import cmd_scene_curve

    capsys.readouterr()
    assert cmd_scene_curve(argparse.Namespace(run=str(run), task=None)) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].endswith("| EPE median / p90 (px) |") and len(table) == 2 + len(rows)
    assert table[-1].endswith(f"| {rows[-1]['epe_px_median']:.2f} / {rows[-1]['epe_px_p90']:.2f} |")

    longer = _config(time_budget_min=0.02)
    second = train(longer, data, run, progress=False)
    assert second["steps"] > first["steps"]  # resumed, not restarted
    steps = [int(r.split(",")[0]) for r in (run / "train_log.csv").read_text().splitlines()[1:]]
    assert steps == list(range(1, second["steps"] + 1))
    state = torch.load(run / "checkpoint.pt", weights_only=False)
    assert any(k.startswith("correspondence_head.") for k in state["model"])
    assert len(state["optimizer"]["param_groups"]) == 2  # the aggregator's lr and the head's

    # a stage started from a correspondences model keeps its head: its first evaluation is the model's last
    again = train(_config(init=str(run / "model.safetensors"), time_budget_min=0.002), data, tmp_path / "again",
                  progress=False)
    start_row = json.loads((tmp_path / "again" / "eval_log.jsonl").read_text().splitlines()[0])
    assert start_row["step"] == 0 and again["steps"] >= 1
    assert start_row["epe_px_median"] == second["held_out"]["epe_px_median"]

    loss, calls = correspondence_train.correspondence_loss, []

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return loss(*args, **kwargs)

    monkeypatch.setattr(correspondence_train, "correspondence_loss", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train(_config(time_budget_min=10.0, checkpoint_minutes=60.0), data, run, progress=False)
    assert torch.load(run / "checkpoint.pt", weights_only=False)["step"] == second["steps"] + 2


def test_the_correspondences_objective_refuses_swapped_pairs_a_depth_term_and_several_processes(tmp_path,
                                                                                               monkeypatch):
    from vgmvs_pretrain.config import load_stand_in_config
    from vgmvs_pretrain.scene_train import train

    with pytest.raises(ValueError, match="p_swap 0.5: the correspondences objective reads the current view against "
                                         "the anchor, always frame 0; set p_swap: 0"):
        StandInTrainConfig(objective="correspondences")  # p_swap's default is the pose objective's 0.5
    with pytest.raises(ConfigError, match=r"train: p_swap 0.2: .*set p_swap: 0"):
        load_stand_in_config(None, ["train.objective=correspondences", "train.p_swap=0.2"])
    with pytest.raises(ValueError, match="depth_weight 0.1: the correspondences objective has no depth term"):
        StandInTrainConfig(objective="correspondences", p_swap=0.0, depth_weight=0.1)
    assert StandInTrainConfig(objective="pose").p_swap == 0.5  # the pose objective is as it was
    data = _data(tmp_path / "data")
    cfg = _config()
    swapped = cfg.model_copy(update={"train": cfg.train.model_copy(update={"p_swap": 0.3})})  # not validated
    with pytest.raises(ValueError, match="train.p_swap 0.3"):
        train(swapped, data, tmp_path / "run", progress=False)
    from vgmvs_adapters import train as adapters_train

    class Two:
        enabled, world, rank, main = True, 2, 0, True

    monkeypatch.setattr(adapters_train, "init_distributed", lambda backend: Two())
    with pytest.raises(ValueError, match="correspondences trains in one process; 2 were launched"):
        train(cfg, data, tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


# ------------------------------------------------------------------------------------------------ vgmvs learn
def test_the_correspondences_recipe_trains_one_stage_with_no_spiral_and_no_adapter():
    """The shipped recipe: the probe's view sets (10 + 3 orbit + 2 approach shards, 1 held out), the objective and
    reading correspondences, no round, no spiral, no adapter, and a budget that only the views and the anchor
    share with the training; a reading that does not match the objective, or adapters, are refused."""
    from vgmvs_pretrain.learn_recipe import load_recipe, n_views, other_steps_min, pretrain_config

    recipe = load_recipe(CORR_RECIPE, [])
    assert recipe.reading == "correspondences" and recipe.rounds == [] and recipe.adapters == {}
    assert recipe.spiral is None and recipe.run_adapter is None
    cfg = StandInConfig.model_validate(pretrain_config(recipe, task="peg", run_config="/x/run.yaml", budget_min=40,
                                                       cell=False, init="/m.safetensors", model_hw=(128, 160)))
    t = cfg.train
    assert (t.objective, t.p_swap, t.batch_size, t.lr, t.head_lr, t.weight_decay) == (
        "correspondences", 0.0, 16, 2e-4, 1e-3, 1e-4)
    assert t.lr_schedule == "constant" and t.grad_clip is None and t.ce_weight == 0.5
    assert not t.photometric_jitter and t.p_occluder == 0 and t.p_rotation == 0
    assert (cfg.data.shards_per_task, cfg.extra_data["orbit"].shards_per_task,
            cfg.extra_data["approach"].shards_per_task, cfg.val_shards_per_task) == (10, 3, 2, 1)
    assert n_views(cfg) == 16 * 500
    others = other_steps_min(recipe, cfg, cell=False)
    assert set(others) == {"views", "on-loop views", "anchor"}  # no spiral, no fit
    assert t.time_budget_min == pytest.approx(40 - 16 * 500 / recipe.estimate.render_views_per_s / 60
                                              - recipe.estimate.anchor_min, abs=1e-3)
    with pytest.raises(ConfigError, match="estimator.reading 'camera_head' and pretrain.train.objective "
                                          "'correspondences'"):
        load_recipe(CORR_RECIPE, ["estimator.reading=camera_head"])
    with pytest.raises(ConfigError, match="adapters: sim3: the correspondences reading is metric"):
        load_recipe(CORR_RECIPE, ["adapters={sim3: {config: adapt/sim3_vggt_omega_small, file: sim3.json, "
                                  "overrides: {}}}", "run_adapter=sim3", "estimate.adapter_min={sim3: 0.3}"])
    target = folder("configs") / "learn" / "target.yaml"
    with pytest.raises(ConfigError, match="spiral: null, but the adapters are fitted on the spiral"):
        load_recipe(target, ["spiral=null"])
    with pytest.raises(ConfigError, match="run_adapter: 'finetune' but the recipe fits no adapter"):
        load_recipe(target, ["adapters={}"])


@pytest.mark.slow
def test_learn_with_the_correspondences_recipe_makes_a_metric_run_without_adapter(tmp_path, capsys):
    """The tiny peg board (48x64 camera, a few views, seconds of training) with the correspondences recipe: the
    anchor with its depth and the views' tool mask, one stage, no spiral and no fit; run.yaml reads
    correspondences and has no adapter section; the card says what was skipped; --resume redoes nothing."""
    pytest.importorskip("pybullet")
    import yaml
    from safetensors.torch import load_file
    from vgmvs_pretrain.checkpoint import write_weights
    from vgmvs_vggt import build_model, init_random_weights, preset
    from vgmvs_vggt.anchor import read_anchor

    from vgmvs.cli import main

    init = tmp_path / "tiny.safetensors"
    write_weights(init_random_weights(build_model(preset("vggt_omega_tiny")), seed=0).state_dict(), init,
                  "vggt_omega_tiny", 0)
    out = tmp_path / "peg"
    argv = ["learn", "peg_board_oracle", "--out", str(out), "--budget-min", "0.05", "--init", str(init),
            "--recipe", str(TINY_RECIPE), "--no-progress", "--set", "robot.camera.height=48",
            "--set", "robot.camera.width=64"]
    assert main(argv) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    heads = [line.split("] ")[1].split(": ")[0] for line in printed.splitlines() if line.startswith("[")]
    assert heads == ["anchor", "views", "anchor.tool_mask", "train", "model"]
    run = yaml.safe_load((out / "run.yaml").read_text())
    assert "adapter" not in run
    est = run["estimator"]
    assert (est["type"], est["checkpoint"], est["anchored"], est["anchor"], est["reading"]) == (
        "vggt_omega", "model.safetensors", True, "peg_board", "correspondences")
    assert not (out / "spiral").exists() and not list(out.glob("run_*.yaml"))
    assert not (out / "sim3.json").exists() and not (out / "finetune.safetensors").exists()
    source = yaml.safe_load((out / "source.yaml").read_text())["estimator"]
    assert "reading" not in source and not source["anchored"]  # the start model is read by its camera head
    doc = json.loads((out / "anchors" / "peg_board.json").read_text())
    assert doc["depth"] == "peg_board.depth.npy" and (out / "anchors" / doc["depth"]).is_file()
    assert doc["tool_mask"] and (out / "anchors" / doc["tool_mask"]).is_file()
    anchor = read_anchor(out / "anchors" / "peg_board.json")
    assert anchor.depth.shape == (48, 64) and (anchor.depth > 0).any()
    assert anchor.tool_mask.shape == (48, 64) and anchor.tool_mask.any()  # the closed gripper's fingers
    with np.load(out / "data" / "train" / "peg_board" / "reference.npz") as z:
        np.testing.assert_array_equal(anchor.tool_mask, z["tool_mask"])  # 48x64 both: the views' mask as it is
    weights = load_file(str(out / "model.safetensors"))
    assert any(k.startswith("correspondence_head.") for k in weights)
    assert (out / "model.safetensors").read_bytes() == (out / "work/train/model.safetensors").read_bytes()
    rows = [json.loads(line) for line in (out / "work/train/eval_log.jsonl").read_text().splitlines()]
    assert "epe_px_median" in rows[-1]
    card = (out / "MODEL_CARD.md").read_text()
    for line in ("reading: correspondences", "no adapter", "no spiral recorded", "`spiral` and `fit.*` were skipped",
                 "objective correspondences", "EPE median / p90 (px)", "with its depth `anchors/peg_board.depth.npy`",
                 "| anchor.tool_mask |"):
        assert line in card, line
    steps = json.loads((out / "learn.json").read_text())["steps"]
    assert list(steps) == heads
    stamp = (out / "anchors" / "peg_board.json").stat().st_mtime_ns
    assert main([*argv, "--resume"]) == 0
    assert capsys.readouterr().out.count("already there, skipped") == len(heads)
    assert (out / "anchors" / "peg_board.json").stat().st_mtime_ns == stamp
