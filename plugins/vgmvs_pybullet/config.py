"""Config classes of the PyBullet components. No pybullet / cv2 import here, so YAML validates fast."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from vgmvs.poseconfig import PoseSpec
from vgmvs_pybullet.realism_config import RealismConfig

Vec3 = tuple[float, float, float]


class CameraConfig(BaseModel):
    """Wrist camera (RealSense D405-like): RGB + metric depth rendered by PyBullet."""

    model_config = ConfigDict(extra="forbid")
    height: int = Field(240, ge=8)  # image rows (pixels)
    width: int = Field(320, ge=8)  # image columns (pixels)
    vfov_deg: float = Field(58.0, gt=1, lt=170)  # vertical field of view; pixels are square (fx = fy)
    near: float = Field(0.01, gt=0)  # clipping plane (m); also the closest depth the camera reports
    far: float = Field(2.0, gt=0)  # clipping plane (m)
    fps: float = Field(30.0, gt=0)  # frame rate (Hz); collection uses it to schedule captures
    exposure_ms: float = Field(2.0, ge=0)  # exposure; the image is stamped (and posed) at its midpoint
    renderer: Literal["tiny", "egl"] = "tiny"  # "egl" falls back to "tiny" when the plugin cannot load
    supersample: int = Field(1, ge=1, le=8)  # render k times larger, then area-downsample (anti-aliasing)
    rgb_noise_std: float = Field(0.0, ge=0)  # Gaussian noise on RGB, in 0-255 grey levels
    depth_noise_mm: float = Field(0.0, ge=0)  # Gaussian noise on depth (mm), std
    blur_samples: int = Field(1, ge=1, le=16)  # >1: motion blur, average of renders across the exposure
    render: bool = True  # False: blank images with true poses (oracle-only runs, fast tests)
    depth: bool = True  # return metric depth in Frame.depth
    seed: int = 0  # seeds the sensor noise
    light_direction: Vec3 = (0.3, -0.4, 1.0)  # world direction toward the light (shading, no shadows)

    @model_validator(mode="after")
    def _check(self) -> CameraConfig:
        if self.far <= self.near:
            raise ValueError(f"camera.far ({self.far}) must be greater than camera.near ({self.near})")
        return self


class ArmConfig(BaseModel):
    """Shared options of the PyBullet arms: base, wrist-camera mount, Cartesian controller, safety checks."""

    model_config = ConfigDict(extra="forbid")
    base: PoseSpec = PoseSpec()  # robot base pose in the world
    home_q: list[float] | None = None  # joint angles (rad) the IK starts from at reset; None: the robot's own
    camera: CameraConfig = CameraConfig()
    # Nominal mount (T_e_c): camera origin in the TCP frame (m) and the TCP-frame point its optical axis goes
    # through; image "up" points away from the tool axis. None: the robot's default (a D405 a few cm off the
    # flange).
    mount_position_e: Vec3 | None = None
    mount_aim_e: Vec3 | None = None
    # The nominal mount as a pose instead, as on the hardware arms: {position, quat_xyzw}, or the file `vgmvs
    # calibrate hand-eye` wrote (mount: runs/hand_eye/hand_eye.yaml). It is what the loop believes; the
    # simulated camera stays where the default mount and mount_error_* put it, so a calibration feeds the run.
    mount: PoseSpec | None = None
    mount_error_mm: Vec3 = (0.0, 0.0, 0.0)  # true mount = nominal shifted by this (camera frame, mm) ...
    mount_error_deg: Vec3 = (0.0, 0.0, 0.0)  # ... and rotated by this rotation vector (deg): hand–eye error
    max_linear_speed: float = Field(0.25, gt=0)  # Cartesian TCP speed limit (m/s)
    max_angular_speed: float = Field(1.0, gt=0)  # Cartesian TCP angular speed limit (rad/s)
    max_linear_accel: float = Field(1.0, gt=0)  # m/s^2
    max_angular_accel: float = Field(4.0, gt=0)  # rad/s^2
    joint_speed_scale: float = Field(1.0, gt=0, le=1)  # fraction of the URDF joint velocity limits used
    physics_hz: float = Field(240.0, gt=0)  # physics step rate; advance(dt) takes round(dt * physics_hz) steps
    drive: Literal["motors", "kinematic"] = "motors"  # motors: PD joint motors under gravity; kinematic: exact
    ik_max_iterations: int = Field(100, ge=1)  # damped-least-squares refinement rounds per IK solve
    ik_tol_mm: float = Field(0.0005, gt=0)  # IK residual accepted as exact (position) ...
    ik_tol_deg: float = Field(0.0005, gt=0)  # ... and orientation
    reach_tol_mm: float = Field(0.05, gt=0)  # a goal whose IK residual stays above this is refused
    workspace_min: Vec3 = (-1.5, -1.5, -0.05)  # world box the TCP goal must stay in (m)
    workspace_max: Vec3 = (1.5, 1.5, 1.5)
    check_collisions: bool = True  # robot links vs scene bodies and non-adjacent self contacts
    collision_margin_mm: float = Field(0.5, ge=0)  # penetration deeper than this counts as a collision
    # A link pressed onto a body with more than this normal force (N, summed over the contact points of the
    # link pair) is a collision too, however shallow: rigid contacts hold penetration under the margin while
    # the arm pushes. None: penetration only.
    contact_force_limit_n: float | None = Field(100.0, gt=0)
    gravity: float = 9.81  # m/s^2, along world -z
    gripper_opening: float = Field(0.04, ge=0)  # distance between the fingers (m), held fixed
    # a real camera and arm (noise, blur, latency, tracking error, calibration; realism.py, docs/realism.md);
    # None: the ideal simulator. `realism: {}` is the D405 / Panda profile with its defaults
    realism: RealismConfig | None = None

    @model_validator(mode="after")
    def _one_mount(self) -> ArmConfig:
        if self.mount is not None and (self.mount_position_e is not None or self.mount_aim_e is not None):
            raise ValueError("give either mount (a pose or a hand-eye file) or mount_position_e / mount_aim_e, "
                             "not both")
        return self


class PandaConfig(ArmConfig):
    """Franka Emika Panda from pybullet_data (franka_panda/panda.urdf), TCP = link 11 panda_grasptarget."""


class ThorConfig(ArmConfig):
    """The Thor approximation: a 7-DOF arm generated from a modified-DH table (see thor.py)."""

    # Optional override of the kinematic table: rows (a_{i-1} m, alpha_{i-1} rad, d_i m, theta_offset rad)
    mdh: list[tuple[float, float, float, float]] | None = None
    flange_to_tcp: float = Field(0.155, gt=0)  # flange -> TCP (between the fingertips) along the tool axis (m)


class PybulletSceneConfig(BaseModel):
    """A declarative scene: a bundled one by ``name`` or a YAML file by ``path`` (see docs/simulation.md)."""

    model_config = ConfigDict(extra="forbid")
    name: str | None = None  # bundled scene in scenes/: ram_insertion, cable_picking, cable_insertion
    path: str | None = None  # or a scene YAML of your own (relative paths inside it resolve from its folder)
    dynamic_seeded: bool = True  # dynamic setting: draw the displacement from the trial rng (else the nominal)
    # contact scenes (a ``contact:`` section): the task motion, overriding the scene's contact.mode; None: the
    # scene's (open_loop unless it says otherwise). A scene without contact refuses force_guided.
    task_mode: Literal["open_loop", "force_guided"] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> PybulletSceneConfig:
        if (self.name is None) == (self.path is None):
            raise ValueError("give exactly one of scene.name (a bundled scene) or scene.path (a YAML file)")
        return self

    @field_validator("name")
    @classmethod
    def _bundled(cls, name: str | None) -> str | None:
        if name is not None:
            from vgmvs_pybullet.scene_spec import bundled_scenes

            known = bundled_scenes()
            if name not in known:
                raise ValueError(f"no bundled scene {name!r}; bundled: {', '.join(known) or '(none)'}; "
                                 "or set scene.path to your own scene YAML")
        return name
