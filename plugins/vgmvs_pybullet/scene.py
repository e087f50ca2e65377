"""``pybullet_scene``: builds a scene YAML (scenes/*.yaml or your own) into a PyBullet arm's world.

Settings (paper Sec. IV-C), applied after the reference image is captured:

* ``none`` - the scene as built.
* ``occlusion_25`` / ``occlusion_50`` - the scene's occluders for that setting are added (they hide about
  25% / 50% of the target object's pixels in the reference view; tests check the fraction).
* ``dynamic`` - the ``dynamic.body`` (with its children) is shifted by several cm in the table plane and
  turned a little about the vertical (drawn from the trial rng, so the seed fixes it). The TCP target and the
  look-at point move with it: ``target_moved()`` gives the new TCP target, against which the runner measures
  the errors and the task runs. Frames carry the target object's pose (``Frame.T_w_o``), so the oracle
  estimator anchors its truth on the object and servos to the moved target.

Each ``apply_disturbance`` first restores the scene as built, so components can be reused across trials.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from vgmvs import se3
from vgmvs.interfaces import Robot, Scene
from vgmvs.task import run_linear_task
from vgmvs_pybullet.config import PybulletSceneConfig
from vgmvs_pybullet.scene_spec import BodySpec, FrameRef, ScatterSpec, SceneSpec, load_scene_spec


def scatter_bodies(s: ScatterSpec) -> list[BodySpec]:
    """Seeded, non-overlapping components on the parent's top face (rejection sampling, bounded)."""
    rng = np.random.default_rng(s.seed)
    (x0, y0), (x1, y1) = s.region
    placed: list[tuple[float, float, float, float]] = []
    out: list[BodySpec] = []
    lo, hi = np.array(s.size_min), np.array(s.size_max)
    for _ in range(s.count * 30):
        if len(out) >= s.count:
            break
        size = lo + (hi - lo) * rng.random(3) ** 2  # many small parts, a few large ones
        round_part = rng.random() < s.cylinder_fraction
        if round_part:
            size[1] = size[0]
        x, y = rng.uniform(x0 + size[0] / 2, x1 - size[0] / 2), rng.uniform(y0 + size[1] / 2, y1 - size[1] / 2)
        rect = (x - size[0] / 2 - 0.001, y - size[1] / 2 - 0.001, x + size[0] / 2 + 0.001, y + size[1] / 2 + 0.001)
        if any(_overlap(rect, r) for r in placed) or any(_overlap(rect, k) for k in s.keepout):
            continue
        placed.append(rect)
        color = s.colors[int(rng.integers(len(s.colors)))]
        common = dict(name=f"{s.name}_{len(out)}", parent=s.parent, color=color, collision=s.collision,
                      position=(float(x), float(y), s.top_z + float(size[2]) / 2), specular=0.3)
        if round_part:
            out.append(BodySpec(shape="cylinder", radius=float(size[0]) / 2, length=float(size[2]), **common))
        else:
            out.append(BodySpec(shape="box", size=tuple(float(v) for v in size), **common))
    return out


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


