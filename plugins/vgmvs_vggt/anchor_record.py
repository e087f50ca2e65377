"""``vgmvs vggt anchor RUN_CONFIG --out FOLDER``: record a scene's anchor view the way a run records its reference.

The anchor of a stand-in is the view it was trained against: the run config's robot (its camera, its true
mount) at the scene's target, one capture, exactly what ``runner.capture_reference`` hands the estimator. The
image, the intrinsics, the model input size of the config's estimator and how it was made go into
``FOLDER/<name>.png`` and ``FOLDER/<name>.json`` (``anchor.py``); a camera that measures depth (simulated cameras
do) adds ``FOLDER/<name>.depth.npy``, which the correspondence reading needs (pixels at the camera's far plane
saw nothing and are stored as 0).
"""

from __future__ import annotations

import datetime
import sys
from pathlib import Path

from vgmvs.config import load_run_config, resolve_component
from vgmvs.plugins import default_registry

from .anchor import Anchor, write_anchor


def record_anchor(config_path: str | Path, out: str | Path, name: str | None = None,
                  overrides: list[str] | None = None) -> Path:
    """Capture the reference view of ``config_path``'s scene and robot; returns the anchor JSON's path."""
    from vgmvs.runner import build_world

    cfg = load_run_config(config_path, overrides)
    registry = default_registry()
    robot, scene = build_world(cfg.robot, cfg.scene, str(config_path), registry)
    try:
        T_w_e0 = scene.target_ee_pose()
        frame = scene.reference_frame()
        if frame is None:
            robot.reset(T_w_e0)
            frame = robot.capture()
        meta = {
            "scene": cfg.scene.model_dump().get("name") or cfg.scene.model_dump().get("path"),
            "T_w_e": T_w_e0,
            "T_e_c": robot.T_e_c,
            "T_e_c_true": getattr(robot, "T_e_c_true", None),  # simulation: the mount the image was rendered with
            "robot": cfg.robot.model_dump(mode="json", exclude_unset=True),
            "image_hw": list(frame.hw),
            "made_by": " ".join(["vgmvs vggt anchor", str(config_path), *(f"--set {o}" for o in overrides or [])]),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        }
        far = getattr(getattr(getattr(robot, "camera", None), "config", None), "far", None)
    finally:
        robot.close()
    input_hw = _model_input_hw(cfg, registry, str(config_path), frame.hw)
    name = name or str(meta["scene"] or "anchor").replace("/", "_").removesuffix(".yaml")
    anchor = Anchor(name=name, rgb=frame.rgb, K=frame.K, input_hw=input_hw, meta=meta,
                    depth=anchor_depth(frame.depth, far))
    return write_anchor(Path(out), anchor)


def anchor_depth(depth, far: float | None):
    """A capture's depth as the anchor stores it: float32 metres, 0 where there is no surface (NaN, not
    positive, or at the camera's far plane when it has one); None without depth."""
    import numpy as np

    if depth is None:
        return None
    d = np.asarray(depth, dtype=np.float32)
    ok = np.isfinite(d) & (d > 0)
    if far is not None:
        ok &= d < 0.99 * float(far)
    return np.where(ok, d, 0.0).astype(np.float32)


def _model_input_hw(cfg, registry, source: str, hw: tuple[int, int]) -> tuple[int, int] | None:
    """The size the config's estimator reads the anchor at (a VGGT-style estimator, built in plain mode: the
    anchor it would load is the one being recorded); None for other estimators."""
    if cfg.estimator.type not in ("vggt_omega", "vggt"):
        return None
    est_r = resolve_component("estimator", cfg.estimator, registry, source)
    estimator = est_r.entry.cls(est_r.config.model_copy(update={"anchored": False, "reading": "camera_head"}))
    try:
        return tuple(estimator.target_hw(hw))
    finally:
        estimator.close()


def main_record(args) -> int:
    from vgmvs.config import ConfigError

    try:
        path = record_anchor(args.config, args.out, args.name, args.set)
    except (ConfigError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0
