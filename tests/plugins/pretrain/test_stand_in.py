"""The task-scene stand-in: free-camera rig, offsets, keyframe synthesis, loss, data and resumable training."""

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")
torch = pytest.importorskip("torch")

from vgmvs_pretrain.config import SceneDataConfig, StandInConfig, StandInTrainConfig  # noqa: E402
from vgmvs_pretrain.offsets import sample_local  # noqa: E402
from vgmvs_pretrain.scene_loss import decode_T_c_c0, stand_in_loss  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.resources import folder  # noqa: E402

SMALL_CAMERA = ["robot.camera.height=60", "robot.camera.width=80"]


def _run_config(name="ram_insertion_oracle.yaml"):
    return str(folder("configs") / name)


@pytest.fixture(scope="module")
def rig():
    from vgmvs_pretrain.scene_rig import TaskSceneRig

    r = TaskSceneRig(_run_config(), SMALL_CAMERA)
    yield r
    r.close()


def test_rig_reproduces_the_robot_camera(rig):
    from vgmvs.config import load_run_config
    from vgmvs.runner import build_components

    parts = build_components(load_run_config(_run_config(), SMALL_CAMERA))
    try:
        T0 = parts.scene.target_ee_pose()
        offset = se3.make(se3.rotvec_to_matrix(np.radians([1.0, -2.0, 0.5])), np.array([0.01, -0.005, -0.02]))
        for T_w_e in (T0, T0 @ offset):
            parts.robot.reset(T_w_e)
            frame = parts.robot.capture()
            rgb, _ = rig.render(frame.T_w_c)
            diff = np.abs(rgb.astype(int) - frame.rgb.astype(int))
            # same pixels at the target; off the target only the tool's shading may differ (fixed world light)
            assert diff.max() <= (0 if T_w_e is T0 else 12)
            assert diff.mean() < 1.0
    finally:
        parts.close()
    assert 0.05 < rig.tool.mask.mean() < 0.8  # the held DIMM and the fingers are in view


def test_local_offsets_cover_the_magnitudes_and_stay_behind():
    rng = np.random.default_rng(0)
    T0 = np.eye(4)
    t, r = [], []
    for _ in range(2000):
        T = sample_local(T0, rng, (0.0002, 0.06), (0.02, 10.0), 0.02)
        t.append(T[:3, 3])
        r.append(math.degrees(se3.angle(T)))
    t, r = np.array(t), np.array(r)
    n = np.linalg.norm(t, axis=1)
    assert n.min() >= 0.0002 - 1e-12 and n.max() <= 0.06 + 1e-12
    assert np.all(t[:, 2] <= 0.02)  # never further than the limit toward the scene
    # log-uniform: about a third of the draws in each decade of 0.2-60 mm... check the lowest decade is populated
    assert 0.25 < np.mean(n < 0.002) < 0.5
    assert r.min() >= 0.02 - 1e-9 and r.max() <= 10.0 + 1e-9 and 0.2 < np.mean(r < 0.2) < 0.45


def _label(rng):
    R = se3.rotvec_to_matrix(rng.normal(size=3) * 0.05)
    return R, rng.normal(size=3) * 0.1


def test_loss_is_zero_at_the_label_in_both_frame_orders():
    from vgmvs_vggt.pose_encoding import mat_to_quat

    rng = np.random.default_rng(1)
    R, t = _label(rng)
    pts = torch.from_numpy(rng.normal(size=(1, 64, 3)) * 0.3 + [0, 0, 1]).float()
    Rt, tt = torch.tensor(R[None]).float(), torch.tensor(t[None]).float()
    for swapped, (Rp, tp) in ((False, (R, t)), (True, (R.T, -R.T @ t))):
        enc = torch.cat([torch.tensor(tp[None]).float(), mat_to_quat(torch.tensor(Rp[None]).float())], -1)
        R_dec, t_dec = decode_T_c_c0(enc, torch.tensor([swapped]))
        np.testing.assert_allclose(R_dec[0].numpy(), R, atol=1e-5)
        np.testing.assert_allclose(t_dec[0].numpy(), t, atol=1e-5)
        loss, terms = stand_in_loss(enc, torch.tensor([swapped]), Rt, tt, pts, 1e-3, 1e-3, 0.5, 0.1)
        assert loss.item() < 2e-3
    # a tilt of 1 degree mistaken for nothing costs the point term about what a 1-degree image shift is
    enc = torch.cat([tt, mat_to_quat(torch.tensor((R @ se3.rotvec_to_matrix([0.0175, 0, 0]))[None]).float())], -1)
    _, terms = stand_in_loss(enc, torch.tensor([False]), Rt, tt, pts, 1e-3, 1e-3, 0.5, 0.1)
    assert terms["point"].item() > 0.05 and terms["rot"].item() > 0.05


