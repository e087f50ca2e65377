"""The long-horizon pieces without a simulator: covisibility, the selection rule, the chain's switching, the
demonstration file and the config loader (vgmvs/chain)."""

from __future__ import annotations

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.chain.covisibility import covisibility, mutual_covisibility, reference_points
from vgmvs.chain.demonstration import Demonstration, path_through
from vgmvs.chain.estimator import ChainEstimator, Switching
from vgmvs.chain.selection import overlap, select, select_by_covisibility
from vgmvs.config import ConfigError
from vgmvs.interfaces import Estimator
from vgmvs.types import Frame, RelativePose

H, W = 24, 32
K = np.array([[30.0, 0.0, (W - 1) / 2], [0.0, 30.0, (H - 1) / 2], [0.0, 0.0, 1.0]])


def camera_above(height: float, x: float = 0.0) -> np.ndarray:
    """A camera looking straight down (its z along world -z) at the plane z = 0 from ``height``."""
    return se3.make(np.diag([1.0, -1.0, -1.0]), np.array([x, 0.0, height]))


def plane_frame(T_w_c: np.ndarray) -> Frame:
    """The frame that camera takes of the plane z = 0 (depth = height everywhere, the camera looks straight down)."""
    return Frame(rgb=np.zeros((H, W, 3), np.uint8), K=K, timestamp=0.0, depth=np.full((H, W), T_w_c[2, 3]),
                 T_w_c=T_w_c, T_w_e=T_w_c)


def plane_demo(heights: list[float]) -> Demonstration:
    frames = [plane_frame(camera_above(h)) for h in heights]
    return Demonstration(frames, [f.T_w_c for f in frames], [i in (0, len(heights) - 1) for i in range(len(frames))],
                         np.eye(4))


def test_covisibility_is_one_in_place_zero_far_aside_and_low_from_far_back():
    """The same view sees all of itself, a view moved off the surface sees none, a far view shares little."""
    T = camera_above(0.5)
    pts = reference_points(np.full((H, W), 0.5), K, T, grid_px=2)
    assert covisibility(pts, T, K, (H, W)) == pytest.approx(1.0)
    assert covisibility(pts, camera_above(0.5, x=5.0), K, (H, W)) == 0.0
    far = camera_above(2.0)  # sees the reference's whole patch, but the patch is a quarter of its view
    assert covisibility(pts, far, K, (H, W)) == pytest.approx(1.0)
    assert mutual_covisibility(np.full((H, W), 0.5), T, np.full((H, W), 2.0), far, K, grid_px=2) < 0.2


def test_occlusion_test_drops_points_the_view_sees_something_else_at():
    T = camera_above(0.5)
    pts = reference_points(np.full((H, W), 0.5), K, T, grid_px=2)
    nearer = np.full((H, W), 0.2)  # something 30 cm in front of the plane fills the view
    assert covisibility(pts, T, K, (H, W), view_depth=nearer) == 0.0


