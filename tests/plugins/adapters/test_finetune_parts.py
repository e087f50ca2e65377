"""Pieces of the fine-tuning: pose algebra and loss (eqs. 5, 9-11), hand–eye learning, augmentation, pairs, LR."""

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from adapters_helpers import write_dataset  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from vgmvs_adapters import augment as aug  # noqa: E402
from vgmvs_adapters.finetune_config import AugmentConfig  # noqa: E402
from vgmvs_adapters.losses import (  # noqa: E402
    HandEye,
    camera_to_ee,
    matrix_to_quat,
    pose_loss,
    quat_angle,
    quat_exp,
    quat_to_matrix,
    relative_pose_loss,
)
from vgmvs_adapters.pairs import KIND_ID, KIND_RAND, KIND_TRUE, sample_pairs, split_indices  # noqa: E402
from vgmvs_adapters.train import lr_factor  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.dataset import SceneDataset  # noqa: E402


def _rand_T(rng, t=0.1, r=0.5):
    return se3.make(se3.rotvec_to_matrix(rng.normal(0, r, 3)), rng.normal(0, t, 3))


def test_quat_angle_is_eq11_and_sign_invariant():
    rng = np.random.default_rng(0)
    a = torch.as_tensor(Rotation.random(50, random_state=1).as_quat(), dtype=torch.float64)
    b = torch.as_tensor(Rotation.random(50, random_state=2).as_quat(), dtype=torch.float64)
    literal = torch.arccos(2 * (a * b).sum(-1) ** 2 - 1)
    np.testing.assert_allclose(quat_angle(a, b), literal, atol=1e-6)
    np.testing.assert_allclose(quat_angle(a, -b), literal, atol=1e-6)
    x = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    quat_angle(quat_exp(x), torch.tensor([0.0, 0, 0, 1], dtype=torch.float64)).backward()
    assert torch.isfinite(x.grad).all()  # finite gradient at zero error (arccos would give inf)
    assert rng is not None