def test_keyframe_synthesis_matches_direct_renders(rig):
    from vgmvs_pretrain.engine_bench import build_synth, compare, near_goal_poses

    synth = build_synth(rig)
    poses = [rig.T_w_c0, *near_goal_poses(rig.T_w_c0, 6, seed=3)]
    direct = [rig.render(T)[0] for T in poses]
    made = [rig.composite(*synth.render(T))[0] for T in poses]
    at_keyframe = compare(made[:1], direct[:1])
    near = compare(made[1:], direct[1:])
    assert at_keyframe["mean_abs_diff"] < 3.0
    assert near["mean_abs_diff"] < 6.0 and near["psnr_db"] > 24.0
    # the comparison can tell poses apart: the synthesis of another near pose does not match
    assert compare(made[2:] + made[1:2], direct[1:])["mean_abs_diff"] > near["mean_abs_diff"] + 1.0


def _tiny_config():
    data = SceneDataConfig(tasks={"ram_insertion": _run_config()}, shards_per_task=2, views_per_shard=3,
                           model_hw=(48, 64))
    train = StandInTrainConfig(init=None, preset="vggt_omega_tiny", batch_size=2, time_budget_min=0.02,
                               warmup_steps=1, points=16, eval_views=3, checkpoint_minutes=0.001, threads=1)
    return StandInConfig(data=data, val_shards_per_task=1, train=train)


def test_scene_data_is_seeded_resumable_and_trains(tmp_path, monkeypatch):
    import json

    from vgmvs_pretrain import scene_data
    from vgmvs_pretrain.scene_train import TaskViews, train

    cfg = _tiny_config()
    from vgmvs_pretrain import scene_rig

    original = scene_rig.TaskSceneRig
    monkeypatch.setattr(scene_rig, "TaskSceneRig", lambda path: original(path, SMALL_CAMERA))
    out = tmp_path / "data"
    scene_data.generate(cfg.data, out / "train", workers=1, progress=False)
    scene_data.generate(cfg.data.model_copy(update={"seed": 7, "shards_per_task": 1}), out / "val", workers=1,
                        progress=False)
    shard = scene_data.shard_file(out / "train" / "ram_insertion", 1)
    mtime = shard.stat().st_mtime_ns
    again = tmp_path / "again"
    scene_data.generate_task_shards(0, _run_config(), cfg.data, again, [1], progress=False)
    with np.load(shard) as a, np.load(scene_data.shard_file(again, 1)) as b:
        np.testing.assert_array_equal(a["T_w_c"], b["T_w_c"])  # shard k depends on (seed, task, k) only
        assert a["images"].shape == (3, 48, 64, 3)
    assert scene_data.generate(cfg.data, out / "train", workers=1, progress=False)["views_rendered"] == 0
    assert shard.stat().st_mtime_ns == mtime
    views = TaskViews(out / "train" / "ram_insertion", 2, 16)
    T_c_c0 = se3.inv(views.T_w_c[0]) @ views.T_w_c0
    np.testing.assert_allclose(views.t[0] * views.scale, T_c_c0[:3, 3], atol=1e-6)
    first = train(cfg, out, tmp_path / "run", progress=False)
    assert (tmp_path / "run" / "checkpoint.pt").exists() and first["steps"] >= 1
    # as if killed after logging steps the checkpoint does not hold: the resumed run logs them again, once
    with open(tmp_path / "run" / "train_log.csv", "a") as f:
        f.write(f"{first['steps'] + 1},0,0,0,0,0,0,0,0\n")
    with open(tmp_path / "run" / "eval_log.jsonl", "a") as f:
        f.write(json.dumps({"step": first["steps"] + 1}) + "\n")
    longer = cfg.model_copy(update={"train": cfg.train.model_copy(update={"time_budget_min": 0.04})})
    second = train(longer, out, tmp_path / "run", progress=False)
    assert second["steps"] > first["steps"]  # resumed, not restarted
    steps = [int(r.split(",")[0]) for r in (tmp_path / "run" / "train_log.csv").read_text().splitlines()[1:]]
    assert steps == list(range(1, second["steps"] + 1))
    lines = (tmp_path / "run" / "eval_log.jsonl").read_text().splitlines()
    evals = [json.loads(line)["step"] for line in lines]
    assert evals == sorted(evals) and evals[0] == 0 and evals[-1] == second["steps"] and len(evals) >= 3
    assert len(json.loads(lines[-1])["t_rel_by_bin"]) == 6
    _check_per_task_errors(tmp_path / "run", out / "val" / "ram_insertion")
    _check_an_interrupt_keeps_its_steps(monkeypatch, longer, out, tmp_path / "run", second["steps"])
    with pytest.raises(FileNotFoundError, match="scene-dagger"):  # on-loop views are made, not rendered here
        train(cfg.model_copy(update={"extra_views": ["on_loop"]}), out, tmp_path / "run2", progress=False)


