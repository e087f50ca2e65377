"""Fine-tuning end to end on a tiny random-weight VGGT-Ω: artifact, resume, token cache, loading for a run."""

import csv
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from adapters_helpers import adapt_cli, finetune_config, held_out_t_error_mm, read_head, write_dataset  # noqa: E402
from vgmvs_adapters.finetune import FinetuneAdapter, read_artifact_meta  # noqa: E402
from vgmvs_adapters.finetune_config import FinetuneConfig  # noqa: E402
from vgmvs_adapters.pairs import dataset_frame, split_indices  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.dataset import SceneDataset  # noqa: E402


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("ft") / "data", n=24, hw=(32, 32))


def _train(tmp_path, data, name="head", extra_args=(), **kw):
    cfg = finetune_config(tmp_path / f"{name}.yaml", **kw)
    out = tmp_path / f"{name}.safetensors"
    assert adapt_cli(["adapt", str(cfg), "--dataset", str(data), "--out", str(out), *extra_args]) == 0
    return out


def _rows(out):
    with open(str(out) + ".work/metrics.csv") as f:
        return list(csv.DictReader(f))


def _assert_same_heads(a, b, atol=0.0):
    ha, hb = read_head(a), read_head(b)
    assert ha.keys() == hb.keys()
    for k in ha:
        torch.testing.assert_close(ha[k], hb[k], atol=atol, rtol=0, msg=k)


def test_training_writes_artifact_logs_and_improves(tmp_path, data):
    """Artifact with head + learned T_e_c + config; a CSV row per epoch (0 = before training); the held-out
    rotation error drops from the random head's."""
    out = _train(tmp_path, data, epochs=4, rerun=str(tmp_path / "ft.rrd"))
    meta = read_artifact_meta(out)
    assert meta["finished"] and meta["epochs_done"] == 4
    assert meta["train"]["epochs"] == 4 and meta["train"]["p_id"] == 0.01
    assert np.asarray(meta["T_e_c"]).shape == (4, 4)
    assert meta["estimator"]["type"] == "vggt_omega"
    assert any(k.startswith("camera_head.") for k in read_head(out))
    rows = _rows(out)
    assert [int(r["epoch"]) for r in rows] == [0, 1, 2, 3, 4]
    assert float(rows[-1]["val_R_deg_mean"]) < 0.5 * float(rows[0]["val_R_deg_mean"])
    assert float(rows[-1]["pairs_per_s"]) > 0
    assert (out.parent / "head.safetensors.work" / "checkpoint.pt").is_file()
    T = np.asarray(meta["T_e_c"])
    true = np.asarray(SceneDataset(data).meta["T_e_c_true"])
    err = meta["T_e_c_error_to_true"]
    assert err["translation_mm"] == pytest.approx(np.linalg.norm(T[:3, 3] - true[:3, 3]) * 1000)
    assert float(rows[-1]["T_e_c_err_deg"]) == pytest.approx(np.degrees(se3.angle_between(T, true)), abs=1e-6)
    from vgmvs.recording import read_recording

    rrd = read_recording(tmp_path / "ft.rrd")
    loss = [r for r in rrd["/train/loss"] if r["step"] is not None]
    assert len(loss) == 4 and "/val/val_t_mm_mean" in rrd


def test_interrupted_run_resumes_where_it_stopped(tmp_path, data):
    """stop_after=1 then the same command again: same weights as one uninterrupted run, each epoch logged once."""
    full = _train(tmp_path, data, name="full", epochs=3)
    cfg = finetune_config(tmp_path / "part.yaml", epochs=3)
    out = tmp_path / "part.safetensors"
    args = ["adapt", str(cfg), "--dataset", str(data), "--out", str(out)]
    assert adapt_cli([*args, "--set", "adapter.train.stop_after=1"]) == 0
    assert not out.exists()
    assert json.loads((tmp_path / "part.safetensors.work" / "summary.json").read_text())["epochs_done"] == 1
    assert adapt_cli(args) == 0
    _assert_same_heads(full, out)
    np.testing.assert_array_equal(read_artifact_meta(full)["T_e_c"], read_artifact_meta(out)["T_e_c"])
    assert [int(r["epoch"]) for r in _rows(out)] == [0, 1, 2, 3]


def test_resume_refuses_another_config(tmp_path, data):
    out = _train(tmp_path, data, name="a", epochs=1, stop_after=1)
    cfg = finetune_config(tmp_path / "b.yaml", epochs=1, lr=5e-4)
    with pytest.raises(ValueError, match="another config"):
        adapt_cli(["adapt", str(cfg), "--dataset", str(data), "--out", str(out)])


