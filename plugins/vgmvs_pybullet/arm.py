"""A PyBullet arm with a wrist camera and a Cartesian motion controller (the base of Panda and Thor).

* One physics client per robot (``p.DIRECT``) holds the world the scene builds into (``robot.client``); a
  second client holds a copy of the arm for inverse kinematics, so IK never disturbs the physics (arms of one
  model share that copy within a process: ``_ik_copy``).
* ``command(T_w_e)`` checks the goal (workspace box, IK reachability and joint limits) and returns at once.
* ``advance(dt)`` steps physics at ``physics_hz``. Each step a Cartesian reference moves toward the latest
  goal along the SE(3) geodesic under speed and acceleration limits; damped-least-squares IK (several
  refinement rounds, seeded with the previous solution) turns it into joint targets, which PD joint motors
  track under gravity (or, with ``drive: kinematic``, are set exactly). Contacts deeper than the margin
  between the arm and scene bodies, or between non-adjacent links, raise ``RobotError(reason="collision")``;
  so does a shallower contact pressing harder than ``contact_force_limit_n`` (a link held back on the table).
* The camera is rigidly mounted on the TCP: nominal ``T_e_c`` from the mount, true ``T_e_c`` = nominal with
  the configured mount error (hand–eye error). ``capture()`` stamps the image at its exposure midpoint and
  poses it there (interpolated from the 240 Hz state history).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np

from vgmvs import se3
from vgmvs.interfaces import Robot
from vgmvs.types import Frame, RobotError
from vgmvs_pybullet import fastrot
from vgmvs_pybullet.camera import Renderer, load_egl, project
from vgmvs_pybullet.config import ArmConfig
from vgmvs_pybullet.realism import Realism

# IK copies shared by the arms of a process (PybulletArm._ik_copy): (class, model key, base) -> (client, body)
_IK_COPIES: dict[tuple[str, str, bytes], tuple[int, int]] = {}


class ArmModel:
    """What a concrete arm tells the base class: how to load it and which joints / links matter."""

    arm_joints: list[int]  # controlled revolute joints, base to tip
    tcp_link: int  # link index of the TCP
    finger_joints: list[int] = []  # joints held at a fixed opening
    home_q: list[float]  # default IK seed and rest configuration
    mount_position_e: tuple[float, float, float]  # default camera position in the TCP frame (m)
    mount_aim_e: tuple[float, float, float]  # default TCP-frame point the optical axis passes through
    base_links: tuple[int, ...] = (-1, 0)  # links allowed to touch what the robot stands on


class PybulletArm(Robot):
    """Robot interface on a PyBullet arm; subclasses implement ``_load`` and fill the ArmModel fields."""

    name = "pybullet_arm"
    model: ArmModel

    def __init__(self, config: ArmConfig) -> None:
        import pybullet as p

        self._p = p
        self.config = config
        self.client = p.connect(p.DIRECT)
        # EGL draws only bodies created after it is loaded: load it before anything else
        egl = load_egl(self.client) if config.camera.renderer == "egl" else None
        p.setGravity(0.0, 0.0, -config.gravity, physicsClientId=self.client)
        self._dt_phys = 1.0 / config.physics_hz
        p.setTimeStep(self._dt_phys, physicsClientId=self.client)
        T_w_base = config.base.matrix()
        self.body = self._load(self.client, T_w_base)
        self._ik_client, self._ik_body = self._ik_copy(T_w_base)
        n_links = p.getNumJoints(self.body, physicsClientId=self.client)
        for a in range(-1, n_links):  # neighbours overlap at their joints by construction: no contacts there
            for b in range(a + 1, min(a + 3, n_links)):
                p.setCollisionFilterPair(self.body, self.body, a, b, 0, physicsClientId=self.client)
        m = self.model
        self._n = len(m.arm_joints)
        infos = [p.getJointInfo(self.body, j, physicsClientId=self.client) for j in m.arm_joints]
        self.joint_names = [info[1].decode() for info in infos]
        self.q_lower = np.array([info[8] for info in infos])
        self.q_upper = np.array([info[9] for info in infos])
        self._max_force = np.array([info[10] for info in infos])
        self._qd_max = np.array([info[11] for info in infos]) * config.joint_speed_scale
        self._movable = [j for j in range(p.getNumJoints(self.body, physicsClientId=self.client))
                         if p.getJointInfo(self.body, j, physicsClientId=self.client)[2] != p.JOINT_FIXED]
        self._finger_q = [config.gripper_opening / 2.0] * len(m.finger_joints)
        self.link_names = {-1: "base"}
        for j in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            self.link_names[j] = p.getJointInfo(self.body, j, physicsClientId=self.client)[12].decode()
        self.home_q = np.array(config.home_q if config.home_q is not None else m.home_q, dtype=np.float64)
        if self.home_q.shape != (self._n,):
            raise ValueError(f"home_q must have {self._n} joint angles, got {self.home_q.tolist()}")
        # TCP point in the link's inertial frame (calculateJacobian wants it there)
        for j, q in zip(m.arm_joints, self.home_q):
            p.resetJointState(self._ik_body, j, q, physicsClientId=self._ik_client)
        ls = p.getLinkState(self._ik_body, m.tcp_link, computeForwardKinematics=True, physicsClientId=self._ik_client)
        R_com = se3.quat_xyzw_to_matrix(np.array(ls[1]) / np.linalg.norm(ls[1]))
        self._tcp_in_com = (R_com.T @ (np.array(ls[4]) - np.array(ls[0]))).tolist()
        # camera mount: nominal (calibrated) and true
        pos = np.array(config.mount_position_e if config.mount_position_e is not None else m.mount_position_e)
        aim = np.array(config.mount_aim_e if config.mount_aim_e is not None else m.mount_aim_e)
        # image "up" points from the tool axis toward the camera: the fingers show at the bottom of the image
        up = np.array([pos[0], pos[1], 0.0])  # from the tool axis out to the camera
        if np.linalg.norm(up) < 1e-6:
            up = np.array([1.0, 0.0, 0.0])
        T_e_c_built = se3.look_at(pos, aim, up=up)
        error = se3.make(se3.rotvec_to_matrix(np.radians(config.mount_error_deg)),
                         np.array(config.mount_error_mm) / 1000.0)
        self.T_e_c_true = T_e_c_built @ error  # where the camera is
        # what the loop is told: the built mount, or a calibrated one (mount:), as on a hardware arm
        self._T_e_c = config.mount.matrix() if config.mount is not None else T_e_c_built
        self.camera = Renderer(self.client, config.camera, egl_loaded=egl)
        # the realism profile (None: the ideal camera and arm, and none of its code runs)
        self.realism = (Realism(config.realism, config.camera, self.camera.K, self._n, self._dt_phys)
                        if config.realism is not None else None)
        # state
        self._t = 0.0
        self._attached: list[tuple[int, np.ndarray]] = []  # (body, T_e_b) carried with the TCP
        self.collision_exempt: set[int] = set()  # bodies the arm may touch (held parts)
        self.body_labels: dict[int, str] = {}  # names for error messages (the scene fills it)
        self.target_pose_fn: Callable[[], np.ndarray] | None = None  # scene: pose of the task's target object
        # a held part that touches (contact.py): told the TCP pose each physics step (teleport=False) and on
        # every reset (True); and the wrist force/torque reading it provides
        self.tool_followers: list[Callable[[np.ndarray, bool], None]] = []
        self.wrench_source: Callable[[], np.ndarray] | None = None
        # False: capture() returns blank images with the true poses (no render); the runner sets it while an
        # estimator that reads only poses (the oracle) servos and nothing records. The realism profile renders.
        self.render_images = True
        self._history: deque[tuple[float, np.ndarray]] = deque(maxlen=int(2 * config.physics_hz) + 8)
        self._q_ref = self.home_q.copy()
        self._set_joints(self.home_q)
        T = self.ee_pose()
        self._X_ref = T
        self._goal = T.copy()
        self._sigma = 0.0
        self._history.append((self._t, T))

    def fingerprint(self) -> str:
        """SHA-1 of the arm as built: each joint's name, type, damping, friction, limits, axis and parent frame,
        each link's mass, the TCP link and the nominal and true camera mounts. ``vgmvs collect`` refuses to
        resume a dataset made by an arm with another fingerprint (a changed URDF or MDH table, say)."""
        import hashlib

        p, body, c = self._p, self.body, self.client
        h = hashlib.sha1(type(self).__name__.encode())
        for j in range(-1, p.getNumJoints(body, physicsClientId=c)):
            values = [p.getDynamicsInfo(body, j, physicsClientId=c)[0]]
            if j >= 0:
                info = p.getJointInfo(body, j, physicsClientId=c)
                h.update(info[1] + info[12] + bytes([info[2]]))
                values += [*info[6:12], *info[13], *info[14], *info[15], info[16]]
            h.update(np.round(np.asarray(values, dtype=np.float64), 7).tobytes())  # rounded: ulps vary by CPU
        h.update(np.asarray([self.model.tcp_link], dtype=np.int64).tobytes())
        h.update(np.round(np.concatenate([self._T_e_c.ravel(), self.T_e_c_true.ravel()]), 9).tobytes())
        if self.config.realism is not None:  # without the block the arm hashes as it did before it existed
            h.update(self.config.realism.model_dump_json().encode())
        return h.hexdigest()

    # ----- to implement -----
    def _load(self, client: int, T_w_base: np.ndarray) -> int:
        raise NotImplementedError

    def _model_key(self) -> str | None:
        """What ``_load`` loads, as a string (e.g. the URDF path): arms with the same key and base share one IK
        copy per process (``_ik_copy``). None: this arm loads its own."""
        return None

    def _ik_copy(self, T_w_base: np.ndarray) -> tuple[int, int]:
        """(client, body) of the arm copy IK runs on. Every IK and FK call sets the copy's arm joints before it
        reads the copy, so nothing carries over from one user to the next and a shared copy gives the same
        numbers as a private one; sharing saves a URDF load per arm built (a bench builds one per trial)."""
        p = self._p
        model = self._model_key()
        key = None if model is None else (type(self).__name__, model, np.round(T_w_base, 12).tobytes())
        shared = _IK_COPIES.get(key) if key is not None else None
        if shared is not None and p.isConnected(shared[0]):
            return shared
        client = p.connect(p.DIRECT)
        copy = (client, self._load(client, T_w_base))
        if key is not None:
            _IK_COPIES[key] = copy
        return copy

    # ----- Robot interface -----
    @property
    def T_e_c(self) -> np.ndarray:
        return self._T_e_c.copy()

    def ee_pose(self) -> np.ndarray:
        return self._fk(self.client, self.body)

    def true_T_w_c(self) -> np.ndarray:
        return self.ee_pose() @ self.T_e_c_true

    def wrench(self) -> np.ndarray:
        """Wrist force/torque (Fx, Fy, Fz N, tx, ty, tz N m about the TCP, TCP frame) the environment exerts on
        the held part, gravity compensated: only in scenes with a ``contact:`` section (contact.py)."""
        if self.wrench_source is None:
            raise NotImplementedError(f"{self.name}: no wrist force/torque reading in this scene; only a scene "
                                      "with a contact: section (scenes/*_contact.yaml) has one")
        return self.wrench_source()

    def time(self) -> float:
        return self._t

    def command(self, T_w_e_goal: np.ndarray) -> None:
        goal = se3.check_pose(T_w_e_goal, "T_w_e_goal")
        self._check_workspace(goal)
        q, err_t, err_R = self.solve_ik(goal, self._q_ref)
        self._raise_if_unreached(q, err_t, err_R, goal)
        if self.realism is not None:  # control latency: the goal takes effect a few physics steps later
            goal = self.realism.schedule(goal)
            if goal is None:
                return
        self._goal = goal.copy()

    def advance(self, dt: float) -> None:
        if dt < 0:
            raise ValueError(f"advance(dt) needs dt >= 0, got {dt}")
        for _ in range(int(round(dt * self.config.physics_hz))):
            self._substep()

    def reset(self, T_w_e: np.ndarray) -> None:
        goal = se3.check_pose(T_w_e, "T_w_e")
        self._check_workspace(goal)
        q, err_t, err_R = self.solve_ik_restarts(goal)
        self._raise_if_unreached(q, err_t, err_R, goal)
        self._set_joints(q)
        self._q_ref = q.copy()
        self._X_ref = self.ee_pose()
        self._goal = self._X_ref.copy()
        self._sigma = 0.0
        self._history.clear()
        self._history.append((self._t, self._X_ref.copy()))
        if self.realism is not None:
            self.realism.reset(goal)
        if self.config.check_collisions:
            self._p.performCollisionDetection(physicsClientId=self.client)
            self._check_contacts()

    def capture(self) -> Frame:
        if self.realism is not None:
            return self.realism.capture(self)
        c = self.config.camera
        exposure = c.exposure_ms / 1000.0
        t_mid = self._t - exposure / 2.0
        T_w_e_mid = self.pose_at(t_mid)
        if c.blur_samples > 1 and exposure > 0:
            times = np.linspace(self._t - exposure, self._t, c.blur_samples)
            poses = [self.pose_at(t) @ self.T_e_c_true for t in times]
        else:
            poses = [T_w_e_mid @ self.T_e_c_true]
        rgb, depth = self.camera.render(poses) if self.render_images else self.camera.blank()
        T_w_o = self.target_pose_fn() if self.target_pose_fn is not None else None
        return Frame(rgb=rgb, K=self.camera.K.copy(), timestamp=t_mid, depth=depth,
                     T_w_c=T_w_e_mid @ self.T_e_c_true, T_w_e=T_w_e_mid, T_w_o=T_w_o)

    def close(self) -> None:
        p = self._p
        own = [self.client] + ([] if self._ik_client in {c for c, _ in _IK_COPIES.values()} else [self._ik_client])
        for cid in own:  # a shared IK copy stays for the next arm
            try:
                p.disconnect(physicsClientId=cid)
            except Exception:  # noqa: BLE001 - already disconnected
                pass

    # ----- extras other components use -----
    def attach(self, body: int, T_e_b: np.ndarray) -> None:
        """Carry ``body`` rigidly with the TCP at T_e_b (a part held in the gripper). It is part of the tool: it
        does not collide with the arm (a held part pressing on the fingers would push the arm off its goal by up
        to ~0.1 mm: the motors have no integral action), and its contacts are not reported."""
        self._attached.append((body, np.asarray(T_e_b, dtype=np.float64).copy()))
        self.collision_exempt.add(body)
        for link in range(-1, self._p.getNumJoints(self.body, physicsClientId=self.client)):
            self._p.setCollisionFilterPair(self.body, body, link, -1, 0, physicsClientId=self.client)
        self._update_attached(self.ee_pose())

    def pose_at(self, t: float) -> np.ndarray:
        """TCP pose at robot time t, interpolated (SLERP + linear) between the two closest physics states."""
        hist = self._history
        if t >= hist[-1][0]:
            return hist[-1][1].copy()
        if t <= hist[0][0]:
            return hist[0][1].copy()
        for i in range(len(hist) - 1, 0, -1):
            t0, T0 = hist[i - 1]
            t1, T1 = hist[i]
            if t0 <= t <= t1:
                return se3.interpolate(T0, T1, (t - t0) / (t1 - t0) if t1 > t0 else 1.0)
        return hist[-1][1].copy()

    def joint_positions(self) -> np.ndarray:
        p = self._p
        states = p.getJointStates(self.body, self.model.arm_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def check_start(self, T_w_e: np.ndarray, look_at_w: np.ndarray | None = None) -> str | None:
        """None when the TCP can rest at T_w_e (in the box, reachable, collision-free) with ``look_at_w`` in
        the inner 80% of the image; else the reason ("workspace", "unreachable", "joint_limit", "collision",
        "not_visible")."""
        try:
            self._check_workspace(T_w_e)
        except RobotError as exc:
            return exc.reason
        q, err_t, err_R = self.solve_ik_restarts(T_w_e)
        try:
            self._raise_if_unreached(q, err_t, err_R, T_w_e)
        except RobotError as exc:
            return exc.reason
        if look_at_w is not None:
            c = self.config.camera
            uv, z = project(self.camera.K, T_w_e @ self.T_e_c_true, np.asarray(look_at_w)[None])
            margin = 0.1 * np.array([c.width, c.height])
            if z[0] <= c.near or np.any(uv[0] < margin) or np.any(uv[0] > np.array([c.width, c.height]) - margin):
                return "not_visible"
        if self.config.check_collisions:
            p = self._p
            saved = [(s[0], s[1]) for s in p.getJointStates(self.body, self._movable, physicsClientId=self.client)]
            T_now = self.ee_pose()
            self._set_joints(q)
            p.performCollisionDetection(physicsClientId=self.client)
            try:
                self._check_contacts()
                reason = None
            except RobotError as exc:
                reason = exc.reason
            for j, (qj, qdj) in zip(self._movable, saved):
                p.resetJointState(self.body, j, qj, qdj, physicsClientId=self.client)
            self._update_attached(T_now)
            if reason is not None:
                return reason
        return None

    # ----- kinematics -----
    def _fk(self, client: int, body: int) -> np.ndarray:
        ls = self._p.getLinkState(body, self.model.tcp_link, computeForwardKinematics=True, physicsClientId=client)
        return fastrot.pose(ls[4], ls[5])

    def _set_ik_q(self, q: np.ndarray) -> None:
        p = self._p
        for j, qj in zip(self.model.arm_joints, q):
            p.resetJointState(self._ik_body, j, float(qj), physicsClientId=self._ik_client)

    def solve_ik(self, T_w_goal: np.ndarray, q_seed: np.ndarray, max_iterations: int | None = None,
                 ) -> tuple[np.ndarray, float, float]:
        """Damped-least-squares IK within joint limits: (q, position residual m, orientation residual rad)."""
        p = self._p
        c = self.config
        iters = max_iterations or c.ik_max_iterations
        tol_t = c.ik_tol_mm / 1000.0
        tol_R = math.radians(c.ik_tol_deg)
        q = np.clip(np.asarray(q_seed, dtype=np.float64).copy(), self.q_lower, self.q_upper)
        all_q = [0.0] * len(self._movable)
        arm_pos = [self._movable.index(j) for j in self.model.arm_joints]
        for j, v in zip(self.model.finger_joints, self._finger_q):
            all_q[self._movable.index(j)] = v
        zeros = [0.0] * len(self._movable)
        lam2 = 1e-6
        err_t = err_R = float("inf")
        for _ in range(iters + 1):
            self._set_ik_q(q)
            T = self._fk(self._ik_client, self._ik_body)
            e_p = T_w_goal[:3, 3] - T[:3, 3]
            e_r = fastrot.rotvec(T_w_goal[:3, :3] @ T[:3, :3].T)
            err_t, err_R = float(np.linalg.norm(e_p)), float(np.linalg.norm(e_r))
            if err_t < tol_t and err_R < tol_R:
                break
            for i, qi in zip(arm_pos, q):
                all_q[i] = float(qi)
            J_lin, J_ang = p.calculateJacobian(self._ik_body, self.model.tcp_link, self._tcp_in_com, all_q, zeros,
                                               zeros, physicsClientId=self._ik_client)
            J = np.vstack([np.asarray(J_lin)[:, arm_pos], np.asarray(J_ang)[:, arm_pos]])
            e = np.concatenate([e_p, e_r])
            free = np.ones(self._n, dtype=bool)
            for _ in range(3):  # active set: joints that would cross a limit are frozen, the rest re-solved
                Jf = J * free
                dq = Jf.T @ np.linalg.solve(Jf @ Jf.T + lam2 * np.eye(6), e)
                step = np.max(np.abs(dq))
                if step > 0.3:
                    dq *= 0.3 / step
                blocked = free & (((q + dq) < self.q_lower) | ((q + dq) > self.q_upper))
                if not blocked.any():
                    break
                free &= ~blocked
            q = np.clip(q + dq, self.q_lower, self.q_upper)
        return q, err_t, err_R

    def solve_ik_restarts(self, T_w_goal: np.ndarray, seeds: int = 16) -> tuple[np.ndarray, float, float]:
        """IK for a rest pose: from the current joints, home, then fixed pseudo-random seeds (deterministic),
        until one converges; else the best residual found."""
        iters = 2 * self.config.ik_max_iterations
        tol = self.config.reach_tol_mm / 1000.0
        rng = np.random.default_rng(12345)
        best = None
        fixed = [self._q_ref, self.home_q]  # near the current rest pose first: same IK branch, feasible paths
        for i in range(seeds):
            seed = fixed[i] if i < len(fixed) else rng.uniform(self.q_lower, self.q_upper) * 0.8 + 0.2 * self.home_q
            q, err_t, err_R = self.solve_ik(T_w_goal, seed, max_iterations=iters)
            if err_t <= tol and err_R <= tol * 10:
                return q, err_t, err_R
            if best is None or err_t + 0.1 * err_R < best[1] + 0.1 * best[2]:
                best = (q, err_t, err_R)
        return best

    def _raise_if_unreached(self, q: np.ndarray, err_t: float, err_R: float, goal: np.ndarray) -> None:
        tol = self.config.reach_tol_mm / 1000.0
        if err_t <= tol and err_R <= tol * 10:  # 0.05 mm <-> 0.03 deg
            return
        at_limit = (q <= self.q_lower + 1e-6) | (q >= self.q_upper - 1e-6)
        where = np.round(goal[:3, 3], 4).tolist()
        if np.any(at_limit):
            names = [n for n, a in zip(self.joint_names, at_limit) if a]
            raise RobotError(f"goal at {where} m needs {', '.join(names)} beyond the joint limits "
                             f"(IK residual {err_t * 1000:.2f} mm, {math.degrees(err_R):.2f} deg)", "joint_limit")
        raise RobotError(f"goal at {where} m is unreachable (IK residual {err_t * 1000:.2f} mm, "
                         f"{math.degrees(err_R):.2f} deg)", "unreachable")

    def _check_workspace(self, T_w_e: np.ndarray) -> None:
        pos = T_w_e[:3, 3]
        lo, hi = np.array(self.config.workspace_min), np.array(self.config.workspace_max)
        if np.any(pos < lo) or np.any(pos > hi):
            raise RobotError(f"goal {np.round(pos, 3).tolist()} m is outside the workspace box "
                             f"{lo.tolist()} .. {hi.tolist()}", "workspace")

    # ----- stepping -----
    def _set_joints(self, q: np.ndarray) -> None:
        p = self._p
        for j, qj in zip(self.model.arm_joints, q):
            p.resetJointState(self.body, j, float(qj), 0.0, physicsClientId=self.client)
        for j, qj in zip(self.model.finger_joints, self._finger_q):
            p.resetJointState(self.body, j, qj, 0.0, physicsClientId=self.client)
        self._drive(np.asarray(q, dtype=np.float64), np.zeros(self._n))
        self._update_attached(self.ee_pose())

    def _drive(self, q: np.ndarray, qd: np.ndarray) -> None:
        p = self._p
        if self.config.drive == "kinematic":
            # exact joint positions; a velocity motor at rest holds them through the physics step
            for j, qj in zip(self.model.arm_joints, q):
                p.resetJointState(self.body, j, float(qj), 0.0, physicsClientId=self.client)
            p.setJointMotorControlArray(self.body, self.model.arm_joints, p.VELOCITY_CONTROL,
                                        targetVelocities=[0.0] * self._n, forces=(10 * self._max_force).tolist(),
                                        physicsClientId=self.client)
        else:
            p.setJointMotorControlArray(self.body, self.model.arm_joints, p.POSITION_CONTROL,
                                        targetPositions=q.tolist(), targetVelocities=qd.tolist(),
                                        forces=self._max_force.tolist(), positionGains=[0.3] * self._n,
                                        velocityGains=[1.0] * self._n, physicsClientId=self.client)
        if self.model.finger_joints:
            p.setJointMotorControlArray(self.body, self.model.finger_joints, p.POSITION_CONTROL,
                                        targetPositions=self._finger_q, forces=[50.0] * len(self._finger_q),
                                        physicsClientId=self.client)

    def _advance_reference(self) -> bool:
        """Move the Cartesian reference one physics step toward the goal (speed + acceleration limits).

        Returns False when the reference already is at the goal (nothing to solve).
        """
        c = self.config
        dt = self._dt_phys
        D = se3.inv(self._X_ref) @ self._goal
        dist, ang = float(np.linalg.norm(D[:3, 3])), float(np.linalg.norm(fastrot.rotvec(D[:3, :3])))
        # remaining motion in seconds at full speed; sigma = speed as a fraction of the limits
        u = max(dist / c.max_linear_speed, ang / c.max_angular_speed)
        if u <= 0.0:
            self._sigma = 0.0
            return False
        alpha = min(c.max_linear_accel / c.max_linear_speed, c.max_angular_accel / c.max_angular_speed)
        self._sigma = min(1.0, self._sigma + alpha * dt, math.sqrt(2.0 * alpha * u))
        frac = min(1.0, self._sigma * dt / u)
        self._X_ref = self._goal.copy() if frac >= 1.0 else self._X_ref @ fastrot.scale_motion(D, frac)
        return True

    def _substep(self) -> None:
        p = self._p
        q_prev = self._q_ref
        if self.realism is not None:
            due = self.realism.step()  # a command whose latency has passed; the joint error's next value
            if due is not None:
                self._goal = due
        if self._advance_reference():
            q, err_t, err_R = self.solve_ik(self._X_ref, q_prev, max_iterations=8)
            if err_t > self.config.reach_tol_mm / 1000.0 or err_R > self.config.reach_tol_mm / 100.0:
                q, err_t, err_R = self.solve_ik(self._X_ref, q_prev)
                self._raise_if_unreached(q, err_t, err_R, self._X_ref)
        else:
            q = q_prev
        dq = q - q_prev
        limit = self._qd_max * self._dt_phys
        ratio = float(np.max(np.abs(dq) / limit))
        if ratio > 1.0:  # joint speed limit: slow the whole arm down, the reference waits
            q = q_prev + dq / ratio
            self._X_ref = self._fk_of(q)
            self._sigma /= ratio
        self._q_ref = q
        q_drive = q + self.realism.joint_error if self.realism is not None else q  # joint tracking error
        self._drive(q_drive, (q - q_prev) / self._dt_phys)
        p.stepSimulation(physicsClientId=self.client)
        self._t += self._dt_phys
        T = self.ee_pose()
        self._update_attached(T, teleport=False)
        self._history.append((self._t, T))
        if self.config.check_collisions:
            self._check_contacts()

    def _fk_of(self, q: np.ndarray) -> np.ndarray:
        self._set_ik_q(q)
        return self._fk(self._ik_client, self._ik_body)

    def _update_attached(self, T_w_e: np.ndarray, teleport: bool = True) -> None:
        p = self._p
        for body, T_e_b in self._attached:
            pos, quat = fastrot.pos_quat_xyzw(T_w_e @ T_e_b)  # every physics substep: no scipy here
            p.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=self.client)
        for follow in self.tool_followers:  # teleport: a reset or a restored check_start, not a physics step
            follow(T_w_e, teleport)

    def _check_contacts(self) -> None:
        """Raise RobotError("collision") for a contact deeper than the margin, or one pressing harder than
        ``contact_force_limit_n`` (normal force summed over the contact points of one link pair: a link resting
        on the table under load stays within the margin but is held back all the same)."""
        p = self._p
        margin = self.config.collision_margin_mm / 1000.0
        force_limit = self.config.contact_force_limit_n
        pressed: dict[tuple[int, int, int], list[float]] = {}  # (other, link_a, link_b) -> [force, depth]
        for cp in p.getContactPoints(bodyA=self.body, physicsClientId=self.client):
            other, link_a, link_b, dist, force = cp[2], cp[3], cp[4], cp[8], cp[9]
            if other == self.body:
                if abs(link_a - link_b) <= 2:
                    continue  # neighbours overlap by construction at their joint
            elif other in self.collision_exempt or link_a in self.model.base_links:
                continue  # held parts; the base stands on the table
            if dist <= -margin:
                raise RobotError(f"collision: {self._contact_label(other, link_a, link_b)} (penetration "
                                 f"{-dist * 1000:.1f} mm)", "collision")
            if force_limit is not None and force > 0.0:
                acc = pressed.setdefault((other, link_a, link_b), [0.0, 0.0])
                acc[0] += force
                acc[1] = max(acc[1], -dist)
        for (other, link_a, link_b), (force, depth) in pressed.items():
            if force > force_limit:
                raise RobotError(f"collision: {self._contact_label(other, link_a, link_b)}, pressed with "
                                 f"{force:.0f} N (contact_force_limit_n {force_limit:g} N; penetration "
                                 f"{max(depth, 0.0) * 1000:.2f} mm, under the {margin * 1000:g} mm margin)",
                                 "collision")

    def _contact_label(self, other: int, link_a: int, link_b: int) -> str:
        if other == self.body:
            return f"self-collision {self.link_names.get(link_a)} / {self.link_names.get(link_b)}"
        return f"{self.link_names.get(link_a)} hit {self.body_labels.get(other, f'body {other}')}"
