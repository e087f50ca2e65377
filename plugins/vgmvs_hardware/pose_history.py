"""A short history of the TCP poses an arm measured, on the robot's clock, to pose a frame at its exposure.

A camera frame arrives some ms after its exposure (the D405's transport, the syncer); the arm has moved on by
then, so the pose read on arrival is not the pose the image was taken from. ``loop.command_from: capture``
applies the increment to the frame's pose, so the difference goes straight into the command. The history keeps
the poses read while the arm was paced (every poll of ``advance``) and on each frame's arrival, and
``pose_at(t)`` interpolates between the two around t: SLERP on rotation (scipy, ``se3.interpolate``), linear on
translation.
"""

from __future__ import annotations

import bisect
from collections import deque

import numpy as np

from vgmvs import se3


class PoseHistory:
    """(time, T_w_e) samples of the last ``span_s`` seconds, in time order."""

    def __init__(self, span_s: float = 0.5) -> None:
        self.span_s = span_s
        self._t: deque[float] = deque()
        self._T: deque[np.ndarray] = deque()

    def __len__(self) -> int:
        return len(self._t)

    def add(self, t: float, T_w_e: np.ndarray) -> None:
        """A pose measured at robot time t; one at the same time as the last replaces it, an older one is dropped."""
        if self._t and t < self._t[-1]:
            return
        if self._t and t == self._t[-1]:
            self._T[-1] = np.array(T_w_e, dtype=np.float64)
            return
        self._t.append(float(t))
        self._T.append(np.array(T_w_e, dtype=np.float64))
        while len(self._t) > 2 and self._t[1] < t - self.span_s:  # keep one sample older than the span
            self._t.popleft()
            self._T.popleft()

    def clear(self) -> None:
        self._t.clear()
        self._T.clear()

    def pose_at(self, t: float) -> np.ndarray:
        """T_w_e at robot time t: interpolated between the samples around it; outside the history, the nearest
        sample (no extrapolation). Raises ValueError when there is none."""
        if not self._t:
            raise ValueError("PoseHistory.pose_at: no pose measured yet")
        times = list(self._t)
        i = bisect.bisect_left(times, t)
        if i == 0:
            return self._T[0].copy()
        if i == len(times):
            return self._T[-1].copy()
        t0, t1 = times[i - 1], times[i]
        return se3.interpolate(self._T[i - 1], self._T[i], (t - t0) / (t1 - t0))