def test_camera_to_ee_matches_eq5():
    """T_e_c T_c_c0 T_e_c^-1 on quaternions equals the matrix product."""
    rng = np.random.default_rng(3)
    T_ec = _rand_T(rng)
    T_cc0 = np.array([_rand_T(rng) for _ in range(8)])
    q, t = camera_to_ee(matrix_to_quat(torch.as_tensor(T_cc0[:, :3, :3])), torch.as_tensor(T_cc0[:, :3, 3]),
                        matrix_to_quat(torch.as_tensor(T_ec[:3, :3])), torch.as_tensor(T_ec[:3, 3]))
    want = T_ec @ T_cc0 @ se3.inv(T_ec)
    np.testing.assert_allclose(quat_to_matrix(q).numpy(), want[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(t.numpy(), want[:, :3, 3], atol=1e-12)


def test_quat_exp_matches_scipy():
    v = np.array([[0.3, -0.2, 1.1], [1e-9, 0, 0], [0, 0, 0]])
    q = quat_exp(torch.as_tensor(v)).numpy()
    np.testing.assert_allclose(q, Rotation.from_rotvec(v).as_quat(), atol=1e-12)


def test_hand_eye_starts_at_its_prior():
    T = _rand_T(np.random.default_rng(4))
    np.testing.assert_allclose(HandEye(torch.as_tensor(T)).matrix(), T, atol=1e-6)
    np.testing.assert_allclose(HandEye().matrix(), np.eye(4), atol=1e-12)


def test_learned_hand_eye_recovers_the_mount_from_the_loss():
    """Camera-frame motions that are exact in the true camera frame: optimising eq. 9 over the HandEye alone
    (initialised at identity) recovers the true T_e_c."""
    rng = np.random.default_rng(5)
    T_ec_true = se3.make(se3.rotvec_to_matrix([0.2, -0.3, 0.4]), [0.02, 0.05, 0.08])
    T_ee = np.array([_rand_T(rng, t=0.1, r=0.6) for _ in range(64)])  # labels, eq:gt_delta
    T_cc = se3.inv(T_ec_true) @ T_ee @ T_ec_true  # what a perfect camera head predicts
    q_cc = matrix_to_quat(torch.as_tensor(T_cc[:, :3, :3])).float()
    t_cc = torch.as_tensor(T_cc[:, :3, 3]).float()
    q_lab = matrix_to_quat(torch.as_tensor(T_ee[:, :3, :3])).float()
    t_lab = torch.as_tensor(T_ee[:, :3, 3]).float()
    he = HandEye()
    opt = torch.optim.LBFGS(he.parameters(), lr=1, max_iter=100, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        q_ec, t_ec = he()
        q, t = camera_to_ee(q_cc, t_cc, q_ec, t_ec)
        loss, *_ = pose_loss(q, t, q_lab, t_lab, lambda_t=1.0, lambda_R=1.0, d_max=0.1, theta_max=0.5)
        loss.backward()
        return loss

    for _ in range(3):
        opt.step(closure)
    T = he.matrix()
    assert math.degrees(se3.angle_between(T, T_ec_true)) < 0.1
    assert np.linalg.norm(T[:3, 3] - T_ec_true[:3, 3]) < 1e-3


def test_relative_loss_weighs_a_millimetre_pair_like_a_decimetre_pair():
    q_id = torch.tensor([[0.0, 0.0, 0.0, 1.0]])
    small_t, big_t = torch.tensor([[0.001, 0.0, 0.0]]), torch.tensor([[0.1, 0.0, 0.0]])
    kw = {"lambda_t": 1.0, "lambda_R": 1.0, "eps_t": 1e-4, "eps_R": 1e-3}
    # the same 10 % error on both: the same relative cost, while the paper's squared error differs 10^4 times
    small, *_ = relative_pose_loss(q_id, small_t * 1.1, q_id, small_t, **kw)
    big, *_ = relative_pose_loss(q_id, big_t * 1.1, q_id, big_t, **kw)
    assert float(small) == pytest.approx(float(big), rel=0.1)
    _, paper_small, _ = pose_loss(q_id, small_t * 1.1, q_id, small_t, lambda_t=1.0, lambda_R=1.0, d_max=0.3,
                                  theta_max=0.5)
    _, paper_big, _ = pose_loss(q_id, big_t * 1.1, q_id, big_t, lambda_t=1.0, lambda_R=1.0, d_max=0.3,
                                theta_max=0.5)
    assert float(paper_big) == pytest.approx(1e4 * float(paper_small), rel=1e-3)
    exact, L_t, L_R = relative_pose_loss(q_id, big_t, q_id, big_t, **kw)
    assert float(exact) < 3e-3 < float(small)  # ~0 (quat_angle's sqrt(1e-12) floor over eps_R), below any error
    q_tilt = quat_exp(torch.tensor([[0.0, math.radians(2.0), 0.0]]))  # a 2 deg rotation predicted as none
    _, _, L_R = relative_pose_loss(q_id, big_t, q_tilt, big_t, **kw)
    assert float(L_R) == pytest.approx(math.radians(2.0) / (math.radians(2.0) + 1e-3), rel=1e-3)


def test_augment_identity_and_effects():
    rng = np.random.default_rng(0)
    x = torch.rand(4, 3, 24, 24, dtype=torch.float64)
    ident = np.tile([1.0, 1.0, 1.0, 1.0, 0.0], (4, 1))
    np.testing.assert_allclose(aug.apply(x, ident), x.clamp_min(1e-6), atol=1e-12)
    dark = ident.copy()
    dark[:, 0] = 0.5
    np.testing.assert_allclose(aug.apply(x, dark), (x * 0.5).clamp_min(1e-6), atol=1e-12)
    blur = ident.copy()
    blur[:, 4] = 1.5
    y = aug.apply(x, blur)
    assert y.std() < 0.6 * x.std()  # blur removes the high frequencies of noise
    assert abs(float(y.mean() - x.mean())) < 0.01
    cfg = AugmentConfig()
    p1 = aug.draw_params(cfg, 100, np.random.default_rng(1))
    p2 = aug.draw_params(cfg, 100, np.random.default_rng(1))
    np.testing.assert_array_equal(p1, p2)
    assert ((p1[:, :4] >= 0.7) & (p1[:, :4] <= 1.3)).all()
    assert 0.3 < (p1[:, 4] > 0).mean() < 0.7  # blur_prob 0.5
    assert rng is not None


def test_pair_sampling_probabilities_and_labels(tmp_path):
    ds = SceneDataset(write_dataset(tmp_path / "d", n=30))
    split = split_indices(len(ds), ds.reference_index, 0.2, block=3, seed=0)
    assert ds.reference_index not in split.train and ds.reference_index not in split.val
    assert not set(split.train) & set(split.val)
    assert len(split.train) + len(split.val) == len(ds) - 1
    p = sample_pairs(ds, split.train, 20000, p_id=0.1, p_rand=0.5, rng=np.random.default_rng(0))
    frac = np.bincount(p.kind, minlength=3) / len(p)
    assert frac[KIND_ID] == pytest.approx(0.1, abs=0.01)
    assert frac[KIND_RAND] == pytest.approx(0.9 * 0.5, abs=0.015)
    assert set(p.cur) <= set(split.train)
    assert set(p.ref[p.kind == KIND_RAND]) <= set(split.train)
    assert (p.ref[p.kind == KIND_RAND] != p.cur[p.kind == KIND_RAND]).all()
    for k in range(200):
        i, j = p.cur[k], p.ref[k]
        if p.kind[k] == KIND_ID:
            np.testing.assert_allclose(p.label[k], np.eye(4))
        elif p.kind[k] == KIND_TRUE:
            assert j == ds.reference_index
            np.testing.assert_allclose(p.label[k], se3.inv(ds.T_w_e[i]) @ ds.T_w_e0, atol=1e-12)
        else:
            np.testing.assert_allclose(p.label[k], se3.inv(ds.T_w_e[i]) @ ds.T_w_e[j], atol=1e-12)


def test_reference_identity_pairs(tmp_path):
    """p_ref_id: that share of the pairs is (reference, reference) with the identity label; 0 changes nothing."""
    ds = SceneDataset(write_dataset(tmp_path / "d", n=30))
    split = split_indices(len(ds), ds.reference_index, 0.2, block=3, seed=0)
    base = sample_pairs(ds, split.train, 20000, p_id=0.05, p_rand=0.0, rng=np.random.default_rng(0))
    again = sample_pairs(ds, split.train, 20000, p_id=0.05, p_rand=0.0, rng=np.random.default_rng(0), p_ref_id=0.0)
    np.testing.assert_array_equal(base.cur, again.cur)
    p = sample_pairs(ds, split.train, 20000, p_id=0.05, p_rand=0.0, rng=np.random.default_rng(0), p_ref_id=0.2)
    at_ref = (p.cur == ds.reference_index) & (p.ref == ds.reference_index)
    assert at_ref.mean() == pytest.approx(0.2, abs=0.01)
    assert (p.kind[at_ref] == KIND_ID).all()
    np.testing.assert_allclose(p.label[at_ref], np.broadcast_to(np.eye(4), (int(at_ref.sum()), 4, 4)))
    np.testing.assert_array_equal(p.cur[~at_ref], base.cur[~at_ref])  # the other pairs are the same draws


def test_lr_warmup_then_cosine():
    assert lr_factor(0, 10, 100, 0.0) == pytest.approx(0.1)
    assert lr_factor(9, 10, 100, 0.0) == pytest.approx(1.0)
    assert lr_factor(10, 10, 100, 0.0) == pytest.approx(1.0)
    assert lr_factor(55, 10, 100, 0.0) == pytest.approx(0.5)
    assert lr_factor(100, 10, 100, 0.1) == pytest.approx(0.1)
