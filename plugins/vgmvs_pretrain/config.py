"""Pre-training configuration (pydantic only: no torch or pybullet import here)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, model_validator

from vgmvs.config import ConfigError, format_validation_error

try:
    from vgmvs_pybullet.config import CameraConfig
except ImportError:  # pragma: no cover - the pybullet plugin ships with vgmvs
    CameraConfig = None  # type: ignore[assignment]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class DataConfig(_Strict):
    """Random scenes rendered for pre-training."""

    seed: int = 0  # shard k is a function of (seed, k) only
    train_scenes: int = Field(1500, ge=1)  # shards 0 .. train_scenes-1
    val_scenes: int = Field(100, ge=1)  # held-out shards, generated with seed + 1_000_003 (unseen scenes)
    views_per_scene: int = Field(12, ge=2)  # rendered views per scene; training pairs are drawn among them
    model_hw: tuple[int, int] = (128, 160)  # images are stored at the model input size (H, W), multiples of 16
    camera: CameraConfig = CameraConfig(height=240, width=320, depth=True)  # the simulator's wrist camera


class TrainConfig(_Strict):
    """Optimisation of the whole model (aggregator and camera head) from random initialisation."""

    preset: str = "vggt_omega_small"  # vgmvs_vggt preset
    init_seed: int = 0
    seed: int = 0  # pair sampling and shuffling
    batch_size: int = Field(16, ge=1)
    lr: float = Field(4e-4, gt=0)  # AdamW peak learning rate
    weight_decay: float = Field(0.05, ge=0)
    warmup_steps: int = Field(200, ge=0)
    max_steps: int = Field(20000, ge=1)  # the cosine schedule's length
    time_budget_min: float = Field(60.0, gt=0)  # stop (and save) after this much training wall time
    grad_clip: float = Field(1.0, gt=0)
    p_anchor_reference: float = Field(0.6, ge=0, le=1)  # pairs whose reference is the scene's anchor view
    p_identity: float = Field(0.02, ge=0, le=1)  # pairs of a view with itself (label: identity)
    loss_t_weight: float = Field(1.0, ge=0)  # L1 on the normalised translation
    loss_q_weight: float = Field(1.0, ge=0)  # sign-invariant L1 on the unit quaternion
    loss_fov_weight: float = Field(0.1, ge=0)  # L1 on both fields of view
    checkpoint_every: int = Field(200, ge=1)  # steps between resumable checkpoints
    eval_every: int = Field(1000, ge=1)  # steps between held-out evaluations
    threads: int | None = Field(None, ge=1)  # torch CPU threads (None: torch default)


class PretrainConfig(_Strict):
    data: DataConfig = DataConfig()
    train: TrainConfig = TrainConfig()


def _load_by_name_or_file(path: str | Path | None) -> tuple[Path | None, dict]:
    """A config file or a bundled config's name (``pretrain/vggt_omega_small_scenes``), read, with its input
    paths (run configs, start weights) resolved as ``vgmvs run`` resolves them: from the config's folder, the
    current directory, then the bundled data, so a bundled config runs from any folder and from a wheel."""
    from vgmvs.config import load_yaml
    from vgmvs.resources import find_config, resolve_config_paths

    if path is None:
        return None, {}
    path = find_config(str(path))  # BundledDataError (one line) for a name that is neither
    data = load_yaml(path)
    sections = ("data", "extra_data", "train")
    return path, resolve_config_paths(data, path.parent, sections)


def load_pretrain_config(path: str | Path | None, overrides: list[str] | None = None) -> PretrainConfig:
    from pydantic import ValidationError

    from vgmvs.config import apply_overrides

    path, data = _load_by_name_or_file(path)
    data = apply_overrides(data, overrides or [])
    try:
        return PretrainConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(str(path or "<defaults>"), "", err)) from None


def dump(cfg: PretrainConfig) -> str:
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)


# ---------------------------------------------------------------------------------------------- task scenes
class SceneDataConfig(_Strict):
    """Views around each task scene's reference, rendered by the free-camera rig (``scene_data.py``)."""

    tasks: dict[str, str] = {"ram_insertion": "configs/ram_insertion_oracle.yaml"}  # task -> run config (scene, robot)
    seed: int = 0
    shards_per_task: int = Field(24, ge=1)
    views_per_shard: int = Field(500, ge=1)
    model_hw: tuple[int, int] = (128, 160)  # the estimator's input for the 240x320 camera (long_side 160)
    p_approach: float = Field(0.35, ge=0, le=1)  # share of approach views (the rest: local 6-DoF offsets)
    t_local_m: tuple[float, float] = (0.0002, 0.06)  # local translation magnitude, log-uniform
    r_local_deg: tuple[float, float] = (0.02, 10.0)  # local rotation angle, log-uniform
    forward_limit_m: float = Field(0.02, ge=0)  # local offsets beyond this toward the scene are flipped back
    t_approach_m: tuple[float, float] = (0.02, 0.32)  # approach distance, log-uniform (large starts: 15-30 cm)
    r_approach_deg: tuple[float, float] = (0.1, 32.0)  # rotation after look-at, log-uniform (large: 15-30 deg)
    min_camera_height_m: float = 0.0  # views with the camera below this world z are redrawn
    p_orbit: float = Field(0.0, ge=0, le=1)  # share of orbit views (tilt about a pivot on the optical axis)
    t_orbit_m: tuple[float, float] = (0.0003, 0.03)  # how far an orbit moves the camera, log-uniform
    r_orbit_deg: tuple[float, float] = (0.02, 1.0)  # extra rotation after the orbit, log-uniform
    store_depth: bool = False  # also store each view's depth (float16, metres) for train.depth_weight


