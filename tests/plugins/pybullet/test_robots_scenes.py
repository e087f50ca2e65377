"""Robots (IK, refusals with reasons, Thor kinematics, timestamps) and declarative scenes."""

import textwrap

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.types import RobotError

pytest.importorskip("pybullet")
from vgmvs_pybullet.config import CameraConfig, PandaConfig, PybulletSceneConfig, ThorConfig  # noqa: E402
from vgmvs_pybullet.panda import PandaRobot  # noqa: E402
from vgmvs_pybullet.scene import PybulletScene  # noqa: E402
from vgmvs_pybullet.thor import ThorRobot, forward_kinematics  # noqa: E402

SMALL = CameraConfig(height=48, width=64)


def test_thor_urdf_matches_its_mdh_table():
    """The generated URDF's forward kinematics equals the modified-DH table's, for random joints."""
    robot = ThorRobot(ThorConfig(camera=SMALL))
    try:
        rng = np.random.default_rng(0)
        for _ in range(5):
            q = rng.uniform(robot.q_lower, robot.q_upper) * 0.9
            robot._set_joints(q)
            assert np.abs(robot.ee_pose() - forward_kinematics(q)).max() < 1e-6
    finally:
        robot.close()


def test_panda_tracks_a_goal_and_refuses_bad_ones():
    """Tracking converges to 0.01 mm; unreachable / workspace goals raise RobotError with the reason."""
    robot = PandaRobot(PandaConfig(camera=SMALL))
    try:
        T0 = robot.ee_pose()
        goal = T0 @ se3.make(se3.rotvec_to_matrix([0.2, 0.1, -0.3]), [0.05, -0.08, 0.03])
        robot.command(goal)
        t0 = robot.time()
        robot.advance(1.5)
        assert robot.time() - t0 == pytest.approx(1.5, abs=1e-9)
        e = se3.inv(goal) @ robot.ee_pose()
        assert se3.translation_norm(e) < 1e-5 and se3.angle(e) < 1e-4
        with pytest.raises(RobotError) as err:
            robot.command(se3.make(t=[1.4, 0.0, 0.4]))  # beyond the Panda's reach
        assert err.value.reason in ("unreachable", "joint_limit")
        with pytest.raises(RobotError) as err:
            robot.command(se3.make(t=[0.5, 0.0, -0.2]))  # below the table
        assert err.value.reason == "workspace"
    finally:
        robot.close()


def test_capture_is_stamped_and_posed_at_the_exposure_midpoint():
    """While moving, Frame.timestamp = now - exposure/2 and Frame.T_w_e is the TCP pose at that time."""
    robot = PandaRobot(PandaConfig(camera=CameraConfig(height=24, width=32, exposure_ms=10.0, render=False)))
    try:
        T0 = robot.ee_pose()
        robot.command(T0 @ se3.make(t=[0.1, 0.0, 0.0]))
        robot.advance(0.3)
        frame = robot.capture()
        assert frame.timestamp == pytest.approx(robot.time() - 0.005)
        assert np.allclose(frame.T_w_e, robot.pose_at(frame.timestamp))
        assert not np.allclose(frame.T_w_e, robot.ee_pose(), atol=1e-4)  # it moved during the exposure
        assert np.allclose(frame.T_w_c, frame.T_w_e @ robot.T_e_c_true)
    finally:
        robot.close()


def _block_scene(tmp_path):
    """A 20 cm block on the floor under the target (the collision tests drive the hand into it)."""
    path = tmp_path / "block.yaml"
    path.write_text(textwrap.dedent("""
        name: block
        bodies:
          - {name: block, shape: box, size: [0.2, 0.2, 0.2], position: [0.5, 0.0, 0.1]}
        target: {position: [0.5, 0.0, 0.35], rpy_deg: [180, 0, 0]}
        look_at: {position: [0.5, 0.0, 0.2]}
    """))
    return path


def test_collision_with_the_scene_is_reported(tmp_path):
    """Driving the hand into a table-top block ends in RobotError(reason="collision")."""
    path = _block_scene(tmp_path)
    robot = PandaRobot(PandaConfig(camera=SMALL))
    scene = PybulletScene(PybulletSceneConfig(path=str(path)))
    scene.build(robot)
    try:
        robot.reset(scene.target_ee_pose())
        robot.command(scene.target_ee_pose() @ se3.make(t=[0.0, 0.0, 0.2]))  # straight down into the block
        with pytest.raises(RobotError) as err:
            robot.advance(3.0)
        assert err.value.reason == "collision" and "block" in str(err.value)
    finally:
        robot.close()