def _check_an_interrupt_keeps_its_steps(monkeypatch, cfg, data, run, steps_done: int) -> None:
    """Ctrl-C in the third step from here: the two steps made since the last checkpoint are saved."""
    import torch
    from vgmvs_pretrain import scene_loss, scene_train

    loss, calls = scene_loss.stand_in_loss, []

    def interrupted_loss(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return loss(*args, **kwargs)

    monkeypatch.setattr(scene_loss, "stand_in_loss", interrupted_loss)  # train() imports it when it starts
    # no checkpoint falls due in these steps: only the interrupt can save them
    longer = cfg.model_copy(update={"train": cfg.train.model_copy(update={"time_budget_min": 10.0,
                                                                         "checkpoint_minutes": 60.0})})
    with pytest.raises(KeyboardInterrupt):
        scene_train.train(longer, data, run, progress=False)
    assert torch.load(run / "checkpoint.pt", weights_only=False)["step"] == steps_done + 2


def _check_per_task_errors(run, val_dir) -> None:
    """Several tasks: the pooled figures plus one entry per task, each from that task's views only."""
    import torch
    from vgmvs_pretrain.scene_train import TaskViews, evaluate
    from vgmvs_vggt import load_checkpoint

    model = load_checkpoint(run / "model.safetensors")
    first, second = TaskViews(val_dir, 1, 16), TaskViews(val_dir, 1, 16)
    second.name = "copy"
    result = evaluate(torch, model, [first, second], limit=2)
    assert set(result["by_task"]) == {"ram_insertion", "copy"}
    assert result["views"] == 4 and result["by_task"]["copy"]["views"] == 2
    by_task = result["by_task"]
    np.testing.assert_equal(by_task["copy"]["t_rel_by_bin"], by_task["ram_insertion"]["t_rel_by_bin"])
    assert "by_task" not in evaluate(torch, model, [first], limit=2)  # one task: the pooled figures are its own


def test_pure_rotation_views_match_direct_renders(rig):
    from vgmvs_pretrain.engine_bench import compare
    from vgmvs_pretrain.rotation_views import RotationViews, sample_rotation

    views = RotationViews(rig)
    rng = np.random.default_rng(4)
    rotations = [sample_rotation(rng, (1.0, 15.0)) for _ in range(5)]
    made = [views.image(R) for R in rotations]
    direct = [rig.render(rig.T_w_c0 @ se3.make(R))[0] for R in rotations]
    assert compare(made, direct)["mean_abs_diff"] < 6.0
    # the transposed rotation (a convention error) would not match
    wrong = [views.image(R.T) for R in rotations]
    assert compare(wrong, direct)["mean_abs_diff"] > compare(made, direct)["mean_abs_diff"] + 2.0


class _PoseRig:
    """A stand-in for TaskSceneRig that 'renders' its pose, so a predictor can read the truth back."""

    def __init__(self) -> None:
        self.T_w_c0 = se3.make(None, np.array([0.0, 0.0, 0.5]))
        self.rendered: list[np.ndarray] = []

    def render(self, T_w_c):
        self.rendered.append(T_w_c.copy())
        return np.zeros((4, 4, 3), np.uint8), None


def test_on_loop_views_flow_toward_the_estimate_and_keep_the_visited_states():
    from vgmvs_pretrain.dagger import flow_servo

    rig = _PoseRig()
    scale = 0.1
    start = rig.T_w_c0 @ se3.make(se3.rotvec_to_matrix(np.radians([4.0, -3.0, 1.0])), np.array([0.03, 0.02, -0.04]))

    def exact(rgb):  # the true T_c_c0 of the last render, scale-normalised
        T = se3.inv(rig.rendered[-1]) @ rig.T_w_c0
        return T[:3, :3], T[:3, 3] / scale

    run = flow_servo(rig, exact, start, scale, np.random.default_rng(0), jitter_views=4, record_every=2)
    assert run["ended"] == "stopped" and run["e_t_mm"] < 0.3 and run["e_R_deg"] < 0.3
    assert run["ticks"] > 5  # it flowed (a fraction of each estimate per tick), it did not jump
    steps = [se3.translation_norm(se3.inv(a) @ b) for a, b in zip(rig.rendered[:run["ticks"] - 1],
                                                                   rig.rendered[1:run["ticks"]])]
    assert max(steps) <= 0.008 + 1e-9  # the per-tick speed limit
    kept = run["poses"]
    assert len(kept) == len(range(0, run["ticks"], 2)) + 4 and len(run["renders"]) == len(kept)
    np.testing.assert_allclose(kept[0], start)
    near_end = [se3.translation_norm(se3.inv(rig.T_w_c0) @ T) for T in kept[-4:]]
    assert max(near_end) < 0.0055  # the jitter views sit around the end state

    def stuck(rgb):  # a model with a false fixed point everywhere: it predicts nothing
        return np.eye(3), np.zeros(3)

    rig.rendered.clear()
    run = flow_servo(rig, stuck, start, scale, np.random.default_rng(0), jitter_views=3)
    assert run["ended"] == "stopped" and run["ticks"] == 1 and run["e_t_mm"] > 40  # the state it fooled the loop in
    assert len(run["poses"]) == 4


def _synthetic_views(task_dir, n_views, reference, seed):
    """A task folder with a reference and one shard of ``n_views`` random poses (no rendering)."""
    from vgmvs_pretrain.scene_data import shard_file

    task_dir.mkdir(parents=True)
    K = np.array([[50.0, 0, 32], [0, 50.0, 24], [0, 0, 1]])
    np.savez(task_dir / "reference.npz", image=reference, T_w_c0=np.eye(4), scale=0.1, K=K,
             depth=np.full((48, 64), 0.2), tool_mask=np.zeros((48, 64), bool), look_at=np.zeros(3))
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n_views, 1, 1))
    poses[:, :3, 3] = rng.normal(0, 0.01, (n_views, 3))
    np.savez(shard_file(task_dir, 0), images=rng.integers(0, 255, (n_views, 48, 64, 3), dtype=np.uint8), T_w_c=poses)