class PybulletScene(Scene):
    """A declarative scene; see the module docstring for the settings and docs/simulation.md for the YAML."""

    name = "pybullet_scene"

    def __init__(self, config: PybulletSceneConfig) -> None:
        self.config = config
        self.spec: SceneSpec
        self.spec, self.base_dir = load_scene_spec(config.name, config.path)
        self._robot = None
        self.ids: dict[str, int] = {}  # body name -> PyBullet id
        self._local: dict[str, np.ndarray] = {}  # body name -> T_parent_body
        self._parent: dict[str, str | None] = {}
        self._T_w: dict[str, np.ndarray] = {}  # current world poses
        self._occluder_ids: list[int] = []
        self._moved = False
        self._textures: dict[str, int] = {}
        self.held_ids: dict[str, int] = {}
        self.contact_tool = None  # contact.ContactTool when the scene has a contact section
        self.last_task_info: dict = {}  # contact scenes: what the last task did (reason, forces, errors)
        self._all_bodies = list(self.spec.bodies)
        for sc in self.spec.scatter:
            self._all_bodies += scatter_bodies(sc)
        for b in self._all_bodies:
            self._local[b.name] = b.matrix()
            self._parent[b.name] = b.parent
        self._T_nominal = {b.name: self._resolve_body(b.name) for b in self._all_bodies}

    def fingerprint(self) -> str:
        """SHA-1 of the scene as resolved: the validated spec (defaults filled in), the bytes of the meshes and
        image textures it names, and every body's nominal world pose (scatter included). ``vgmvs collect``
        refuses to resume a dataset whose scene had another fingerprint."""
        import hashlib
        import json

        from vgmvs_pybullet.textures import texture_file

        # a scene without a contact section hashes as it did before the section existed
        dump = self.spec.model_dump(mode="json", exclude={"contact"} if self.spec.contact is None else None)
        h = hashlib.sha1(json.dumps(dump, sort_keys=True).encode())
        for b in [*self._all_bodies, *self.spec.held]:
            if b.mesh:
                h.update((self.base_dir / b.mesh).read_bytes())
        for name in sorted(self.spec.textures):
            t = self.spec.textures[name]
            if t.kind == "image" and t.path:
                h.update(texture_file(t, self.base_dir).read_bytes())
        for name in sorted(self._T_nominal):  # rounded: the last bits of sin/cos may differ between CPUs
            h.update(name.encode() + np.round(self._T_nominal[name], 7).tobytes())
        return h.hexdigest()

    # ----- building -----
    def build(self, robot: Robot) -> None:
        from vgmvs_pybullet.arm import PybulletArm

        if not isinstance(robot, PybulletArm):
            raise TypeError(f"pybullet_scene needs a PyBullet robot (pybullet_panda, pybullet_thor), got "
                            f"{type(robot).__name__}")
        if self.spec.robot is not None and self.spec.robot != robot.name:
            warnings.warn(f"scene {self.spec.name!r} is made for {self.spec.robot}, running it with {robot.name}",
                          stacklevel=2)
        import pybullet as p

        self._p = p
        self._robot = robot
        self._client = robot.client
        for b in self._all_bodies:
            T = self._T_nominal[b.name]
            self.ids[b.name] = self._create(b, T)
            self._T_w[b.name] = T
            robot.body_labels[self.ids[b.name]] = b.name
        contact = self.spec.contact
        for h in self.spec.held:
            if contact is not None and h.name == contact.part:
                continue  # a dynamic body, made below
            bid = self._create(h, robot.ee_pose() @ h.matrix())
            self.held_ids[h.name] = bid
            robot.body_labels[bid] = h.name
            robot.attach(bid, h.matrix())
        if contact is not None:
            from vgmvs_pybullet.contact import ContactTool

            part = next(h for h in self.spec.held if h.name == contact.part)
            self.contact_tool = ContactTool(robot, contact, part, list(self.ids.values()), list(self.held_ids.values()))
            self.held_ids[part.name] = self.contact_tool.body
        if self._object_root() is not None:
            robot.target_pose_fn = lambda: self._T_w[self._object_root()].copy()

    def _resolve_body(self, name: str, seen: tuple[str, ...] = ()) -> np.ndarray:
        if name in seen:
            raise ValueError(f"scene {self.spec.name!r}: parent cycle through {name!r}")
        parent = self._parent[name]
        local = self._local[name]
        return local if parent is None else self._resolve_body(parent, (*seen, name)) @ local

    def _texture(self, name: str) -> int:
        if name not in self._textures:
            from vgmvs_pybullet.textures import texture_file

            path = texture_file(self.spec.textures[name], self.base_dir)
            self._textures[name] = self._p.loadTexture(str(path), physicsClientId=self._client)
        return self._textures[name]

    def _create(self, b: BodySpec, T_w_b: np.ndarray) -> int:
        p = self._p
        cid = self._client
        kw: dict = {}
        if b.shape == "box":
            kw = dict(shapeType=p.GEOM_BOX, halfExtents=[v / 2 for v in b.size])
        elif b.shape == "cylinder":
            kw = dict(shapeType=p.GEOM_CYLINDER, radius=b.radius)
        elif b.shape == "sphere":
            kw = dict(shapeType=p.GEOM_SPHERE, radius=b.radius)
        else:
            mesh = self.base_dir / b.mesh
            kw = dict(shapeType=p.GEOM_MESH, fileName=str(mesh), meshScale=list(b.mesh_scale))
        vis_kw = dict(kw, length=b.length) if b.shape == "cylinder" else dict(kw)
        col_kw = dict(kw, height=b.length) if b.shape == "cylinder" else dict(kw)
        vis = p.createVisualShape(rgbaColor=list(b.color), specularColor=[b.specular] * 3, physicsClientId=cid,
                                  **vis_kw)
        col = p.createCollisionShape(physicsClientId=cid, **col_kw) if b.collision else -1
        pos, quat = se3.to_pos_quat_xyzw(T_w_b)
        body = p.createMultiBody(0.0, col, vis, pos.tolist(), quat.tolist(), physicsClientId=cid)
        if b.texture is not None:
            p.changeVisualShape(body, -1, textureUniqueId=self._texture(b.texture), physicsClientId=cid)
        return body

    # ----- poses -----
    def _resolve(self, ref: FrameRef, poses: dict[str, np.ndarray]) -> np.ndarray:
        T = ref.matrix()
        return T if ref.relative_to is None else poses[ref.relative_to] @ T

    def _object_root(self) -> str | None:
        if self.spec.dynamic is not None:
            return self.spec.dynamic.body
        return self.spec.target_object[0] if self.spec.target_object else None

    def group(self, root: str) -> list[str]:
        """``root`` and every body whose parent chain reaches it."""
        out = []
        for name in self._parent:
            n: str | None = name
            while n is not None and n != root:
                n = self._parent[n]
            if n == root:
                out.append(name)
        return out

    def target_object_ids(self) -> list[int]:
        names = self.spec.target_object or (self.group(self.spec.dynamic.body) if self.spec.dynamic else [])
        return [self.ids[n] for n in names]

    def target_ee_pose(self) -> np.ndarray:
        return self._resolve(self.spec.target, self._T_nominal)

    def target_moved(self) -> np.ndarray | None:
        return self._resolve(self.spec.target, self._T_w) if self._moved else None

    def look_at_point(self) -> np.ndarray:
        return self._resolve(self.spec.look_at, self._T_w or self._T_nominal)[:3, 3].copy()

    # ----- settings -----
    def restore(self) -> None:
        """Back to the scene as built: occluders removed, moved bodies put back."""
        p = self._p
        for bid in self._occluder_ids:
            p.removeBody(bid, physicsClientId=self._client)
        self._occluder_ids = []
        if self._moved:
            for name, T in self._T_nominal.items():
                self._place(name, T)
            self._moved = False

    def _place(self, name: str, T: np.ndarray) -> None:
        pos, quat = se3.to_pos_quat_xyzw(T)
        self._p.resetBasePositionAndOrientation(self.ids[name], pos.tolist(), quat.tolist(),
                                                physicsClientId=self._client)
        self._T_w[name] = T.copy()

    def apply_disturbance(self, setting: str, rng: np.random.Generator) -> None:
        if self._robot is None:
            raise RuntimeError("build(robot) must be called before apply_disturbance()")
        self.restore()
        if setting == "none":
            return
        if setting not in self.spec.settings():
            raise ValueError(f"scene {self.spec.name!r} does not support setting {setting!r}; it supports "
                             f"{', '.join(self.spec.settings())}")
        if setting.startswith("occlusion"):
            for b in self.spec.occluders[setting]:
                T_parent = np.eye(4) if b.parent is None else self._T_w[b.parent]
                bid = self._create(b, T_parent @ b.matrix())
                self._robot.body_labels[bid] = b.name
                self._occluder_ids.append(bid)
            return
        self.move_dynamic_group(self.dynamic_motion(rng if self.config.dynamic_seeded else None))

    def move_dynamic_group(self, D: np.ndarray) -> None:
        """Place the dynamic body and its children at ``D @`` their nominal poses (``restore`` undoes it)."""
        if self.spec.dynamic is None:
            raise ValueError(f"scene {self.spec.name!r} has no dynamic body to move")
        for name in self.group(self.spec.dynamic.body):
            self._place(name, D @ self._T_nominal[name])
        self._moved = True

    def dynamic_motion(self, rng: np.random.Generator | None) -> np.ndarray:
        """World transform D applied to the moved group (T -> D T): shift in xy + yaw about the body origin."""
        d = self.spec.dynamic
        if rng is None:
            shift = np.array([d.nominal_mm[0], d.nominal_mm[1], 0.0]) / 1000.0
            yaw = math.radians(d.nominal_yaw_deg)
        else:
            mag = rng.uniform(*d.translation_mm) / 1000.0
            ang = math.radians(rng.uniform(*d.direction_deg))
            shift = mag * np.array([math.cos(ang), math.sin(ang), 0.0])
            yaw = math.radians(rng.uniform(-d.yaw_deg, d.yaw_deg))
        origin = self._T_w[d.body][:3, 3]
        Rz = se3.rotvec_to_matrix(np.array([0.0, 0.0, yaw]))
        return se3.make(t=origin + shift) @ se3.make(Rz) @ se3.make(t=-origin)

    def run_task(self, robot: Robot, T_w_e_start: np.ndarray) -> bool:
        truth = self.target_moved()
        T_w_e0 = self.target_ee_pose() if truth is None else truth
        mode = self.config.task_mode
        if self.contact_tool is not None:  # the part's own pose decides (contact.py)
            ok, self.last_task_info = self.contact_tool.run_task(T_w_e0, self.spec.task, mode or self.spec.contact.mode)
            return ok
        if mode == "force_guided":
            raise ValueError(f"scene {self.spec.name!r} has no contact section, so no force-guided task; use a "
                             "contact scene (scenes/*_contact.yaml) or leave scene.task_mode unset")
        return run_linear_task(robot, T_w_e0, self.spec.task)

    # ----- inspection (tests, docs) -----
    def target_pixels(self, robot) -> int:
        """Pixels of the target object in the robot's current (true) camera view, via the segmentation mask."""
        _, _, seg = robot.camera.render_raw(robot.true_T_w_c(), segmentation=True)
        return int(np.isin(seg & ((1 << 24) - 1), self.target_object_ids()).sum())
