"""The component kinds a servo run is made of. Plugins subclass these.

A camera is a component of its own, nested in a robot section (``robot: {type: franka, camera: {type:
realsense}}``) so that any arm composes with any camera; simulated robots render their own images.

Every component is built from its validated pydantic config: ``Cls(config)``; controllers also receive the
hand–eye transform and the control period: ``Cls(config, T_e_c=..., dt=...)``. Heavy imports (torch,
pybullet, cv2) belong inside the component, not at module level.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from vgmvs.types import Estimate, Frame, RelativePose, RunResult, StepRecord

if TYPE_CHECKING:
    from vgmvs.dataset import SceneDataset


class Estimator(abc.ABC):
    """Maps the current image (and the reference image) to an estimate: a RelativePose or PointFeatures."""

    name: ClassVar[str] = "estimator"

    @abc.abstractmethod
    def set_reference(self, frame: Frame) -> None:
        """Store the reference (target) frame; precompute whatever does not depend on the current image."""

    @abc.abstractmethod
    def estimate(self, frame: Frame) -> Estimate:
        """Estimate for the current frame. Raises vgmvs.types.EstimationError when it cannot."""

    def close(self) -> None:  # noqa: B027 - optional hook, default does nothing
        """Release resources (models, threads)."""


class MetricAdapter(abc.ABC):
    """Turns an up-to-scale RelativePose into a metric one (paper Secs. III-C, III-D).

    ``attach`` is called once with the estimator before the run (a fine-tuned camera head is swapped in
    there); ``apply`` maps each estimate. ``T_e_c`` is a learned hand–eye transform, or None to keep the
    robot's calibrated one.
    """

    name: ClassVar[str] = "adapter"
    T_e_c: np.ndarray | None = None

    def attach(self, estimator: Estimator) -> None:  # noqa: B027 - optional hook
        """Modify the estimator in place if the adapter needs to (default: nothing)."""

    @abc.abstractmethod
    def apply(self, estimate: RelativePose) -> RelativePose:
        """Metric estimate from a raw one."""

    def fit(self, estimator: Estimator, dataset: SceneDataset, T_e_c: np.ndarray) -> dict[str, Any]:
        """Fit from a collected dataset; return a JSON-friendly report. Not every adapter can fit in-process."""
        raise NotImplementedError(f"{type(self).__name__} cannot be fitted with `fit`; see its documentation")

    def save(self, path: str | Path) -> None:
        raise NotImplementedError(f"{type(self).__name__} has no save()")


class Controller(abc.ABC):
    """Control law: estimate -> end-effector increment T_e_e0 for this tick (never sees images)."""

    name: ClassVar[str] = "controller"

    def __init__(self, config: Any, *, T_e_c: np.ndarray, dt: float) -> None:
        self.config = config
        self.T_e_c = np.asarray(T_e_c, dtype=np.float64)  # camera in end-effector (hand–eye)
        self.dt = float(dt)  # control period (s)

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget internal state (filters, adaptive gains) before a new trial."""

    @abc.abstractmethod
    def increment(self, estimate: Estimate) -> np.ndarray:
        """(4, 4) T_e_e0: where the end-effector should go, expressed in the current end-effector frame."""


class Camera(abc.ABC):
    """A wrist camera: ``start`` once, then ``capture`` the newest frame as often as the loop ticks.

    Frames carry uint8 RGB, K, the lens distortion (``Frame.dist``), optional metric depth and a timestamp on
    the robot's clock: the robot that owns the camera calls ``bind_clock`` with its ``time`` before ``start``.
    """

    name: ClassVar[str] = "camera"

    def bind_clock(self, clock: Callable[[], float]) -> None:  # noqa: B027 - optional hook
        """Use ``clock()`` (seconds, the robot's clock) for Frame.timestamp (default: keep the camera's own)."""

    @abc.abstractmethod
    def start(self) -> None:
        """Open the device and begin streaming (settle and lock exposure / white balance where it can)."""

    @abc.abstractmethod
    def capture(self) -> Frame:
        """The newest frame; waits at most one frame period plus a timeout, then raises RobotError
        (reason="camera")."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Stop streaming and release the device."""