def test_tool_that_rides_with_the_camera_is_masked_out_of_the_measure():
    """Fingers at a constant depth in every frame are found as the tool and do not count as shared scene."""
    frames = [plane_frame(camera_above(h)) for h in (0.5, 0.45, 0.4)]
    for f in frames:
        f.depth[H // 2:, :] = 0.05  # the lower half of every image: the fingers, 5 cm from the camera
    demo = Demonstration(frames, [f.T_w_c for f in frames], [True, False, True], np.eye(4))
    mask = demo.tool_mask()
    assert mask[H // 2:].all() and not mask[:H // 2].any()
    same = overlap(demo, 0, 0, grid_px=2)
    assert same == pytest.approx(1.0)  # with the fingers counted, half the points would be the tool
    unmasked = mutual_covisibility(frames[0].depth, frames[0].T_w_c, frames[1].depth, frames[1].T_w_c, K, grid_px=2)
    assert overlap(demo, 0, 1, grid_px=2) > unmasked


def test_rule_covers_every_frame_with_a_reference_it_shares_the_level_with():
    """Each frame shares >= level with the reference the loop servoes to there (the first chosen at or after it),
    the chain ends at the target, and it needs several references for a long approach."""
    demo = plane_demo(list(np.linspace(1.2, 0.1, 23)))
    level = 0.5
    chosen = select_by_covisibility(demo, level, grid_px=2)
    assert chosen[-1] == len(demo) - 1
    assert len(chosen) >= 3
    for i in range(len(demo)):
        ref = next(c for c in chosen if c >= i)
        assert overlap(demo, ref, i, grid_px=2) >= level
    assert select(demo, "single", level) == [len(demo) - 1]
    assert select(demo, "hand", level) == [len(demo) - 1]  # waypoints but the start
    with pytest.raises(ValueError, match="choose auto, hand or single"):
        select(demo, "best", level)


class TruthEstimator(Estimator):
    """T_c_c0 from the frames' true poses (what the oracle plugin does)."""

    def set_reference(self, frame: Frame) -> None:
        self.T_w_c0 = frame.T_w_c

    def estimate(self, frame: Frame) -> RelativePose:
        return RelativePose(se3.inv(frame.T_w_c) @ self.T_w_c0)


def chain_of(heights: list[float], early: bool, level: float = 0.5, entry: str = "first") -> ChainEstimator:
    frames = [plane_frame(camera_above(h)) for h in heights]
    return ChainEstimator(TruthEstimator(), frames, [f.T_w_c for f in frames],
                          Switching(level=level, converged_t_mm=5.0, converged_R_deg=2.0, early=early, grid_px=2,
                                    entry=entry))


def test_chain_switches_on_convergence_to_the_next_reference():
    chain = chain_of([0.9, 0.6, 0.3], early=False)
    far_above = chain.estimate(plane_frame(camera_above(1.5)))
    assert far_above.info["reference_index"] == 0 and far_above.info["reference_switch"] is None
    at_first = chain.estimate(plane_frame(camera_above(0.901)))  # 1 mm from reference 0: reached
    assert at_first.info == {"reference_index": 1, "reference_switch": "converged"}
    assert np.allclose(at_first.T_c_c0[:3, 3], [0.0, 0.0, 0.301], atol=1e-9)  # now against reference 1
    assert chain.switches == [(0, 1, "converged")]


def test_chain_jumps_early_to_the_furthest_covisible_reference_and_not_past_the_last():
    chain = chain_of([0.9, 0.6, 0.3], early=True)
    est = chain.estimate(plane_frame(camera_above(0.35)))  # near reference 2 already
    assert est.info == {"reference_index": 2, "reference_switch": "covisible"}
    assert chain.estimate(plane_frame(camera_above(0.3))).info["reference_switch"] is None  # the last stays
    chain.start()
    assert chain.active == 0 and chain.switches == []


class ConfidentTruth(TruthEstimator):
    """The truth, with a confidence that depends on the reference (by its camera height)."""

    def __init__(self, confidence_at: dict[float, float]) -> None:
        self.confidence_at = confidence_at

    def estimate(self, frame: Frame) -> RelativePose:
        est = super().estimate(frame)
        est.info = {"confidence": self.confidence_at[round(float(self.T_w_c0[2, 3]), 3)]}
        return est


def test_early_switch_waits_for_the_new_references_confidence_when_asked():
    frames = [plane_frame(camera_above(h)) for h in (0.9, 0.6, 0.3)]

    def chain(confidence_at, min_confidence):
        return ChainEstimator(ConfidentTruth(confidence_at), frames, [f.T_w_c for f in frames],
                              Switching(level=0.5, early=True, grid_px=2, min_confidence=min_confidence))

    near_last = plane_frame(camera_above(0.35))
    doubtful = {0.9: 0.9, 0.6: 0.9, 0.3: 0.2}
    stays = chain(doubtful, 0.5)
    est = stays.estimate(near_last)
    assert est.info["reference_index"] == 0 and est.info["reference_switch"] == "unconfirmed"
    assert stays.switches == [] and est.info["confidence"] == 0.9  # the estimate against reference 0, kept
    assert np.allclose(est.T_c_c0[:3, 3], [0.0, 0.0, 0.35 - 0.9], atol=1e-9)
    assert chain(doubtful, None).estimate(near_last).info["reference_index"] == 2  # covisibility alone
    sure = chain({0.9: 0.9, 0.6: 0.9, 0.3: 0.8}, 0.5)
    assert sure.estimate(near_last).info["reference_switch"] == "covisible" and sure.switches == [(0, 2, "covisible")]
    blind = ChainEstimator(TruthEstimator(), frames, [f.T_w_c for f in frames],
                           Switching(level=0.5, early=True, grid_px=2, min_confidence=0.5))
    with pytest.raises(ValueError, match="needs an estimator that reports a confidence"):
        blind.estimate(near_last)


def test_entry_best_starts_at_the_reference_the_start_view_shares_most_with():
    """No reference reaches the (high) level from the start: entry "best" takes the closest view, "first" stays."""
    start = plane_frame(camera_above(0.62))
    assert chain_of([0.9, 0.6, 0.3], early=True, level=0.99, entry="best").estimate(start).info == \
        {"reference_index": 1, "reference_switch": "entry"}
    assert chain_of([0.9, 0.6, 0.3], early=True, level=0.99).estimate(start).info["reference_index"] == 0


def test_path_steps_are_bounded_and_waypoints_marked(tmp_path):
    a, b = camera_above(0.5), camera_above(0.5) @ se3.make(se3.rotvec_to_matrix(np.array([0.0, 0.0, 0.5])),
                                                             np.array([0.1, 0.0, 0.0]))
    poses, marks = path_through([a, b, b], step_mm=15.0, step_deg=4.0)
    assert marks[0] and marks[-1] and sum(marks) == 3
    steps = [se3.inv(p) @ q for p, q in zip(poses[:-1], poses[1:])]
    assert max(se3.translation_norm(d) for d in steps) <= 0.015 + 1e-12
    assert max(np.degrees(se3.angle(d)) for d in steps) <= 4.0 + 1e-9
    demo = plane_demo([0.6, 0.4, 0.2])
    demo.save(tmp_path / "demo.npz")
    back = Demonstration.load(tmp_path / "demo.npz")
    assert len(back) == 3 and back.waypoint_indices() == [0, 2]
    assert np.allclose(back.frames[1].depth, 0.4) and np.allclose(back.T_w_c(2), demo.T_w_c(2))


def test_bundled_configs_load_by_name_and_a_run_config_is_refused(tmp_path):
    from vgmvs.chain.config import load_long_horizon

    for name in ("long_horizon/cable_pick_insert_oracle", "long_horizon/cable_picking_far_oracle",
                 "long_horizon/cable_insertion_far_oracle", "long_horizon/ram_insertion_far_oracle"):
        cfg, _ = load_long_horizon(name)
        assert cfg.long_horizon.stages and cfg.run.estimator.type == "oracle"
    plain = tmp_path / "plain.yaml"
    plain.write_text("scene: {type: x}\nrobot: {type: y}\nestimator: {type: oracle}\n")
    with pytest.raises(ConfigError, match="two sections, run: and long_horizon:"):
        load_long_horizon(plain)
    bad = tmp_path / "bad.yaml"
    bad.write_text("run: {scene: {type: x}, robot: {type: y}, estimator: {type: oracle}}\n"
                   "long_horizon: {stages: [{name: a, demo: [{}]}], references: best}\n")
    with pytest.raises(ConfigError, match="long_horizon.references"):
        load_long_horizon(bad)