def test_token_cache_gives_the_uncached_result(tmp_path, data):
    """Without augmentation, cached aggregator tokens train the same head as recomputing them every step."""
    a = _train(tmp_path, data, name="cached", augment={"enabled": False}, cache_tokens=True, epochs=2)
    b = _train(tmp_path, data, name="uncached", augment={"enabled": False}, cache_tokens=False, epochs=2)
    _assert_same_heads(a, b, atol=1e-5)


def test_adapter_loads_artifact_into_estimator(tmp_path, data):
    """The runner's path: adapter built from config -> T_e_c, attach() swaps the head in; the estimator then
    reproduces the trainer's held-out error (same preprocessing at training and at inference)."""
    from vgmvs_vggt.estimator import VggtOmegaEstimator
    from vgmvs_vggt.estimator_config import VggtOmegaConfig

    out = _train(tmp_path, data, epochs=2)
    meta = read_artifact_meta(out)
    ad = FinetuneAdapter(FinetuneConfig(path=str(out)))
    np.testing.assert_allclose(ad.T_e_c, meta["T_e_c"])
    est = VggtOmegaEstimator(VggtOmegaConfig(preset="vggt_omega_tiny", allow_random_weights=True, device="cpu"))
    before = {k: v.clone() for k, v in est.model.camera_head.state_dict().items()}
    ad.attach(est)
    head = read_head(out)
    for k, v in est.model.camera_head.state_dict().items():
        torch.testing.assert_close(v, head[f"camera_head.{k}"], atol=0, rtol=0)
    assert any(not torch.equal(before[k], v) for k, v in est.model.camera_head.state_dict().items())

    assert held_out_t_error_mm(est, ad, data) == pytest.approx(meta["val"]["val_t_mm_mean"], abs=1e-3)

    wrong = VggtOmegaEstimator(VggtOmegaConfig(preset="vggt_omega_tiny", allow_random_weights=True, device="cpu",
                                               long_side=64))
    with pytest.raises(ValueError, match="long_side"):
        ad.attach(wrong)


def test_translation_scale_fit_starts_at_the_scale_only_fit_and_is_applied(tmp_path, data):
    """translation_scale: fit — training starts from the scale-only fit of the initial head's predictions; the
    artifact's scale is applied at inference, so the estimator reproduces the trainer's held-out error."""
    from vgmvs_adapters.pairs import camera_label
    from vgmvs_adapters.umeyama import fit_scale_only
    from vgmvs_vggt.estimator import VggtOmegaEstimator
    from vgmvs_vggt.estimator_config import VggtOmegaConfig

    ds = SceneDataset(data)
    split = split_indices(len(ds), ds.reference_index, 0.25, 3, 0)
    est = VggtOmegaEstimator(VggtOmegaConfig(preset="vggt_omega_tiny", allow_random_weights=True, device="cpu"))
    est.set_reference(dataset_frame(ds, ds.reference_index))
    t_pred = np.array([est.estimate(dataset_frame(ds, int(i))).T_c_c0[:3, 3] for i in split.train])
    t_true = camera_label(np.array([ds.label_T_ei_e0(int(i)) for i in split.train]), ds.T_e_c)[:, :3, 3]
    s0 = fit_scale_only(t_pred, t_true)
    assert s0 > 0  # the seeded random head's translations follow the labels a little (else the fit refuses)
    out = _train(tmp_path, data, name="scaled", epochs=2, translation_scale="fit", T_e_c_init="nominal",
                 loss="relative", p_ref_id=0.2)  # the stand-in recipe's switches, end to end
    meta = read_artifact_meta(out)
    assert meta["train"]["loss"] == "relative" and meta["train"]["p_ref_id"] == 0.2
    assert meta["translation_scale_init"] == pytest.approx(s0, rel=1e-2)
    assert meta["translation_scale"] != 1.0
    ad = FinetuneAdapter(FinetuneConfig(path=str(out)))
    ad.attach(est)
    errs = []
    for i in split.val:
        r = ad.apply(est.estimate(dataset_frame(ds, int(i))))
        T_e_e0 = ad.T_e_c @ r.T_c_c0 @ se3.inv(ad.T_e_c)
        errs.append(np.linalg.norm(T_e_e0[:3, 3] - ds.label_T_ei_e0(int(i))[:3, 3]) * 1000)
    assert np.mean(errs) == pytest.approx(meta["val"]["val_t_mm_mean"], abs=1e-3)


def test_adapter_errors_are_clear(tmp_path):
    with pytest.raises(FileNotFoundError, match="vgmvs adapt"):
        FinetuneAdapter(FinetuneConfig(path=str(tmp_path / "missing.safetensors")))
    with pytest.raises(RuntimeError, match="adapter.path"):
        FinetuneAdapter().attach(object())


