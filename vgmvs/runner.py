"""One servo trial from a RunConfig: build the components, capture the reference, perturb, servo, do the task."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vgmvs.config import RunConfig, resolve_run_config
from vgmvs.interfaces import Controller, Estimator, MetricAdapter, Robot, RunObserver, Scene
from vgmvs.loop import result_from_records, servo
from vgmvs.perturbation import sample_start_ee
from vgmvs.plugins import Registry, default_registry
from vgmvs.safety import SafeRobot, SafetyViolation, check_loop_limits
from vgmvs.types import REASONS, Frame, RobotError, RunResult


@dataclass
class Components:
    scene: Scene
    robot: Robot
    estimator: Estimator
    adapter: MetricAdapter | None
    controller_entry: Any  # the controller is built per trial, once the hand–eye is known
    controller_config: Any

    def close(self) -> None:
        self.estimator.close()
        self.robot.close()


def build_components(cfg: RunConfig, registry: Registry | None = None, source: str = "<config>") -> Components:
    """Validate every section and construct scene, robot, estimator and adapter (in that order)."""
    registry = registry or default_registry()
    resolved = resolve_run_config(cfg, registry, source)
    robot = resolved["robot"].entry.cls(resolved["robot"].config)
    scene = resolved["scene"].entry.cls(resolved["scene"].config)
    scene.build(robot)
    estimator = resolved["estimator"].entry.cls(resolved["estimator"].config)
    adapter = None
    if "adapter" in resolved:
        adapter = resolved["adapter"].entry.cls(resolved["adapter"].config)
        adapter.attach(estimator)
    return Components(scene, robot, estimator, adapter, resolved["controller"].entry, resolved["controller"].config)


def build_world(robot_section: Any, scene_section: Any | None, source: str = "<config>",
                registry: Registry | None = None) -> tuple[Robot, Scene | None]:
    """The robot, and the scene built around it when there is a scene section (teach, calibrate: on hardware the
    world is real and there is none). Both are validated before the robot connects; a scene that fails to build
    closes the robot."""
    from vgmvs.config import resolve_component

    registry = registry or default_registry()
    robot_r = resolve_component("robot", robot_section, registry, source)
    scene_r = resolve_component("scene", scene_section, registry, source) if scene_section is not None else None
    robot = robot_r.entry.cls(robot_r.config)
    if scene_r is None:
        return robot, None
    try:
        scene = scene_r.entry.cls(scene_r.config)
        scene.build(robot)
    except BaseException:
        robot.close()
        raise
    return robot, scene


def make_observers(cfg: RunConfig, run_name: str = "vgmvs run", *,
                   T_e_c: np.ndarray | None = None) -> list[RunObserver]:
    """Observers requested by the ``record`` section. rerun is imported only when recording is on.

    ``T_e_c`` (the robot's hand–eye) places the recorded camera when frames carry no ground-truth pose.
    """
    if not (cfg.record.rerun or cfg.record.rerun_live):
        return []
    from vgmvs.recording import RerunRecorder

    return [RerunRecorder.from_config(cfg.record, run_name=run_name, T_e_c=T_e_c, dt=1.0 / cfg.loop.rate_hz)]


def capture_reference(parts: Components) -> tuple[Frame, np.ndarray]:
    """Put the robot at the scene's target, capture the reference image, hand it to the estimator. A scene with a
    stored reference (a taught target) hands over that one instead, and the robot does not move."""
    T_w_e0 = parts.scene.target_ee_pose()
    reference = parts.scene.reference_frame()
    if reference is None:
        parts.robot.reset(T_w_e0)
        reference = parts.robot.capture()
    parts.estimator.set_reference(reference)
    return reference, T_w_e0


def run_trial(cfg: RunConfig, parts: Components, observers: list[RunObserver] | None = None,
              reference: tuple[Frame, np.ndarray] | None = None,
              echo: Callable[[str], None] | None = None) -> RunResult:
    """Reference, disturbance, start pose, closed loop, task motion. ``reference`` reuses a captured one.

    From the start pose on, the robot runs behind the safety layer (``cfg.safety``, vgmvs/safety.py); ``echo``
    gets its dry-run lines. A dry run does no task motion."""
    observers = observers or []
    wall_start = time.perf_counter()
    check_loop_limits(cfg.safety, cfg.loop)
    frame0, T_w_e0 = reference or capture_reference(parts)
    if reference is not None:
        parts.estimator.set_reference(frame0)
    for obs in observers:
        obs.on_reference(frame0, T_w_e0)
    robot = SafeRobot(parts.robot, cfg.safety, T_w_e0, echo=echo)
    rng = np.random.default_rng(cfg.trial.seed)
    parts.scene.apply_disturbance(cfg.trial.setting, rng)
    look_at = parts.scene.look_at_point()
    T_w_e_start = sample_start_ee(T_w_e0, robot.T_e_c, look_at, cfg.trial.perturbation, rng,
                                  feasible=lambda T: robot.check_start(T, look_at))
    loop_info: dict[str, Any] = {}
    try:
        robot.reset(T_w_e_start)
    except SafetyViolation as exc:  # the start itself is outside the limits: no loop
        reason, records = exc.describe(), []
    except RobotError as exc:  # the arm refused the move to the start (a vendor reflex, a simulated IK): no loop
        reason, records = (exc.reason if exc.reason in REASONS else "robot_error"), []
        print(f"error: the move to the start failed: {exc.describe()}", file=sys.stderr)
    else:
        reason, records = None, None

    learned = parts.adapter.T_e_c if parts.adapter is not None else None
    T_e_c = learned if learned is not None else parts.robot.T_e_c
    controller: Controller = parts.controller_entry.cls(parts.controller_config, T_e_c=T_e_c,
                                                        dt=1.0 / cfg.loop.rate_hz)
    controller.reset()

    def truth() -> np.ndarray:
        moved = parts.scene.target_moved()
        return T_w_e0 if moved is None else moved

    t0 = robot.time()
    if reason is None:
        blank = _skips_images(parts, observers)
        if blank:
            parts.robot.render_images = False
        try:
            reason, records = servo(robot, parts.estimator, controller, cfg.loop, adapter=parts.adapter,
                                    T_w_e0_true=truth, observers=observers, info=loop_info)
        finally:
            if blank:
                parts.robot.render_images = True
    if cfg.loop.settle_s > 0 and reason == "converged":
        reason = _guarded(robot, lambda: robot.advance(cfg.loop.settle_s)) or reason
    T_w_e_final = robot.ee_pose()
    sim_time = robot.time() - t0
    success = False if _has_task(parts.scene) else None
    if reason == "converged" and cfg.safety.dry_run:
        success = None  # a dry run never moves, so no task motion either
    elif reason == "converged":
        outcome: list[bool | None] = []
        # a stop in the task motion (a safety violation, Ctrl-C) is the trial's reason, as in the settling
        reason = _guarded(robot, lambda: outcome.append(parts.scene.run_task(robot, T_w_e_final))) or reason
        success = outcome[0] if outcome else False
        if robot.violation is not None:  # the task motion broke a limit (a task may catch the RobotError itself)
            reason, success = robot.violation, False
    result = result_from_records(reason, records, T_w_e_final=T_w_e_final, T_w_e0=truth(), success=success,
                                 wall_time_s=time.perf_counter() - wall_start, sim_time_s=sim_time)
    result.info["start_e_t_mm"] = records[0].e_t_mm if records else None
    result.info["start_e_R_deg"] = records[0].e_R_deg if records else None
    result.info.update(loop_info)
    # rounded: a reused robot's clock carries round-off that depends on its history (a resumed bench compares)
    result.info["safety"] = {"dry_run": cfg.safety.dry_run,
                             **{k: round(float(v), 6) if isinstance(v, float) else v for k, v in robot.stats.items()}}
    for obs in observers:
        obs.on_end(result)
    return result


def _skips_images(parts: Components, observers: list[RunObserver]) -> bool:
    """Whether the loop may capture frames without pixels: the estimator reads only the frames' poses (its class
    says ``reads_images = False``, as the oracle does), nothing records them, and the robot can leave the render
    out (a simulated arm's ``render_images``). Its estimates, and so the trial, are the same either way."""
    return (not observers and not getattr(parts.estimator, "reads_images", True)
            and hasattr(parts.robot, "render_images"))


def _guarded(robot: Robot, motion: Callable[[], Any]) -> str | None:
    """Run a motion after the loop (settling, the task); a safety violation there stops the arm and is returned
    as the trial's reason (None when it went through). Other refusals are the task's business."""
    try:
        motion()
    except SafetyViolation as exc:
        return exc.describe()
    except KeyboardInterrupt:
        robot.stop()
        return "interrupted"
    return None


def _has_task(scene: Scene) -> bool:
    """Whether the scene has a task motion (then a non-converged trial counts as a failed task): its ``has_task``
    when it says, else whether it overrides run_task."""
    has_task = getattr(scene, "has_task", None)
    return bool(has_task) if has_task is not None else type(scene).run_task is not Scene.run_task
