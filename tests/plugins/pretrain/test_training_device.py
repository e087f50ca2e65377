"""train.device: where the stand-in's optimiser runs (CPU by default; CUDA on a GPU machine)."""

import pytest

torch = pytest.importorskip("torch")

from vgmvs_adapters.train import Dist  # noqa: E402
from vgmvs_pretrain.config import StandInConfig  # noqa: E402
from vgmvs_pretrain.scene_train import training_device  # noqa: E402


def test_the_default_device_is_the_cpu_and_auto_falls_back_to_it(monkeypatch):
    assert StandInConfig().train.device == "cpu"
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert training_device(torch, "auto", Dist()) == torch.device("cpu")


def test_asking_for_cuda_without_one_is_a_one_line_error(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ValueError, match=r"train.device 'cuda:1'.*no CUDA device.*train.device=cpu") as err:
        training_device(torch, "cuda:1", Dist())
    assert "\n" not in str(err.value)


def test_a_device_name_torch_would_not_know_is_refused_by_the_config():
    with pytest.raises(ValueError, match="device"):
        StandInConfig.model_validate({"train": {"device": "gpu"}})


def test_under_torchrun_each_process_takes_the_gpu_of_its_local_rank(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    tf32 = torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32  # a CUDA device turns them on
    dist = Dist(rank=3, world=4, local_rank=1, enabled=True)
    try:
        assert training_device(torch, "cuda", dist) == torch.device("cuda:1")
        assert training_device(torch, "auto", dist) == torch.device("cuda:1")
    finally:
        torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32 = tf32


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device (run on a GPU machine)")
def test_a_training_step_on_cuda_matches_the_cpu_step():
    from vgmvs_pretrain.scene_loss import stand_in_loss
    from vgmvs_pretrain.scene_train import _pose_step, predict_T_c_c0
    from vgmvs_vggt import build_model, init_random_weights, preset

    gen = torch.Generator().manual_seed(0)
    x = torch.rand(2, 2, 3, 32, 48, generator=gen)
    swapped, R, t = torch.tensor([False, True]), torch.eye(3).repeat(2, 1, 1), torch.rand(2, 3, generator=gen)
    points = torch.rand(2, 16, 3, generator=gen) + torch.tensor([0.0, 0.0, 1.0])
    losses = []
    for device in ("cpu", "cuda"):
        model = init_random_weights(build_model(preset("vggt_omega_small")), seed=0).to(device)
        enc = _pose_step(model)(x.to(device))[:, 1]
        loss, _ = stand_in_loss(enc, swapped.to(device), R.to(device), t.to(device), points.to(device), 0.1, 0.05,
                                0.5, 0.1)
        loss.backward()
        losses.append(float(loss))
        with torch.inference_mode():  # as evaluate() calls it: the held-out curve of a GPU run
            R_pred, _ = predict_T_c_c0(torch, model.eval(), (x[0, 0].permute(1, 2, 0) * 255).byte().numpy(),
                                       (x[:, 1].permute(0, 2, 3, 1) * 255).byte().numpy())
        assert R_pred.shape == (2, 3, 3)
    assert losses[1] == pytest.approx(losses[0], rel=1e-2)  # TF32 on the GPU: close, not equal