def test_view_weights_give_a_named_set_its_share_of_the_draws(tmp_path):
    from vgmvs_pretrain.scene_train import TaskViews

    reference = np.zeros((48, 64, 3), np.uint8)
    _synthetic_views(tmp_path / "train" / "t", 40, reference, 0)
    _synthetic_views(tmp_path / "loop" / "t", 5, reference, 1)
    views = TaskViews(tmp_path / "train" / "t", 1, 8)
    rng, same = np.random.default_rng(3), np.random.default_rng(3)
    # unweighted: every view equally likely, the same draws as before view sets had names
    assert [views.sample_index(rng) for _ in range(20)] == [int(same.integers(0, 40)) for _ in range(20)]
    assert views.add_views(tmp_path / "loop" / "t", "loop") == 5 and views.sets == {"loop": (40, 45)}
    views.weigh_sets({"loop": 0.4})
    draws = np.array([views.sample_index(rng) for _ in range(4000)])
    share = np.mean(draws >= 40)
    assert 0.36 < share < 0.44  # 0.4 asked; uniform would give 5/45 = 0.11
    assert set(draws[draws < 40]) == set(range(40))
    with pytest.raises(ValueError, match="no view set 'orbit'"):
        views.weigh_sets({"orbit": 0.2})
    with pytest.raises(ValueError, match="sum to"):
        views.weigh_sets({"loop": 1.0})


def test_view_weights_must_name_a_view_set_of_the_config():
    with pytest.raises(ValueError, match="view_weights: 'dagger' is not a view set"):
        StandInConfig.model_validate({"extra_views": ["on_loop"], "train": {"view_weights": {"dagger": 0.3}}})
    with pytest.raises(ValueError, match="not a share"):
        StandInConfig.model_validate({"extra_views": ["on_loop"], "train": {"view_weights": {"on_loop": 1.5}}})
    cfg = StandInConfig.model_validate({"extra_views": ["on_loop"], "train": {"view_weights": {"on_loop": 0.3}}})
    assert cfg.train.view_weights == {"on_loop": 0.3}


