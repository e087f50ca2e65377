"""A free-camera rig in a task scene: the wrist view rendered without the arm, the tool composited in.

Everything the wrist camera sees of the robot (fingers, the held part) is rigid in the camera frame, so its
image never changes. The rig renders it once — at the scene's target, with a segmentation mask — and then
moves the arm and the held parts out of the world. Each training view is then one render of the static scene
from a free camera pose plus a z-test against the stored tool layer: no IK, no physics, and the same camera,
renderer and resize as the servo loop, so training sees what servoing sees.

What the layer does not reproduce: the tool's shading under a changed camera orientation (TinyRenderer lights
from a fixed world direction; the tool is shaded as at the target) — a few grey levels on the fingers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

FAR_AWAY = [0.0, 0.0, -100.0]  # where the arm and the held parts go: outside every view frustum


@dataclass
class ToolLayer:
    """The tool as the camera sees it: colour, z-depth and which pixels it covers (render resolution)."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float64 m
    mask: np.ndarray  # (H, W) bool


class TaskSceneRig:
    """``TaskSceneRig(run_config)``: renders ``(rgb, depth)`` of the task scene from any camera pose ``T_w_c``.

    ``run_config`` is a run YAML (its ``scene`` and ``robot`` sections are used) or a parsed RunConfig.
    ``T_w_c0`` is the true camera pose at the scene's target (the reference), ``K`` the camera intrinsics,
    ``look_at`` the scene's look-at point, ``T_e_c`` the camera mount (true).
    """

    def __init__(self, run_config, overrides: list[str] | None = None) -> None:
        from vgmvs.config import RunConfig, load_run_config, resolve_component
        from vgmvs.plugins import default_registry

        cfg = run_config if isinstance(run_config, RunConfig) else load_run_config(Path(run_config), overrides)
        registry = default_registry()
        robot_part = resolve_component("robot", cfg.robot, registry, "<rig>")
        scene_part = resolve_component("scene", cfg.scene, registry, "<rig>")
        self.robot = robot_part.entry.cls(robot_part.config)
        self.scene = scene_part.entry.cls(scene_part.config)
        self.scene.build(self.robot)
        self._p = self.robot._p
        self.client = self.robot.client
        self.camera = self.robot.camera
        self.K = self.camera.K.copy()
        self.T_e_c = self.robot.T_e_c_true.copy()
        T_w_e0 = self.scene.target_ee_pose()
        self.robot.reset(T_w_e0)
        self.T_w_c0 = T_w_e0 @ self.T_e_c
        self.look_at = np.asarray(self.scene.look_at_point(), dtype=np.float64)
        self.tool = self._capture_tool_layer()
        self._remove_arm()

    def _tool_bodies(self) -> set[int]:
        return {self.robot.body, *(b for b, _ in self.robot._attached)}

    def _capture_tool_layer(self) -> ToolLayer:
        rgb, depth, seg = self.camera.render_raw(self.T_w_c0, segmentation=True)
        body = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)  # PyBullet packs (link << 24) | body
        mask = np.isin(body, list(self._tool_bodies()))
        return ToolLayer(rgb=rgb.copy(), depth=depth.copy(), mask=mask)

    def _remove_arm(self) -> None:
        p = self._p
        for body in self._tool_bodies():
            p.resetBasePositionAndOrientation(body, FAR_AWAY, [0, 0, 0, 1], physicsClientId=self.client)

    def render(self, T_w_c: np.ndarray, tool: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(rgb (h, w, 3) uint8, z-depth (h, w) m) at the camera's output size, as ``robot.capture`` gives."""
        rgb, depth, _ = self.camera.render_raw(T_w_c)
        return self.composite(rgb, depth) if tool else self._downsample(rgb, depth)

    def composite(self, rgb: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The tool layer over a scene-only image at the render resolution (z-test), then the camera's
        supersampling."""
        L = self.tool
        front = L.mask & (L.depth < depth)
        return self._downsample(np.where(front[..., None], L.rgb, rgb), np.where(front, L.depth, depth))

    def _downsample(self, rgb: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from vgmvs_pybullet.camera import _area_downsample

        k = self.camera.config.supersample
        rgb = np.clip(np.rint(_area_downsample(rgb.astype(np.float32), k)), 0, 255).astype(np.uint8)
        return rgb, _area_downsample(depth, k)

    def close(self) -> None:
        self.robot.close()