class ReferenceSpread(_Strict):
    """How far a drawn reference is from the task's own (``references.py``; ``scripts/heldout_bench.py`` draws its
    held-out references with it): the targets a user could teach in the task's workspace. Offsets are in the
    target TCP frame (x, y across the approach axis z)."""

    along_mm: float = Field(45.0, ge=0)  # the target moved along the TCP x axis (the slot, the holder), uniform ±
    across_mm: float = Field(25.0, ge=0)  # and along its y axis, uniform ±
    p_other_part: float = Field(0.25, ge=0, le=1)  # look at another body of the scene (a second slot, a port)
    other_part_max_m: float = Field(0.15, gt=0)  # bodies farther than this from the task's look-at are not drawn
    standoff: tuple[float, float] = (0.5, 2.0)  # camera distance to the look-at point, x the task's, log-uniform
    yaw_deg: float = Field(180.0, ge=0, le=180)  # turn about the approach axis through the look-at point, uniform ±
    tilt_deg: float = Field(15.0, ge=0, le=60)  # tilt about an axis across it, uniform in [0, tilt_deg]


class StandInTrainConfig(_Strict):
    """Training of the task-scene stand-in (``scene_train.py``): all parameters, relative point loss."""

    init: str | None = "models/vggt_omega_small_sim/model.safetensors"  # start weights (None: random init)
    preset: str = "vggt_omega_small"
    seed: int = 0
    batch_size: int = Field(24, ge=1)
    lr: float = Field(3e-4, gt=0)
    weight_decay: float = Field(0.01, ge=0)
    warmup_steps: int = Field(100, ge=0)
    time_budget_min: float = Field(60.0, gt=0)  # cosine schedule and ε annealing run over this much wall time
    lr_schedule: Literal["cosine", "constant"] = "cosine"  # after the warmup: cosine to 0 over the budget, or flat
    grad_clip: float | None = Field(1.0, gt=0)  # max gradient norm of the trained parameters (None: no clipping)
    # what the stand-in learns to read. "pose": T_c_c0 from the camera head (scene_loss.stand_in_loss, all
    # parameters). "correspondences": where each of the anchor's patches is in the current view, from a
    # correspondence head on the aggregator's patch tokens (vgmvs_vggt/correspondence.py; the pose is PnP on
    # the anchor's depth, metric): the aggregator (lr) and the head (head_lr) are trained, the camera head is
    # not; the anchor (the task's reference) is always frame 0, so p_swap must be 0 (correspondence_train.py)
    objective: Literal["pose", "correspondences"] = "pose"
    head_lr: float = Field(1e-3, gt=0)  # correspondences: the correspondence head's peak learning rate
    # correspondences: each sample's flow error relative to its mean true flow over its visible points (px) + ε,
    # ε annealed log-linearly start -> end over anneal_fraction like eps_point_mm; None: the plain Huber term
    eps_flow_px: tuple[PositiveFloat, PositiveFloat] | None = (30.0, 0.2)
    huber_px: float = Field(2.0, gt=0)  # correspondences: the Huber loss's delta (px at the model input)
    ce_weight: float = Field(0.5, ge=0)  # correspondences: cross-entropy of the correlation vs the label's patch
    photometric_jitter: bool = True  # independent brightness / contrast changes of both images
    p_identity: float = Field(0.05, ge=0, le=1)  # current = reference, label identity
    p_swap: float = Field(0.5, ge=0, le=1)  # current first: trains f(I, I0) for symmetric inference
    p_rotation: float = Field(0.0, ge=0, le=1)  # synthetic pure rotations of the reference (rotation_views.py)
    r_rotation_deg: tuple[float, float] = (0.02, 20.0)  # their angle, log-uniform
    eps_point_mm: tuple[float, float] = (20.0, 0.3)  # ε of the point term, annealed log-linearly start -> end
    eps_rot_deg: tuple[float, float] = (3.0, 0.3)  # ε of the rotation term
    anneal_fraction: float = Field(0.7, gt=0, le=1)  # share of the budget over which ε anneals
    rot_weight: float = Field(0.5, ge=0)
    qnorm_weight: float = Field(0.1, ge=0)
    points: int = Field(256, ge=1)  # reference scene points in the point term
    p_occluder: float = Field(0.2, ge=0, le=1)  # random flat boxes pasted into the current image
    # weight of the dense auxiliary loss (scene_loss.depth_loss): the VGGT-Ω depth head trained on the views'
    # rendered depth (data.store_depth), dropped at servo time. 0: off, the pose-only forward
    depth_weight: float = Field(0.0, ge=0)
    # share of the view draws given to a named view set (of extra_data / extra_views), e.g. {dagger: 0.3}: the
    # rest go uniformly to the other views. Empty: every view equally likely, whatever set it came from
    view_weights: dict[str, float] = {}
    checkpoint_minutes: float = Field(3.0, gt=0)
    eval_minutes: float = Field(6.0, gt=0)
    eval_views: int = Field(1000, ge=1)
    threads: int | None = Field(2, ge=1)
    backend: Literal["auto", "gloo", "nccl"] = "auto"  # torchrun process group (auto: nccl on CUDA, else gloo)
    # where the optimiser runs: "cpu" (the default: every shipped stage's figures are CPU runs), "cuda",
    # "cuda:N", or "auto" (cuda when torch sees one). Batches are drawn and augmented on the CPU either way
    device: str = Field("cpu", pattern=r"^(cpu|auto|cuda(:\d+)?)$")

    @model_validator(mode="after")
    def _objective_fits(self) -> StandInTrainConfig:
        problem = objective_problem(self)
        if problem:
            raise ValueError(problem)
        return self