def test_extra_view_sets_take_the_main_input_size_and_depth_and_refuse_another_size():
    cfg = StandInConfig.model_validate({"data": {"model_hw": [240, 320], "store_depth": True},
                                        "extra_data": {"orbit": {"seed": 1}, "far": {"store_depth": False}}})
    assert tuple(cfg.extra_data["orbit"].model_hw) == (240, 320)
    assert cfg.extra_data["orbit"].store_depth and not cfg.extra_data["far"].store_depth
    with pytest.raises(ValueError, match=r"extra_data.orbit.model_hw \[128, 160\] differs from data.model_hw"):
        StandInConfig.model_validate({"data": {"model_hw": [240, 320]},
                                      "extra_data": {"orbit": {"model_hw": [128, 160]}}})


def test_reference_points_leave_out_the_tool_and_the_empty_far_plane(tmp_path):
    from vgmvs_pretrain.scene_train import _DEFAULT_FAR_M, TaskViews
    from vgmvs_pybullet.config import CameraConfig

    assert _DEFAULT_FAR_M == CameraConfig().far  # the fallback for references that do not store their plane
    task_dir = tmp_path / "t"
    _synthetic_views(task_dir, 4, np.zeros((48, 64, 3), np.uint8), 0)
    with np.load(task_dir / "reference.npz") as z:
        ref = dict(z)
    depth = np.full((48, 64), 0.2)
    depth[:10] = 2.0  # sky: the far plane
    tool = np.zeros((48, 64), bool)
    tool[40:] = True
    ref.update(depth=depth, tool_mask=tool, far=np.float64(2.0))
    np.savez(task_dir / "reference.npz", **ref)
    views = TaskViews(task_dir, 1, 10_000)
    assert len(views.points) == 30 * 64  # rows 10-39: every pixel that saw the scene, and only those
    np.testing.assert_allclose(views.points[:, 2], 0.2 / views.scale, rtol=1e-6)
    del ref["far"]  # written before references stored their far plane: the camera's default one
    np.savez(task_dir / "reference.npz", **ref)
    assert len(TaskViews(task_dir, 1, 10_000).points) == 30 * 64


def test_occluder_boxes_go_into_the_current_image_whichever_the_frame_order():
    from vgmvs_pretrain.scene_train import paste_occluders

    x = torch.zeros(6, 2, 3, 12, 16)
    current = np.array([1, 0, 1, 0, 1, 0])  # 0: the pair is swapped, the current image comes first
    pasted = paste_occluders(x, np.random.default_rng(0), 1.0, current)
    changed = (x != 0).any(dim=2).numpy()
    for b, c in enumerate(current):
        assert pasted[b, c].mean() >= 0.04  # a box of 5-30 % of the image (integer sides)
        assert not pasted[b, 1 - c].any() and not changed[b, 1 - c].any()  # the reference is left clean
    # the mask is where the box is (a colour drawn as exactly 0 in all channels would be a 1-in-2^72 event)
    np.testing.assert_array_equal(changed, pasted)


def test_depth_loss_is_zero_at_the_label_and_ignores_unlabelled_pixels():
    from vgmvs_pretrain.scene_loss import depth_loss

    label = torch.full((2, 2, 4, 5), 1.5)
    label[0, 1, :2] = 0.0  # no label (sky, a pasted box, a synthetic rotation's frame)
    assert depth_loss(label.clone(), label).item() == 0.0
    pred = label.clone()
    pred[0, 1, :2] = 7.0  # wrong only where nothing is known: still free
    assert depth_loss(pred, label).item() == 0.0
    assert depth_loss(label * 2.0, label).item() == pytest.approx(math.log(2.0), rel=1e-6)
    assert depth_loss(label, torch.zeros_like(label)).item() == 0.0


