"""Test doubles for the IBVS tests: an estimator that projects fixed 3-D world points through the true camera."""

from __future__ import annotations

import numpy as np
from vgmvs_ibvs.interaction import normalize_pixels

from vgmvs import se3
from vgmvs.interfaces import Estimator
from vgmvs.types import EstimationError, Frame, PointFeatures


class SyntheticPoints(Estimator):
    """Projects world points P_w through Frame.T_w_c and Frame.K; exact depths (or none with give_depth=False)."""

    name = "synthetic_points"

    def __init__(self, P_w: np.ndarray, give_depth: bool = True) -> None:
        self.P_w = np.asarray(P_w, dtype=np.float64)
        self.give_depth = give_depth
        self._ref: tuple[np.ndarray, np.ndarray] | None = None

    def _observe(self, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
        P_c = (se3.inv(frame.T_w_c) @ np.c_[self.P_w, np.ones(len(self.P_w))].T).T[:, :3]
        if np.any(P_c[:, 2] <= 0):
            raise EstimationError("a point went behind the camera", reason="few_features")
        uv = (frame.K @ (P_c / P_c[:, 2:3]).T).T[:, :2]
        return normalize_pixels(uv, frame.K), P_c[:, 2]

    def set_reference(self, frame: Frame) -> None:
        self._ref = self._observe(frame)

    def estimate(self, frame: Frame) -> PointFeatures:
        s, Z = self._observe(frame)
        s_star, Z_star = self._ref
        return PointFeatures(s=s, s_star=s_star, Z=Z if self.give_depth else None,
                             Z_star=Z_star if self.give_depth else None)


def target_grid(T_w_c0: np.ndarray, distance: float = 0.15, half: float = 0.04, n: int = 3) -> np.ndarray:
    """(n*n, 3) world points on a plane ``distance`` in front of the camera c0, slightly non-planar."""
    g = np.linspace(-half, half, n)
    X, Y = np.meshgrid(g, g)
    Zc = distance + 0.01 * np.sin(7 * X) * np.cos(5 * Y)
    P_c0 = np.stack([X.ravel(), Y.ravel(), Zc.ravel(), np.ones(n * n)], axis=1)
    return (T_w_c0 @ P_c0.T).T[:, :3]


class PlaneRobot:
    """Factory for a kinematic robot whose wrist camera renders the textured plane (vgmvs_ibvs.synthetic)."""

    @staticmethod
    def make(hw=(240, 320), fx=300.0, tool_rows: tuple[int, int] | None = None, **robot_kw):
        """``tool_rows``: image rows (start, stop) covered by a textured 'held part' rigid with the camera."""
        from vgmvs_ibvs.synthetic import PlaneCamera, make_texture
        from vgmvs_reference import KinematicRobot, KinematicRobotConfig

        camera = PlaneCamera(hw, fx)
        tool = make_texture(512, seed=5)[: hw[0], : hw[1]] if tool_rows else None

        class _Robot(KinematicRobot):
            def capture(self) -> Frame:
                frame = camera.render(self.true_T_w_c(), timestamp=self.time())
                frame.T_w_e = self.ee_pose()
                if tool is not None:
                    r0, r1 = tool_rows
                    frame.rgb[r0:r1] = tool[r0:r1, : hw[1]]
                    frame.depth[r0:r1] = 0.05
                return frame

        return _Robot(KinematicRobotConfig(**robot_kw)), camera


def servo_on_plane(estimator, T_c0_c, controller_cfg, loop_cfg, height=0.2, tool_rows=None):
    """Reference 0.2 m above the plane, start displaced by T_c0_c (camera frame); returns (reason, records, T_c0_c)."""
    from vgmvs_ibvs.controller import IbvsController
    from vgmvs_ibvs.synthetic import looking_down

    from vgmvs.loop import servo

    robot, _ = PlaneRobot.make(tool_rows=tool_rows)
    T_w_c0 = looking_down(height)
    T_w_e0 = T_w_c0 @ se3.inv(robot.T_e_c)
    robot.reset(T_w_e0)
    estimator.set_reference(robot.capture())
    robot.reset(T_w_c0 @ T_c0_c @ se3.inv(robot.T_e_c))
    ctrl = IbvsController(controller_cfg, T_e_c=robot.T_e_c, dt=1.0 / loop_cfg.rate_hz)
    reason, records = servo(robot, estimator, ctrl, loop_cfg, T_w_e0_true=T_w_e0)
    return reason, records, se3.inv(T_w_c0) @ robot.true_T_w_c()