def objective_problem(tc: StandInTrainConfig) -> str | None:
    """Why ``tc``'s other fields do not fit its objective (one line), or None."""
    if tc.objective != "correspondences":
        return None
    if tc.p_swap > 0:
        return (f"p_swap {tc.p_swap:g}: the correspondences objective reads the current view against the anchor, "
                "always frame 0; set p_swap: 0")
    if tc.depth_weight > 0:
        return f"depth_weight {tc.depth_weight:g}: the correspondences objective has no depth term; set it to 0"
    return None


class StandInConfig(_Strict):
    data: SceneDataConfig = SceneDataConfig()
    val_shards_per_task: int = Field(2, ge=1)  # held-out views: the same sampler with seed + 1_000_003
    # more training view sets with their own sampler settings (e.g. dense near-goal orbits), rendered into
    # data/<name>/<task>/ for the same tasks and added to the training views
    extra_data: dict[str, SceneDataConfig] = {}
    # on-loop view sets (dagger.py), made by `vgmvs pretrain scene-dagger` into data/<name>/<task>/ and added
    # to the training views as they are (they depend on the model that drove the loop, so nothing renders them here)
    extra_views: list[str] = []
    train: StandInTrainConfig = StandInTrainConfig()

    @model_validator(mode="after")
    def _extra_sets_share_the_input_size_and_depth(self) -> StandInConfig:
        # every view set is stacked into the same batches: an extra set takes the main set's size unless it
        # names one, and a different one is an error here rather than a shape error an hour into training
        for name, extra in self.extra_data.items():
            if "store_depth" not in extra.model_fields_set:  # depth labels too, unless a set says otherwise
                extra.store_depth = self.data.store_depth
            if "model_hw" not in extra.model_fields_set:
                extra.model_hw = self.data.model_hw
            elif tuple(extra.model_hw) != tuple(self.data.model_hw):
                raise ValueError(f"extra_data.{name}.model_hw {list(extra.model_hw)} differs from data.model_hw "
                                 f"{list(self.data.model_hw)}; all view sets are trained at one input size")
        return self

    @model_validator(mode="after")
    def _weights_name_view_sets(self) -> StandInConfig:
        sets = set(self.extra_data) | set(self.extra_views)
        for name, w in self.train.view_weights.items():
            if name not in sets:
                raise ValueError(f"train.view_weights: {name!r} is not a view set of extra_data or extra_views "
                                 f"({', '.join(sorted(sets)) or 'none'})")
            if not 0 < w < 1:
                raise ValueError(f"train.view_weights.{name}: {w:g} is not a share in (0, 1)")
        if sum(self.train.view_weights.values()) >= 1:
            raise ValueError("train.view_weights: the shares sum to 1 or more; leave the other views a share")
        return self


def load_stand_in_config(path: str | Path | None, overrides: list[str] | None = None) -> StandInConfig:
    from pydantic import ValidationError

    from vgmvs.config import apply_overrides

    path, data = _load_by_name_or_file(path)
    data = apply_overrides(data, overrides or [])
    try:
        return StandInConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(str(path or "<defaults>"), "", err)) from None
