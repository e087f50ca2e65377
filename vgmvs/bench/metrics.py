"""The paper's metrics (Sec. IV-D) over trial records, one cell (task, setting, method) at a time.

- convergence rate: converged trials / all trials (%);
- e_t (mm), e_R (deg), iterations: means over the *converged* trials only (None when none converged);
- task success rate: successful trials / all trials (%), where the scene has a task check (None otherwise);
  a trial that did not converge never ran its task and counts as a failure;
- also the median and the 90th percentile of e_t and e_R over converged trials, and the wall time per step.

A trial record is a dict with at least ``converged``, ``iterations``, ``e_t_mm``, ``e_R_deg``, ``success``
(True / False / None) and optionally ``timing`` (``ms_per_step_mean``, ``steps``). A trial is non-convergent
when it collided, commanded an unreachable pose, timed out (one minute of simulated time) or its estimator
failed: every reason but "converged".
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import numpy as np

_SAFETY_LIMIT = re.compile(r"^safety: .*\(limit safety\.(\w+) = ")


def reason_kind(reason: str) -> str:
    """The reason a cell counts a trial under: a safety stop by the limit it hit ("safety: max_distance_m"),
    not by its measured value, so that one limit is one count; any other reason as it is."""
    m = _SAFETY_LIMIT.match(reason)
    if m:
        return f"safety: {m.group(1)}"
    if reason.startswith("safety: ") and "leaves the workspace box" in reason:
        return "safety: workspace box"
    return reason


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def _pct(values: Sequence[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def cell_metrics(trials: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate one cell's trial records; rates over all trials, errors over converged trials."""
    n = len(trials)
    conv = [t for t in trials if t["converged"]]
    e_t = [t["e_t_mm"] for t in conv if t.get("e_t_mm") is not None]
    e_R = [t["e_R_deg"] for t in conv if t.get("e_R_deg") is not None]
    iters = [t["iterations"] for t in conv]
    checked = [t for t in trials if t.get("success") is not None]
    reasons: dict[str, int] = {}
    for t in trials:
        kind = reason_kind(t["reason"])  # each trial's own message stays in results.json
        reasons[kind] = reasons.get(kind, 0) + 1
    # wall time per step, over every step of every trial (a trial's mean weighted by its step count)
    steps = [t["timing"]["steps"] for t in trials if t.get("timing", {}).get("steps")]
    ms = [t["timing"]["ms_per_step_mean"] for t in trials if t.get("timing", {}).get("steps")]
    per_step = float(np.dot(steps, ms) / np.sum(steps)) if steps else None
    return {
        "trials": n,
        "converged": len(conv),
        "conv_rate": 100.0 * len(conv) / n if n else None,
        "e_t_mm": _mean(e_t),
        "e_R_deg": _mean(e_R),
        "iterations": _mean(iters),
        "success_rate": (100.0 * sum(1 for t in trials if t.get("success")) / n) if checked and n else None,
        "e_t_mm_median": _pct(e_t, 50),
        "e_t_mm_p90": _pct(e_t, 90),
        "e_R_deg_median": _pct(e_R, 50),
        "e_R_deg_p90": _pct(e_R, 90),
        "reasons": dict(sorted(reasons.items())),
        "timing": {"ms_per_step_mean": per_step},
    }


# table columns: metric key -> (higher is better, decimals shown in the table)
BEST_RULES = {"conv_rate": (True, 0), "e_t_mm": (False, 2), "e_R_deg": (False, 2), "iterations": (False, 1),
              "success_rate": (True, 0)}


def best_flags(cells: Sequence[dict[str, Any]]) -> list[dict[str, bool]]:
    """For the cells of one (task, setting): which metrics are the best among methods.

    Values are compared as the table shows them (rounded), so methods that tie on the page are all bold.
    """
    flags: list[dict[str, bool]] = [dict() for _ in cells]
    for key, (higher, decimals) in BEST_RULES.items():
        shown = [None if c.get(key) is None else round(c[key], decimals) for c in cells]
        values = [v for v in shown if v is not None]
        if not values:
            continue
        best = max(values) if higher else min(values)
        for f, v in zip(flags, shown):
            f[key] = v is not None and v == best
    return flags