def test_run_config_loads_the_artifact(tmp_path, data):
    """`adapter: {type: finetune, path}` in a run config: the runner builds it, attaches the head, and a short
    trial runs (a random-weight head does not converge: that is a result, not a crash)."""
    import yaml

    from vgmvs.config import load_run_config
    from vgmvs.runner import build_components, run_trial

    out = _train(tmp_path, data, epochs=1)
    run = yaml.safe_load(open("configs/kinematic_oracle.yaml"))
    run["estimator"] = {"type": "vggt_omega", "preset": "vggt_omega_tiny", "allow_random_weights": True,
                        "device": "cpu", "threads": 1}
    run["adapter"] = {"type": "finetune", "path": str(out)}
    run["loop"]["timeout_s"] = 0.2
    run["record"] = {"plot": False}
    (tmp_path / "run.yaml").write_text(yaml.safe_dump(run))
    cfg = load_run_config(tmp_path / "run.yaml")
    parts = build_components(cfg)
    try:
        assert isinstance(parts.adapter, FinetuneAdapter)
        np.testing.assert_allclose(parts.adapter.T_e_c, read_artifact_meta(out)["T_e_c"])
        head = read_head(out)
        for k, v in parts.estimator.model.camera_head.state_dict().items():
            torch.testing.assert_close(v, head[f"camera_head.{k}"], atol=0, rtol=0)
        result = run_trial(cfg, parts)
    finally:
        parts.close()
    assert result.reason in ("timeout", "converged", "workspace", "estimator_failed")
    assert result.iterations > 0


def test_resume_refuses_a_checkpoint_overwritten_in_place(tmp_path, data):
    """Same config, same checkpoint path, other weights in the file: the old run's head must not be resumed
    (it would pair a head fine-tuned from the old weights with the new trunk)."""
    from safetensors.torch import save_file
    from vgmvs_vggt import build_model, init_random_weights, preset

    weights = tmp_path / "trunk.safetensors"

    def write_trunk(seed):
        sd = init_random_weights(build_model(preset("vggt_omega_tiny")), seed=seed).state_dict()
        save_file({k: v.contiguous() for k, v in sd.items()}, str(weights))

    write_trunk(0)
    cfg = finetune_config(tmp_path / "c.yaml", epochs=2)
    out = tmp_path / "c.safetensors"
    args = ["adapt", str(cfg), "--dataset", str(data), "--out", str(out), "--set", f"estimator.checkpoint={weights}",
            "--set", "estimator.allow_random_weights=false"]
    assert adapt_cli([*args, "--set", "adapter.train.stop_after=1"]) == 0
    assert adapt_cli([*args, "--set", "adapter.train.stop_after=1"]) == 0  # unchanged file: resumes
    write_trunk(1)
    with pytest.raises(ValueError, match="estimator checkpoint"):
        adapt_cli(args)


def test_trained_aggregator_ships_in_the_artifact_and_serves(tmp_path, data):
    """trainable: model trains the aggregator too; the artifact carries it, attach() loads it, and the estimator
    then reproduces the trainer's held-out error (it would not with the estimator's own aggregator)."""
    from vgmvs_vggt.checkpoint import has_aggregator
    from vgmvs_vggt.estimator import VggtOmegaEstimator
    from vgmvs_vggt.estimator_config import VggtOmegaConfig

    head_only = _train(tmp_path, data, name="head_only", epochs=2)
    out = _train(tmp_path, data, name="deep", epochs=2, trainable="model", lr_model=1e-3)
    assert not has_aggregator(head_only) and has_aggregator(out)
    meta = read_artifact_meta(out)
    assert meta["train"]["trainable"] == "model"

    est = VggtOmegaEstimator(VggtOmegaConfig(preset="vggt_omega_tiny", allow_random_weights=True, device="cpu"))
    before = {k: v.clone() for k, v in est.model.aggregator.state_dict().items()}
    ad = FinetuneAdapter(FinetuneConfig(path=str(out)))
    ad.attach(est)
    changed = [k for k, v in est.model.aggregator.state_dict().items() if not torch.equal(before[k], v)]
    assert changed, "the aggregator was not replaced"

    ds = SceneDataset(data)
    split = split_indices(len(ds), ds.reference_index, 0.25, 3, 0)
    est.set_reference(dataset_frame(ds, ds.reference_index))
    errs = []
    for i in split.val:
        T = ad.T_e_c @ ad.apply(est.estimate(dataset_frame(ds, int(i)))).T_c_c0 @ se3.inv(ad.T_e_c)
        errs.append(np.linalg.norm(T[:3, 3] - ds.label_T_ei_e0(int(i))[:3, 3]) * 1000)
    assert np.mean(errs) == pytest.approx(meta["val"]["val_t_mm_mean"], abs=1e-3)
