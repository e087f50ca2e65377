"""``ChainEstimator``: an estimator that servoes through a chain of references, switching on the way.

It wraps any estimator (and its metric adapter, applied inside so that the switching tests read metres). Each
tick it estimates the current view against the active reference k, then switches (at most once a tick):

* **early**, to the furthest later reference j whose predicted covisibility with the current view reaches
  ``level``: the current camera pose is predicted from the estimate (``T_w_ck @ inv(T_c_ck)``, the references'
  poses are the demonstration's), and the covisibility is the selection rule's (covisibility.py), with the
  current frame's depth when it has one;
* **at entry** (``entry: best``, the trial's first estimate, when no later reference reaches the level), to the
  reference the start view shares most with, instead of the chain's first;
* **on convergence**, to k + 1 when the estimate to an intermediate reference is within ``converged_t_mm`` and
  ``converged_R_deg`` (looser than the loop's own thresholds, so the loop never stops at an intermediate one).

With ``min_confidence`` an early switch must also be confirmed by the estimator: the estimate against the new
reference must carry ``info["confidence"]`` (``vggt_omega`` with ``symmetric: true``) at or above it, else the
chain stays where it was for this tick (``info["reference_switch"]`` is then ``"unconfirmed"``). A wrong estimate
against a far reference predicts a wrong pose, and so a wrong covisibility; the confidence is the network's own
check of that estimate.

After a switch the tick's estimate is made against the new reference, so the loop's own stopping rule only
ever sees the last reference converge. ``info["reference_index"]`` carries the active reference of each estimate,
``info["reference_switch"]`` why it changed on that tick. ``tool_mask`` leaves the tool's pixels out, as the
selection rule does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vgmvs import se3
from vgmvs.chain.covisibility import covisibility, reference_points
from vgmvs.interfaces import Estimator, MetricAdapter
from vgmvs.types import Frame, RelativePose


@dataclass
class Switching:
    level: float = 0.5  # predicted covisibility with a later reference that makes it the active one
    converged_t_mm: float = 5.0  # an intermediate reference counts as reached within these
    converged_R_deg: float = 2.0
    early: bool = True  # False: switch on convergence only
    grid_px: int = 8
    # where a trial enters the chain when no later reference reaches the level at its first estimate: "first"
    # (the chain's first reference) or "best" (the reference the start view shares most with)
    entry: str = "first"
    # an early switch is kept only when the estimate against the new reference has info["confidence"] >= this
    # (None: no confirmation; estimators without a confidence are refused then)
    min_confidence: float | None = None


class ChainEstimator(Estimator):
    """References ``frames`` (path order, the last is the target) at camera poses ``T_w_c`` (the chain's
    geometry: the demonstration's TCP poses through the calibrated hand–eye)."""

    name = "chain"

    def __init__(self, inner: Estimator, frames: list[Frame], T_w_c: list[np.ndarray], switching: Switching,
                 adapter: MetricAdapter | None = None, tool_mask: np.ndarray | None = None) -> None:
        if not frames or len(frames) != len(T_w_c):
            raise ValueError(f"a reference chain needs one camera pose per reference, got {len(frames)} frames "
                             f"and {len(T_w_c)} poses")
        self.inner, self.adapter, self.switching, self.tool_mask = inner, adapter, switching, tool_mask
        self.frames, self.T_w_c = list(frames), [np.asarray(T, dtype=np.float64) for T in T_w_c]
        self._points = [None if f.depth is None else reference_points(f.depth, f.K, T, switching.grid_px,
                                                                      tool_mask=tool_mask)
                        for f, T in zip(self.frames, self.T_w_c)]
        self.active = -1
        self.switches: list[tuple[int, int, str]] = []  # (from, to, why), in order
        self.start()

    @property
    def last(self) -> int:
        return len(self.frames) - 1

    def start(self, index: int = 0) -> None:
        """Make reference ``index`` the active one and forget the switches (a new trial)."""
        self.switches = []
        self._entered = False
        self._activate(index)

    def set_reference(self, frame: Frame) -> None:
        """A chain of one: ``frame`` alone, at its own pose (the Estimator contract)."""
        if frame.T_w_c is None and frame.T_w_e is None:
            raise ValueError("a chain reference needs its pose (Frame.T_w_c)")
        self.__init__(self.inner, [frame], [frame.T_w_c], self.switching, self.adapter, self.tool_mask)

    def _activate(self, index: int) -> None:
        if index != self.active:
            self.inner.set_reference(self.frames[index])
            self.active = index

    def _estimate_active(self, frame: Frame) -> RelativePose:
        est = self.inner.estimate(frame)
        if self.adapter is not None and isinstance(est, RelativePose):
            est = self.adapter.apply(est)
        return est

    def estimate(self, frame: Frame) -> RelativePose:
        est = self._estimate_active(frame)
        why = None
        entering, self._entered = not self._entered, True
        if self.active < self.last and isinstance(est, RelativePose):
            target = self._furthest_covisible(est, frame) if self.switching.early else None
            if target is not None and target > self.active:
                why = "covisible"
            elif entering and self.switching.entry == "best":
                target = self._most_covisible(est, frame)
                why = "entry" if target is not None and target != self.active else None
            if why is None and self._reached(est):
                target, why = self.active + 1, "converged"
            if why is not None:
                previous, kept = self.active, est
                self._activate(target)
                est = self._estimate_active(frame)
                if why == "covisible" and not self._confirmed(est):
                    self._activate(previous)
                    est, why = kept, "unconfirmed"
                else:
                    self.switches.append((previous, target, why))
        est.info = {**(est.info or {}), "reference_index": self.active, "reference_switch": why}
        return est

    def _confirmed(self, est: RelativePose) -> bool:
        """Whether an early switch's estimate against the new reference clears ``min_confidence``."""
        level = self.switching.min_confidence
        if level is None:
            return True
        confidence = (est.info or {}).get("confidence")
        if confidence is None:
            raise ValueError(f"switching.min_confidence {level} needs an estimator that reports a confidence "
                             f"(info['confidence']; vggt_omega with symmetric: true); {type(self.inner).__name__} "
                             "gives none")
        return float(confidence) >= level

    def _reached(self, est: RelativePose) -> bool:
        s = self.switching
        return (se3.translation_norm(est.T_c_c0) * 1000.0 < s.converged_t_mm
                and math.degrees(se3.angle(est.T_c_c0)) < s.converged_R_deg)

    def _furthest_covisible(self, est: RelativePose, frame: Frame) -> int | None:
        """The last later reference whose covisibility with the current view (at its predicted pose) reaches
        the level; None when none does or the references have no depth."""
        scores = self._scores(est, frame)
        return next((j for j in sorted(scores, reverse=True) if scores[j] >= self.switching.level), None)

    def _most_covisible(self, est: RelativePose, frame: Frame) -> int | None:
        """The reference (this one or later) the current view shares most with, the later one on a tie."""
        scores = self._scores(est, frame, include_active=True)
        return max(scores, key=lambda j: (scores[j], j)) if scores else None

    def _scores(self, est: RelativePose, frame: Frame, include_active: bool = False) -> dict[int, float]:
        """Covisibility of the current view (at its pose predicted from the estimate) with each later reference;
        empty when the references have no depth."""
        T_w_c_now = self.T_w_c[self.active] @ se3.inv(est.T_c_c0)
        hw = frame.rgb.shape[:2]
        now_points = None
        if frame.depth is not None:
            now_points = reference_points(frame.depth, frame.K, T_w_c_now, self.switching.grid_px,
                                          tool_mask=self.tool_mask)
        scores: dict[int, float] = {}
        for j in range(self.active if include_active else self.active + 1, self.last + 1):
            pts = self._points[j]
            if pts is None:
                return {}
            score = covisibility(pts, T_w_c_now, frame.K, hw, frame.depth)
            if now_points is not None:
                score = min(score, covisibility(now_points, self.T_w_c[j], frame.K, hw, self.frames[j].depth))
            scores[j] = score
        return scores

    def close(self) -> None:
        self.inner.close()