def test_a_link_pressed_onto_the_scene_is_a_collision(tmp_path):
    """A contact pressing harder than contact_force_limit_n is a collision even when its penetration stays under
    the margin (rigid contacts hold it at ~0 mm while the arm pushes: the link is held back, nothing reported).
    The margin is set to 5 cm here so that only the force can report it; without the limit the arm is just
    held back."""
    path = _block_scene(tmp_path)
    cam = CameraConfig(height=24, width=32, render=False)
    for limit in (100.0, None):
        robot = PandaRobot(PandaConfig(camera=cam, collision_margin_mm=50.0, contact_force_limit_n=limit))
        scene = PybulletScene(PybulletSceneConfig(path=str(path)))
        scene.build(robot)
        try:
            robot.reset(scene.target_ee_pose())
            goal = scene.target_ee_pose() @ se3.make(t=[0.0, 0.0, 0.2])  # 20 cm down, 5 cm into the block
            robot.command(goal)
            if limit is None:
                robot.advance(3.0)  # the blind spot: held back on the block, no error
                assert se3.translation_norm(se3.inv(goal) @ robot.ee_pose()) > 0.03
                continue
            with pytest.raises(RobotError) as err:
                robot.advance(3.0)
            msg = str(err.value)
            assert err.value.reason == "collision" and "block" in msg and "pressed with" in msg, msg
            force = float(msg.split("pressed with ")[1].split(" N")[0])
            assert force > 100.0
        finally:
            robot.close()


def test_a_user_scene_from_yaml_alone(tmp_path):
    """A fourth scene written here (YAML only): it builds, renders its texture, moves and occludes."""
    path = tmp_path / "my_scene.yaml"
    path.write_text(textwrap.dedent("""
        name: my_scene
        robot: pybullet_panda
        textures:
          wood: {kind: noise, color: [150, 110, 70], contrast: 0.3}
        bodies:
          - {name: table, shape: box, size: [1.0, 1.0, 0.02], position: [0.5, 0, -0.01], texture: wood}
          - {name: part, shape: box, size: [0.06, 0.04, 0.02], position: [0.5, 0.0, 0.01], color: [0.8, 0.2, 0.2, 1]}
          - {name: knob, parent: part, shape: cylinder, radius: 0.008, length: 0.01, position: [0, 0, 0.015]}
        target: {relative_to: part, position: [0, 0, 0.08], rpy_deg: [180, 0, 0]}
        look_at: {relative_to: part}
        task: {length_mm: 30, lateral_tol_mm: 0.5, angle_tol_deg: 1.0}
        target_object: [part, knob]
        occluders:
          occlusion_50:
            - {name: cover, parent: part, shape: box, size: [0.03, 0.06, 0.001], position: [0.015, 0, 0.025],
               collision: false}
        dynamic: {body: part, translation_mm: [30, 40], yaw_deg: 0}
    """))
    scene = PybulletScene(PybulletSceneConfig(path=str(path)))
    assert scene.spec.settings() == ["none", "occlusion_50", "dynamic"]
    robot = PandaRobot(PandaConfig(camera=CameraConfig(height=60, width=80)))
    try:
        scene.build(robot)
        T0 = scene.target_ee_pose()
        assert np.allclose(T0[:3, 3], [0.5, 0.0, 0.09])
        robot.reset(T0)
        frame = robot.capture()
        assert frame.rgb.std() > 5  # something textured is in view
        n0 = scene.target_pixels(robot)
        assert n0 > 100
        scene.apply_disturbance("occlusion_50", np.random.default_rng(0))
        assert scene.target_pixels(robot) < 0.8 * n0
        scene.apply_disturbance("dynamic", np.random.default_rng(0))
        assert scene.target_pixels(robot) < n0  # the occluder is gone, the part moved out of the centre
        moved = scene.target_moved()
        assert 0.03 <= np.linalg.norm(moved[:3, 3] - T0[:3, 3]) <= 0.04 + 1e-9
        assert np.allclose(robot.capture().T_w_o, scene._T_w["part"])  # frames carry the object's pose
        scene.apply_disturbance("none", np.random.default_rng(0))
        assert scene.target_moved() is None and scene.target_pixels(robot) == n0
        with pytest.raises(ValueError, match="does not support"):
            scene.apply_disturbance("occlusion_25", np.random.default_rng(0))
    finally:
        robot.close()


