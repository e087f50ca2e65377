"""The closed servo loop (DESIGN.md "The loop"; paper eqs. eq:relative_pose, eq:cam_to_ee, eq:command).

Stopping rule: the paper's (converged at the first tick whose increment is below tau_t / tau_R) by default;
``LoopConfig.converge_ticks`` and the confidence gates make it a premature-convergence guard (docs/loop.md).

Failures are data: an estimator that cannot estimate, a command the robot refuses, a collision, a safety
violation (vgmvs/safety.py), a crash, Ctrl-C or the timeout end the trial with a reason instead of raising, and
every end but convergence stops the arm.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from vgmvs import se3
from vgmvs.config import ConfigError, LoopConfig
from vgmvs.interfaces import Controller, Estimator, MetricAdapter, Robot, RunObserver
from vgmvs.safety import SafetyViolation
from vgmvs.types import EstimationError, FrameError, RelativePose, RobotError, RunResult, StepRecord


def pose_error(T_w_e: np.ndarray, T_w_e0: np.ndarray) -> tuple[float, float]:
    """(translation mm, rotation deg) of the TCP T_w_e against the target T_w_e0."""
    T_e0_e = se3.inv(T_w_e0) @ T_w_e
    return se3.translation_norm(T_e0_e) * 1000.0, math.degrees(se3.angle(T_e0_e))


def clamp_increment(T_e_e0: np.ndarray, max_t_m: float, max_R_rad: float) -> np.ndarray:
    """Shrink the increment so neither its translation nor its rotation exceeds the per-tick limit.

    One common factor scales both, so the direction of the motion is kept.
    """
    t = se3.translation_norm(T_e_e0)
    r = se3.angle(T_e_e0)
    factor = min(1.0, max_t_m / t if t > 0 else 1.0, max_R_rad / r if r > 0 else 1.0)
    return T_e_e0 if factor >= 1.0 else se3.scale_motion(T_e_e0, factor)


def _is_finite_estimate(estimate) -> bool:
    if isinstance(estimate, RelativePose):
        return bool(np.all(np.isfinite(estimate.T_c_c0)))
    return bool(np.all(np.isfinite(estimate.s)) and np.all(np.isfinite(estimate.s_star)))


def guard_passes(loop: LoopConfig, estimate) -> bool:
    """Whether a below-threshold tick's estimate passes the loop's confidence gates (True when none is set).

    Raises ConfigError when a gate is set and the estimate does not report the value it reads.
    """
    gates = ((loop.max_disagreement_mm, "sym_dt", lambda v, g: v * 1000.0 < g, "max_disagreement_mm"),
             (loop.max_disagreement_deg, "sym_dR_deg", lambda v, g: v < g, "max_disagreement_deg"),
             (loop.min_confidence, "confidence", lambda v, g: v >= g, "min_confidence"))
    info = getattr(estimate, "info", None) or {}
    ok = True
    for gate, key, passes, field in gates:
        if gate is None:
            continue
        if key not in info:
            raise ConfigError(f"loop.{field}: the estimate has no info[{key!r}] ({type(estimate).__name__} "
                              f"with info keys {sorted(info)}); use an estimator that reports it, e.g. "
                              "vggt_omega with `symmetric: true`, or unset the gate")
        ok = ok and bool(passes(float(info[key]), gate))
    return ok


def servo(
    robot: Robot,
    estimator: Estimator,
    controller: Controller,
    loop: LoopConfig,
    *,
    adapter: MetricAdapter | None = None,
    T_w_e0_true: Callable[[], np.ndarray | None] | np.ndarray | None = None,
    observers: Sequence[RunObserver] = (),
    info: dict[str, Any] | None = None,
) -> tuple[str, list[StepRecord]]:
    """Run ticks until convergence or a failure; return (reason, records).

    The reference must already be set on the estimator. ``T_w_e0_true`` gives the ground-truth target (a
    callable for targets that move during the trial), used only to fill the records' errors.

    Every end other than "converged" stops the arm (``robot.stop()``) first. A missing camera frame
    (FrameError) is a failed tick. A RobotError ends the trial with its reason (a safety violation with its
    one-line ``describe()``), Ctrl-C with "interrupted", any other exception with "error" (its message and
    traceback go to ``info["error"]`` / ``info["traceback"]``); a ConfigError is re-raised after the stop.
    """
    dt = 1.0 / loop.rate_hz
    max_t = loop.tau_t_mm / 1000.0
    max_R = math.radians(loop.tau_R_deg)
    clamp_t = loop.max_step_t_mm / 1000.0
    clamp_R = math.radians(loop.max_step_R_deg)
    truth = T_w_e0_true if callable(T_w_e0_true) else (lambda: T_w_e0_true)
    info = {} if info is None else info
    records: list[StepRecord] = []
    t_start = robot.time()
    failures = 0
    streak = 0  # consecutive ticks that count toward convergence (loop.converge_ticks)
    k = 0
    while True:
        tick_start = time.perf_counter()
        record = frame = estimate = None
        frame_failure = "frame_missing"  # a robot whose capture() returns None
        try:
            t_sim = robot.time() - t_start
            if t_sim >= loop.timeout_s - 1e-9:  # tolerance: the clock is a sum of float dt
                _stop(robot, info)
                return "timeout", records
            try:
                frame = robot.capture()
            except FrameError as exc:  # no image this tick: nothing to estimate, nothing to command
                frame_failure = exc.reason
            T_w_e = robot.ee_pose()
            target = truth()
            e_t, e_R = pose_error(T_w_e, target) if target is not None else (None, None)
            record = StepRecord(k=k, t_sim=t_sim, T_w_e=T_w_e, ok=False, e_t_mm=e_t, e_R_deg=e_R)
            est_start = time.perf_counter()
            if frame is None:
                failures += 1
                record.failure = frame_failure
            else:
                try:
                    estimate = estimator.estimate(frame)
                    if not _is_finite_estimate(estimate):
                        raise EstimationError("estimate contains NaN or inf", reason="nan_estimate")
                    if adapter is not None and isinstance(estimate, RelativePose):
                        estimate = adapter.apply(estimate)
                    T_e_e0 = controller.increment(estimate)
                    if not np.all(np.isfinite(T_e_e0)):
                        raise EstimationError("controller produced a non-finite increment", reason="nan_estimate")
                except EstimationError as exc:
                    failures += 1
                    record.failure = exc.reason
                    record.estimate_ms = (time.perf_counter() - est_start) * 1000.0
                else:
                    failures = 0
                    record.ok = True
                    record.T_e_e0 = T_e_e0
                    record.estimate_ms = (time.perf_counter() - est_start) * 1000.0
                    n = getattr(estimate, "s", None)
                    record.n_features = None if n is None else int(len(n))
                    est_info = getattr(estimate, "info", None) or {}
                    for key in ("sym_dt", "sym_dR_deg", "confidence"):
                        if key in est_info:
                            setattr(record, key, float(est_info[key]))

            below = record.ok and se3.translation_norm(T_e_e0) < max_t and se3.angle(T_e_e0) < max_R
            counts = record.ok and guard_passes(loop, estimate)  # checked on every estimate: a missing key fails fast
            streak = streak + 1 if below and counts else 0
            if streak >= loop.converge_ticks:
                _finish(record, tick_start, records, observers, frame, estimate)
                return "converged", records

            if record.ok:
                record.T_e_e0_cmd = clamp_increment(T_e_e0, clamp_t, clamp_R)
                record.T_w_e_cmd = _command_base(loop, frame, T_w_e) @ record.T_e_e0_cmd  # eq:command
                robot.command(record.T_w_e_cmd)
            robot.advance(dt)
        except RobotError as exc:  # a refusal, a vendor error state or a safety violation: the trial's reason
            _finish(record, tick_start, records, observers, frame, estimate)
            _stop(robot, info)
            return (exc.describe() if isinstance(exc, SafetyViolation) else exc.reason), records
        except KeyboardInterrupt:
            _finish(record, tick_start, records, observers, frame, estimate)
            _stop(robot, info)
            return "interrupted", records
        except ConfigError:
            _stop(robot, info)
            raise
        except Exception as exc:  # estimator, adapter, controller or robot crashed: stop first, report as data
            _finish(record, tick_start, records, observers, frame, estimate)
            _stop(robot, info)
            info["error"] = f"{type(exc).__name__}: {exc}"
            info["traceback"] = traceback.format_exc(limit=8)
            return "error", records
        _finish(record, tick_start, records, observers, frame, estimate)
        if failures >= loop.max_consecutive_failures:
            _stop(robot, info)
            return "estimator_failed", records
        k += 1


def _command_base(loop: LoopConfig, frame, T_w_e_now: np.ndarray) -> np.ndarray:
    """The TCP pose the increment is applied to (``loop.command_from``)."""
    if loop.command_from == "current":
        return T_w_e_now
    if frame.T_w_e is None:
        raise ConfigError("loop.command_from: capture needs frames that carry the TCP pose at exposure "
                          "(Frame.T_w_e); this robot's do not: use command_from: current")
    return frame.T_w_e


def _finish(record: StepRecord | None, tick_start: float, records: list[StepRecord],
            observers: Sequence[RunObserver], frame, estimate) -> None:
    """Close the tick's record (when the tick got that far) and hand it to the observers."""
    if record is None:
        return
    record.tick_ms = (time.perf_counter() - tick_start) * 1000.0
    records.append(record)
    _notify(observers, record, frame, estimate)


