"""Small synthetic scene datasets for the adapter tests (written with DatasetWriter, no simulator)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vgmvs import se3
from vgmvs.dataset import DatasetWriter

T_E_C_NOMINAL = se3.make(se3.rotvec_to_matrix([0.0, 0.0, np.pi / 2]), [0.0, 0.05, 0.08])
T_W_E0 = se3.make(se3.rotvec_to_matrix([np.pi, 0.0, 0.0]), [0.5, 0.0, 0.3])


def random_poses(n: int, rng: np.random.Generator, t_max: float = 0.05, r_max_deg: float = 5.0) -> np.ndarray:
    """n TCP poses around T_W_E0 (frame 0 is T_W_E0 itself)."""
    poses = [T_W_E0.copy()]
    for _ in range(n - 1):
        t = rng.uniform(-t_max, t_max, 3)
        w = np.radians(rng.uniform(-r_max_deg, r_max_deg, 3))
        poses.append(T_W_E0 @ se3.make(se3.rotvec_to_matrix(w), t))
    return np.array(poses)


def write_dataset(path: Path, n: int = 40, *, seed: int = 0, hw: tuple[int, int] = (16, 16),
                  T_e_c_true: np.ndarray | None = None, poses: np.ndarray | None = None) -> Path:
    """A dataset of n random images; rows carry the true camera pose T_w_c = T_w_e @ T_e_c_true."""
    rng = np.random.default_rng(seed)
    T_e_c_true = T_E_C_NOMINAL if T_e_c_true is None else T_e_c_true
    poses = random_poses(n, rng) if poses is None else poses
    h, w = hw
    K = np.array([[20.0, 0, w / 2 - 0.5], [0, 20.0, h / 2 - 0.5], [0, 0, 1]])
    meta = {"K": K, "image_hw": [h, w], "T_e_c": T_E_C_NOMINAL, "T_w_e0": T_W_E0, "reference_index": 0,
            "T_e_c_true": T_e_c_true, "source": "synthetic test dataset"}
    with DatasetWriter(path, meta) as wr:
        for i, T in enumerate(poses):
            img = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
            wr.append(img, 0.01 * i, T, T_w_c=T @ T_e_c_true)
    return path


def collect_kinematic(path: Path, n: int = 60, *, mount_error_deg=(0.0, 0.0, 0.0), seed: int = 0,
                      t_max: float = 0.05, r_max_deg: float = 5.0) -> Path:
    """A dataset recorded with the reference plugin's kinematic robot around the kinematic scene's target
    (blank images: only the oracle can use it). Frame 0 is the reference at the target."""
    from vgmvs_reference import KinematicRobot, KinematicRobotConfig, KinematicScene, KinematicSceneConfig

    robot = KinematicRobot(KinematicRobotConfig(mount_error_deg=mount_error_deg))
    scene = KinematicScene(KinematicSceneConfig())
    scene.build(robot)
    T_w_e0 = scene.target_ee_pose()
    rng = np.random.default_rng(seed)
    meta = {"K": robot.capture().K, "image_hw": list(robot.config.image_hw), "T_e_c": robot.T_e_c,
            "T_w_e0": T_w_e0, "reference_index": 0, "source": "kinematic robot, test"}
    with DatasetWriter(path, meta) as wr:
        for i in range(n):
            dT = np.eye(4) if i == 0 else se3.make(
                se3.rotvec_to_matrix(np.radians(rng.uniform(-r_max_deg, r_max_deg, 3))), rng.uniform(-t_max, t_max, 3))
            robot.reset(T_w_e0 @ dT)
            frame = robot.capture()
            wr.append(frame.rgb, 0.01 * i, robot.ee_pose(), T_w_c=frame.T_w_c)
    return path


def adapt_cli(argv: list[str]) -> int:
    """`vgmvs adapt ...` through its own parser (independent of other plugins' subcommands)."""
    import argparse

    from vgmvs.commands import adapt

    parser = argparse.ArgumentParser(prog="vgmvs")
    adapt.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


def finetune_config(path: Path, *, augment: dict | None = None, **train) -> Path:
    """A tiny fine-tuning config: vggt_omega_tiny with random weights on CPU, a few short epochs."""
    import yaml

    t = {"epochs": 2, "batch_size": 4, "steps_per_epoch": 2, "warmup_epochs": 1, "lr": 1e-3, "val_fraction": 0.25,
         "val_block": 3, "progress": False, "threads": 1, **train}
    cfg = {"estimator": {"type": "vggt_omega", "preset": "vggt_omega_tiny", "allow_random_weights": True,
                         "device": "cpu", "threads": 1},
           "adapter": {"type": "finetune", "train": t, **({"augment": augment} if augment is not None else {})}}
    path.write_text(yaml.safe_dump(cfg))
    return path


def read_head(path: Path) -> dict:
    from safetensors.torch import load_file

    return load_file(str(path))


def held_out_t_error_mm(estimator, adapter, data: Path, val_fraction: float = 0.25, val_block: int = 3) -> float:
    """Mean translation error (mm, TCP frame) of the adapted estimator on the dataset's held-out images, as the
    fine-tune's validation computes it (the same split)."""
    from vgmvs_adapters.pairs import dataset_frame, split_indices

    from vgmvs.dataset import SceneDataset

    ds = SceneDataset(data)
    split = split_indices(len(ds), ds.reference_index, val_fraction, val_block, 0)
    estimator.set_reference(dataset_frame(ds, ds.reference_index))
    errs = []
    for i in split.val:
        r = adapter.apply(estimator.estimate(dataset_frame(ds, int(i))))
        assert r.metric
        T_e_e0 = adapter.T_e_c @ r.T_c_c0 @ se3.inv(adapter.T_e_c)
        errs.append(np.linalg.norm(T_e_e0[:3, 3] - ds.label_T_ei_e0(int(i))[:3, 3]) * 1000)
    return float(np.mean(errs))