def test_bad_scene_yaml_names_the_problem(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nbodies:\n  - {name: a, shape: box}\ntarget: {}\nlook_at: {}\n")
    with pytest.raises(ValueError, match="needs size"):
        PybulletScene(PybulletSceneConfig(path=str(path)))
    with pytest.raises(ValueError, match="bundled"):
        PybulletScene(PybulletSceneConfig(name="no_such_scene"))


@pytest.mark.parametrize("scene_name,robot_cls,cfg_cls,opening", [
    ("cable_insertion", PandaRobot, PandaConfig, 0.012),
    ("cable_picking", PandaRobot, PandaConfig, 0.04),
    ("ram_insertion", ThorRobot, ThorConfig, 0.004),
])
def test_bundled_occluders_hide_a_quarter_and_a_half(scene_name, robot_cls, cfg_cls, opening):
    """In the reference view the occluders hide 25% / 50% of the target object's pixels (within 10%)."""
    scene = PybulletScene(PybulletSceneConfig(name=scene_name))
    robot = robot_cls(cfg_cls(camera=CameraConfig(height=120, width=160), gripper_opening=opening))
    try:
        scene.build(robot)
        robot.reset(scene.target_ee_pose())
        n0 = scene.target_pixels(robot)
        assert n0 > 200
        for setting, frac in (("occlusion_25", 0.25), ("occlusion_50", 0.5)):
            scene.apply_disturbance(setting, np.random.default_rng(0))
            hidden = 1.0 - scene.target_pixels(robot) / n0
            assert abs(hidden - frac) < scene.spec.occlusion_tolerance, (setting, hidden)
    finally:
        robot.close()


def test_cable_insertion_collection_sweep_is_clear():
    """The paper's spiral in cable_insertion (configs/collect/cable_insertion.yaml), sampled at 2 Hz: every pose
    has an IK solution continuing from the previous one, away from the joint limits, with every link (but the
    base) at least 5 mm from the table, the stand and the laptop. The old layout (laptop 8 cm high, port facing
    the base) failed this: link 6 down on the table, joint 4 at its limit (docs/collection.md)."""
    from vgmvs.collect import ConicalSpiral, approach_axis, load_collect_config

    cfg = load_collect_config("configs/collect/cable_insertion.yaml")
    robot = PandaRobot(PandaConfig(camera=CameraConfig(height=24, width=32, render=False), gripper_opening=0.012,
                                   mount_error_mm=cfg.robot.options()["mount_error_mm"],
                                   mount_error_deg=cfg.robot.options()["mount_error_deg"]))
    scene = PybulletScene(PybulletSceneConfig(name="cable_insertion"))
    try:
        scene.build(robot)
        robot.reset(scene.target_ee_pose())
        T_w_e0 = robot.ee_pose()
        axis, source = approach_axis(scene, T_w_e0, robot.T_e_c)
        assert source == "task" and abs(axis[2]) < 1e-6  # horizontal back-off (a side port)
        spiral = ConicalSpiral(T_w_e0, robot.T_e_c, scene.look_at_point(), axis, cfg.spiral)
        p = robot._p
        q = robot.joint_positions()
        worst_margin, worst_dist = np.inf, np.inf
        for t in np.linspace(0.0, cfg.spiral.duration_s, 241):
            q_new, err_t, _ = robot.solve_ik(spiral.T_w_e(t), q)
            assert err_t < 1e-4, (t, err_t)
            assert np.max(np.abs(q_new - q)) < 0.5, t  # no jump to another configuration
            q = q_new
            worst_margin = min(worst_margin, float(np.min(np.minimum(q - robot.q_lower, robot.q_upper - q))))
            robot._set_joints(q)
            p.performCollisionDetection(physicsClientId=robot.client)
            for bid in scene.ids.values():
                for cp in p.getClosestPoints(robot.body, bid, 0.02, physicsClientId=robot.client):
                    if cp[3] not in robot.model.base_links:
                        worst_dist = min(worst_dist, cp[8])
        assert worst_margin > 0.1, worst_margin
        assert worst_dist > 0.005, worst_dist
    finally:
        robot.close()
