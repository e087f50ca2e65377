"""Fault injection for the safety tests: a robot wrapper that spies on what reaches ``command`` and drops,
freezes or fails on cue, and an estimator wrapper that crashes on cue. Shared by tests/core and tests/plugins."""

from __future__ import annotations

import math

import numpy as np

from vgmvs import se3
from vgmvs.interfaces import Estimator, Robot
from vgmvs.types import FrameError, RobotError


class FaultyRobot(Robot):
    """``inner`` plus faults. Counts are 1-based calls on this wrapper: ``missing_at`` capture calls raise
    FrameError, from ``stale_from`` on capture returns the previous frame again (same timestamp), the
    ``error_at``-th advance raises RobotError(``error_reason``). Every goal that reaches the inner robot's command
    is kept in ``sent`` with the TCP pose it was sent from; ``stops`` counts stop() calls."""

    name = "faulty"

    def __init__(self, inner: Robot, *, missing_at=(), stale_from: int | None = None, error_at: int | None = None,
                 error_reason: str = "reflex") -> None:
        self.inner = inner
        self.missing_at = set(missing_at)
        self.stale_from = stale_from
        self.error_at = error_at
        self.error_reason = error_reason
        self.sent: list[tuple[np.ndarray, np.ndarray]] = []  # (TCP pose when sent, goal)
        self.captures = self.advances = self.stops = 0
        self._last_frame = None

    def __getattr__(self, name):
        return getattr(self.__dict__["inner"], name)

    @property
    def T_e_c(self):
        return self.inner.T_e_c

    def ee_pose(self):
        return self.inner.ee_pose()

    def time(self):
        return self.inner.time()

    def reset(self, T_w_e):
        self.inner.reset(T_w_e)

    def check_start(self, T_w_e, look_at_w=None):
        return self.inner.check_start(T_w_e, look_at_w)

    def true_T_w_c(self):
        return self.inner.true_T_w_c()

    def command(self, T_w_e_goal):
        self.sent.append((self.inner.ee_pose(), np.array(T_w_e_goal, dtype=np.float64)))
        self.inner.command(T_w_e_goal)

    def advance(self, dt):
        self.advances += 1
        if self.advances == self.error_at:
            raise RobotError("injected: the arm's reflex fired in mid-motion", self.error_reason)
        self.inner.advance(dt)

    def capture(self):
        self.captures += 1
        if self.captures in self.missing_at:
            raise FrameError("injected: no frame within the timeout")
        if self.stale_from is not None and self.captures >= self.stale_from and self._last_frame is not None:
            return self._last_frame  # a frozen camera: the same image and timestamp again
        self._last_frame = self.inner.capture()
        return self._last_frame

    def stop(self):
        self.stops += 1
        self.inner.stop()


class CrashingEstimator(Estimator):
    """``inner``, except that its ``crash_at``-th estimate raises ``exc``."""

    def __init__(self, inner: Estimator, crash_at: int, exc: BaseException) -> None:
        self.inner, self.crash_at, self.exc = inner, crash_at, exc
        self.calls = 0

    def set_reference(self, frame):
        self.inner.set_reference(frame)

    def estimate(self, frame):
        self.calls += 1
        if self.calls == self.crash_at:
            raise self.exc
        return self.inner.estimate(frame)


def assert_sent_within(sent, safety, T_w_e0: np.ndarray) -> None:
    """Every goal that reached the robot is inside the box, the distance and angle from the target and the step
    limits of ``safety`` (a SafetyConfig)."""
    lo, hi = safety.box(T_w_e0)
    for T_from, goal in sent:
        p = goal[:3, 3]
        assert np.all(p >= lo) and np.all(p <= hi), (p, lo, hi)
        d = se3.inv(T_w_e0) @ goal
        assert se3.translation_norm(d) <= safety.max_distance_m
        assert math.degrees(se3.angle(d)) <= safety.max_angle_deg
        step = se3.inv(T_from) @ goal
        assert se3.translation_norm(step) * 1000.0 <= safety.max_step_t_mm
        assert math.degrees(se3.angle(step)) <= safety.max_step_R_deg
