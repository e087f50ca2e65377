"""The bench's savings keep every result: one plain render kept as rendered, a shared IK copy, and no pixels for
an estimator that reads only poses."""

import numpy as np
import pytest

from vgmvs import se3

p = pytest.importorskip("pybullet")
from vgmvs_pybullet import arm as arm_module  # noqa: E402
from vgmvs_pybullet.camera import Renderer  # noqa: E402
from vgmvs_pybullet.config import CameraConfig, PandaConfig  # noqa: E402
from vgmvs_pybullet.panda import PandaRobot  # noqa: E402

from vgmvs.bench import parse_bench_config, plan_trials  # noqa: E402
from vgmvs.config import RunConfig  # noqa: E402
from vgmvs.interfaces import RunObserver  # noqa: E402
from vgmvs.plugins import default_registry  # noqa: E402
from vgmvs.runner import build_components, run_trial  # noqa: E402

SMALL = CameraConfig(height=48, width=64)


@pytest.fixture
def render_calls(monkeypatch):
    """How many images the PyBullet renderers draw."""
    calls = []
    raw = Renderer.render_raw

    def counted(self, *args, **kwargs):
        calls.append(1)
        return raw(self, *args, **kwargs)

    monkeypatch.setattr(Renderer, "render_raw", counted)
    return calls


def test_one_plain_render_is_the_averaged_one():
    """The one-render shortcut gives the bytes the general path (average, round, clip) gives for that render."""
    robot = PandaRobot(PandaConfig(camera=SMALL))
    try:
        T_w_c = robot.true_T_w_c()
        rgb, depth = robot.camera.render([T_w_c])
        rgb2, depth2 = robot.camera.render([T_w_c, T_w_c])  # two identical renders: the general path
        assert rgb.dtype == np.uint8 and rgb.flags["C_CONTIGUOUS"] and rgb.shape == (48, 64, 3)
        assert np.array_equal(rgb, rgb2)
        assert np.array_equal(depth, depth2)
        assert rgb.std() > 0  # the arm's view is not blank
    finally:
        robot.close()


def test_arms_share_an_ik_copy_that_solves_as_a_private_one(monkeypatch):
    """A second Panda reuses the first's IK copy (one URDF load fewer) and solves exactly as a private copy."""
    monkeypatch.setattr(arm_module, "_IK_COPIES", {})
    first = PandaRobot(PandaConfig(camera=SMALL))
    goal = first.ee_pose() @ se3.make(se3.rotvec_to_matrix([0.1, -0.2, 0.05]), [0.04, 0.02, -0.03])
    first.solve_ik(goal @ se3.make(t=[0.1, 0.0, 0.0]), first.home_q)  # leaves the shared copy elsewhere
    first.close()
    shared = PandaRobot(PandaConfig(camera=SMALL))
    monkeypatch.setattr(PandaRobot, "_model_key", lambda self: None)
    private = PandaRobot(PandaConfig(camera=SMALL))
    try:
        assert shared._ik_client == first._ik_client and p.isConnected(shared._ik_client)
        assert private._ik_client != shared._ik_client
        q_shared, et_shared, _ = shared.solve_ik(goal, shared.home_q)
        q_private, et_private, _ = private.solve_ik(goal, private.home_q)
        assert et_shared < 1e-4
        np.testing.assert_allclose(q_shared, q_private, rtol=0, atol=1e-12)
    finally:
        shared.close()
        private.close()
    assert p.isConnected(shared._ik_client) and not p.isConnected(private._ik_client)


def _oracle_bench(camera: dict) -> dict:
    return {
        "name": "render savings", "seed": 0,
        "loop": {"rate_hz": 30, "tau_t_mm": 0.3, "tau_R_deg": 0.3, "timeout_s": 10, "settle_s": 0.2},
        "settings": {"small": {"label": "Small", "perturbation": "small", "trials": 2}},
        "methods": {"oracle": {"label": "Oracle", "estimator": {"type": "oracle"}}},
        "tasks": {"cable_insertion": {
            "label": "Cable insertion", "scene": {"type": "pybullet_scene", "name": "cable_insertion"},
            "robot": {"type": "pybullet_panda", "gripper_opening": 0.012, "camera": camera},
            "settings": ["small"], "methods": ["oracle"]}},
    }


def _plan(camera: dict):
    return plan_trials(parse_bench_config(_oracle_bench(camera)), default_registry())


class _Watcher(RunObserver):
    """An observer: the frames go somewhere, so they are rendered."""

    def __init__(self) -> None:
        self.blank = []

    def on_step(self, record, frame, estimate) -> None:
        self.blank.append(frame is not None and not frame.rgb.any())


def test_the_oracle_servoes_on_frames_without_pixels_to_the_same_end(render_calls):
    """Nobody looks at the oracle's frames: the loop renders none (the reference still is), and the trial ends
    where it ends with rendered frames (observed)."""
    spec = _plan({"height": 48, "width": 64})[0]
    cfg = RunConfig.model_validate(spec.run)
    ends = []
    for observers in ([], [_Watcher()]):
        parts = build_components(cfg)
        try:
            render_calls.clear()
            result = run_trial(cfg, parts, observers)
            ends.append((result, len(render_calls)))
            assert parts.robot.render_images  # restored after the loop
        finally:
            parts.close()
    (blank, blank_renders), (seen, seen_renders) = ends
    assert blank.reason == seen.reason == "converged" and blank.iterations == seen.iterations
    assert blank_renders == 1 and seen_renders == 1 + seen.iterations  # the reference, then one per tick
    np.testing.assert_allclose(blank.T_w_e_final, seen.T_w_e_final, rtol=0, atol=1e-9)
    assert blank.e_t_mm == pytest.approx(seen.e_t_mm, abs=1e-6)