class Robot(abc.ABC):
    """A robot with a wrist camera and a Cartesian motion interface.

    Time is the robot's: ``time()`` is simulated seconds for a simulator, wall seconds for hardware.
    """

    name: ClassVar[str] = "robot"

    @property
    @abc.abstractmethod
    def T_e_c(self) -> np.ndarray:
        """Nominal (calibrated) camera pose in the end-effector frame."""

    @abc.abstractmethod
    def ee_pose(self) -> np.ndarray:
        """Current TCP pose T_w_e."""

    @abc.abstractmethod
    def command(self, T_w_e_goal: np.ndarray) -> None:
        """Start moving the TCP toward T_w_e_goal and return at once (non-blocking).

        Raises RobotError(reason="unreachable" | "workspace" | "joint_limit") when the goal cannot be taken.
        """

    @abc.abstractmethod
    def advance(self, dt: float) -> None:
        """Let dt seconds pass while tracking the latest goal. Raises RobotError(reason="collision")."""

    @abc.abstractmethod
    def capture(self) -> Frame:
        """Image of the wrist camera now (does not wait for the motion to finish)."""

    @abc.abstractmethod
    def time(self) -> float:
        """Seconds on the robot's clock (the clock of Frame.timestamp)."""

    @abc.abstractmethod
    def reset(self, T_w_e: np.ndarray) -> None:
        """Place the TCP at T_w_e at rest (a simulator teleports; hardware moves there and waits)."""

    def check_start(self, T_w_e: np.ndarray, look_at_w: np.ndarray | None = None) -> str | None:
        """Why a trial cannot start with the TCP at rest at T_w_e ("unreachable", "collision", "not_visible"
        for a look-at point outside the image, ...), or None when it can. The start-pose sampler redraws on a
        reason. Default: every pose is fine."""
        return None

    def true_T_w_c(self) -> np.ndarray | None:
        """Ground-truth camera pose, when the robot can know it (simulation)."""
        return None

    def wrench(self) -> np.ndarray:
        """Wrist force/torque (6,): Fx, Fy, Fz (N) and tx, ty, tz (N m, about the TCP) that the environment
        exerts on the tool, in the TCP frame, gravity compensated (the reading with no contact subtracted).
        Used by the force-guided task (vgmvs.force_task). Default: no sensor."""
        raise NotImplementedError(f"robot {self.name!r} has no wrist force/torque reading; the force-guided task "
                                  "needs one (a PyBullet arm in a contact scene, scenes/*_contact.yaml)")

    def stop(self) -> None:  # noqa: B027 - optional hook, default does nothing
        """Halt the arm now and hold the current pose (hardware: the vendor's stop). Called on every abnormal end
        of a trial (a safety violation, an exception, Ctrl-C); must not raise when already stopped. Default:
        nothing, right for a simulator that moves only inside ``advance()``."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Disconnect."""


class Scene(abc.ABC):
    """The task world: target pose, reference image, disturbances and the task motion with its check."""

    name: ClassVar[str] = "scene"

    def build(self, robot: Robot) -> None:  # noqa: B027 - optional hook
        """Create the scene's bodies in the robot's world (simulators); called once before anything else."""

    @abc.abstractmethod
    def target_ee_pose(self) -> np.ndarray:
        """T_w_e0: the TCP pose at which the reference image is taken."""

    def reference_frame(self) -> Frame | None:
        """A stored reference image (a taught target), or None to capture one at the target pose (default)."""
        return None

    def look_at_point(self) -> np.ndarray:
        """World point the camera looks at from the target pose (used to sample start poses)."""
        raise NotImplementedError(f"{type(self).__name__} defines no look-at point")

    def apply_disturbance(self, setting: str, rng: np.random.Generator) -> None:
        """Apply an evaluation setting after the reference is captured ("none", "occlusion_25", ...)."""
        if setting != "none":
            raise ValueError(f"scene {type(self).__name__} does not support setting {setting!r}")

    def target_moved(self) -> np.ndarray | None:
        """T_w_e0 after a dynamic disturbance moved the target (ground truth for errors), else None."""
        return None

    def run_task(self, robot: Robot, T_w_e_start: np.ndarray) -> bool | None:
        """Execute the predefined task motion from the converged pose; True/False, or None if no check."""
        return None


class RunObserver:
    """Receives the run as it happens (rerun recording, live plots). All methods are optional."""

    def on_reference(self, frame: Frame, T_w_e0: np.ndarray) -> None:
        pass

    def on_step(self, record: StepRecord, frame: Frame | None, estimate: Estimate | None) -> None:
        pass

    def on_end(self, result: RunResult) -> None:
        pass