def _stop(robot: Robot, info: dict[str, Any]) -> None:
    """robot.stop(); a stop that fails is noted in ``info`` rather than hiding why the trial ended."""
    try:
        robot.stop()
    except Exception as exc:  # noqa: BLE001
        info["stop_error"] = f"{type(exc).__name__}: {exc}"


def _notify(observers: Sequence[RunObserver], record: StepRecord, frame, estimate) -> None:
    for obs in observers:
        obs.on_step(record, frame, estimate)


def result_from_records(
    reason: str,
    records: list[StepRecord],
    *,
    T_w_e_final: np.ndarray,
    T_w_e0: np.ndarray | None,
    success: bool | None,
    wall_time_s: float,
    sim_time_s: float,
) -> RunResult:
    """A RunResult whose headline numbers come from the records and the final pose only."""
    e_t, e_R = pose_error(T_w_e_final, T_w_e0) if T_w_e0 is not None else (None, None)
    return RunResult(
        converged=reason == "converged",
        reason=reason,
        iterations=len(records),
        e_t_mm=e_t,
        e_R_deg=e_R,
        success=success,
        steps=records,
        T_w_e_final=T_w_e_final,
        T_w_e0=T_w_e0,
        sim_time_s=sim_time_s,
        wall_time_s=wall_time_s,
    )