def test_depth_labels_are_stored_batched_and_train_the_dense_head(tmp_path, monkeypatch):
    import cv2
    from safetensors import safe_open
    from vgmvs_pretrain import scene_data, scene_rig
    from vgmvs_pretrain.scene_train import TaskViews, initial_model, make_batch, train
    from vgmvs_vggt import load_checkpoint

    original = scene_rig.TaskSceneRig
    monkeypatch.setattr(scene_rig, "TaskSceneRig", lambda path: original(path, SMALL_CAMERA))
    cfg = _tiny_config()
    cfg = cfg.model_copy(update={"data": cfg.data.model_copy(update={"store_depth": True})})
    out = tmp_path / "data"
    scene_data.generate(cfg.data, out / "train", workers=1, progress=False)
    scene_data.generate(cfg.data.model_copy(update={"seed": 7, "shards_per_task": 1}), out / "val", workers=1,
                        progress=False)
    task_dir = out / "train" / "ram_insertion"
    with np.load(scene_data.shard_file(task_dir, 0)) as z:
        depths, T_w_c = z["depths"], z["T_w_c"]
    assert depths.shape == (3, 48, 64) and depths.dtype == np.float16
    rig = original(_run_config(), SMALL_CAMERA)
    try:  # a stored label is the render's own depth at the model input
        direct = cv2.resize(rig.render(T_w_c[1])[1], (64, 48), interpolation=cv2.INTER_NEAREST)
    finally:
        rig.close()
    np.testing.assert_allclose(depths[1], np.where(direct < 2.0 * 0.999, direct, 0), rtol=2e-3)

    views = TaskViews(task_dir, 2, 16)
    assert views.depths.shape == (6, 48, 64) and views.reference_depth.shape == (48, 64)
    b = make_batch([views], np.random.default_rng(0), 32, p_identity=0.3, p_swap=0.5, with_depth=True)
    ref_slot = np.where(b.swapped, 1, 0)
    for n in range(32):  # the reference's label follows the reference when a pair is fed current-first
        np.testing.assert_allclose(b.depth[n, ref_slot[n]], views.reference_depth / views.scale)
    same = make_batch([views], np.random.default_rng(0), 32, p_identity=0.3, p_swap=0.5)
    assert same.depth is None and np.array_equal(same.images, b.images)  # the draws do not depend on depth

    pose_run = train(cfg, out, tmp_path / "pose", progress=False)  # a pose-only model, like every stand-in so far
    assert pose_run["steps"] >= 1
    tc = cfg.train.model_copy(update={"init": str(tmp_path / "pose" / "model.safetensors"), "depth_weight": 0.5})
    start = initial_model(tc, with_depth=True)
    pose_only = load_checkpoint(tmp_path / "pose" / "model.safetensors").state_dict()
    for k, v in start.state_dict().items():
        if not k.startswith("dense_head."):
            assert torch.equal(v, pose_only[k]), k
    run = train(cfg.model_copy(update={"train": tc}), out, tmp_path / "depth", progress=False)
    rows = (tmp_path / "depth" / "train_log.csv").read_text().splitlines()
    assert rows[0].endswith(",depth") and all(float(r.split(",")[-1]) > 0 for r in rows[1:])
    with safe_open(str(tmp_path / "depth" / "model.safetensors"), "pt") as f:
        assert any(k.startswith("dense_head.") for k in f.keys())
    load_checkpoint(tmp_path / "depth" / "model.safetensors")  # the estimator's load drops the head
    assert run["steps"] >= 1
    no_depth = out / "plain"  # views rendered without depth labels, a run that asks for the depth loss
    scene_data.generate(_tiny_config().data, no_depth / "train", workers=1, progress=False)
    scene_data.generate(_tiny_config().data.model_copy(update={"seed": 7, "shards_per_task": 1}),
                        no_depth / "val", workers=1, progress=False)
    with pytest.raises(ValueError, match="store_depth"):
        train(cfg.model_copy(update={"train": tc}), no_depth, tmp_path / "none", progress=False)
    with pytest.raises(ValueError, match="rendered without depth labels"):  # not silently skipped as done
        scene_data.generate(cfg.data, no_depth / "train", workers=1, progress=False)


def test_scene_dagger_takes_the_share_of_each_start_kind_and_refuses_shares_that_do_not_sum_to_one(
        tmp_path, monkeypatch, capsys):
    import vgmvs_pretrain.dagger

    from vgmvs.cli import main

    weights = tmp_path / "model.safetensors"
    weights.write_bytes(b"")  # only its existence is checked before the loops start
    seen = []
    monkeypatch.setattr(vgmvs_pretrain.dagger, "collect", lambda *a, **kw: seen.append(kw["kind_probs"]) or {})
    args = ["pretrain", "scene-dagger", str(folder("configs") / "pretrain" / "vggt_omega_small_scenes.yaml"),
            "--set", f"data.tasks={{ram_insertion: {_run_config()}}}", "--weights", str(weights),
            "--out", str(tmp_path / "run")]
    assert main([*args, "--kind-probs", "0.5", "0.5", "0.5"]) == 2
    assert "--kind-probs 0.5 0.5 0.5: shares must be >= 0 and sum to 1" in capsys.readouterr().out
    assert seen == []
    assert main([*args, "--kind-probs", "0.1", "0.3", "0.6"]) == 0
    assert seen == [(0.1, 0.3, 0.6)]
