"""Fig.-3-style plots: one trial per method, each quantity against normalized progress (% of steps).

Panels as in the paper's Fig. 3: (a) predicted translation increment (mm), (b) predicted rotation increment
(deg), (c) translation error e_t (mm), (d) camera linear velocity (m/s), (e) camera angular velocity (rad/s),
(f) rotation error e_R (deg). Everything is read back from the trials' steps.csv files; the camera velocity is
the finite difference of consecutive camera poses T_w_c = T_w_e @ T_e_c (nominal hand–eye), in the camera frame.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from vgmvs import se3


def _float(v: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def read_series(steps_csv: Path, T_e_c: np.ndarray) -> dict[str, np.ndarray]:
    """Per-step series from a steps.csv: progress (%), increments, errors, camera speeds."""
    with open(steps_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    n = len(rows)
    out: dict[str, np.ndarray] = {"progress": np.linspace(0.0, 100.0, n) if n > 1 else np.zeros(n)}
    for key in ("increment_t_mm", "increment_R_deg", "e_t_mm", "e_R_deg"):
        out[key] = np.array([_float(r.get(key)) for r in rows])
    poses = []
    for r in rows:
        p = np.array([_float(r[f"T_w_e_{a}"]) for a in "xyz"])
        q = np.array([_float(r[f"T_w_e_q{a}"]) for a in "xyzw"])
        poses.append(se3.from_pos_quat_xyzw(p, q) @ T_e_c)
    t = np.array([_float(r["t_sim"]) for r in rows])
    v = np.full(n, np.nan)
    w = np.full(n, np.nan)
    for k in range(n - 1):
        dt = t[k + 1] - t[k]
        if dt > 0:
            d = se3.inv(poses[k]) @ poses[k + 1]
            v[k] = np.linalg.norm(d[:3, 3]) / dt
            w[k] = se3.angle(d) / dt
    if n > 1:  # the last capture has no successor: hold the previous value
        v[-1], w[-1] = v[-2], w[-2]
    out["v_m_s"], out["w_rad_s"] = v, w
    return out


PANELS = [  # (series key, y label, log scale)
    ("increment_t_mm", "(a) predicted translation increment Δt (mm)", True),
    ("increment_R_deg", "(b) predicted rotation increment Δr (deg)", True),
    ("e_t_mm", "(c) translation error e_t (mm)", True),
    ("v_m_s", "(d) camera linear velocity v (m/s)", False),
    ("w_rad_s", "(e) camera angular velocity ω (rad/s)", False),
    ("e_R_deg", "(f) rotation error e_R (deg)", True),
]


def plot_fig3(series: dict[str, dict[str, np.ndarray]], path: Path, title: str) -> None:
    """``series``: method label -> read_series output. Writes one PNG with the six panels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(15, 7.5))
    for ax, (key, label, log) in zip(axes.ravel(), PANELS):
        for name, s in series.items():
            y = s[key]
            if log:
                y = np.where(np.isfinite(y), np.maximum(y, 1e-4), np.nan)
            short = len(y) < 5  # a trial that ended after a step or two is a point, not a line: mark it
            ax.plot(s["progress"], y, label=f"{name} ({len(y)} steps)", lw=1.3, marker="o" if short else None)
        if log:
            ax.set_yscale("log")
        ax.set_xlabel("inference steps (%)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_fig3(out_dir: Path, bench: Any, records: dict[str, dict[str, Any]]) -> list[str]:
    """Plot the configured cell (``plot.task``, ``plot.setting``, trial ``plot.trial``); return the files written."""
    task, setting = bench.plot_cell()
    ran = [(r["task"], r["setting"]) for r in records.values() if r["index"] == bench.plot.trial]
    if (task, setting) not in ran:  # the configured cell was filtered out (--tasks/--settings): the first one run
        if not ran:
            return []
        task, setting = min(ran, key=lambda ts: (list(bench.tasks).index(ts[0]),
                                                 bench.tasks[ts[0]].settings.index(ts[1])))
    series: dict[str, dict[str, np.ndarray]] = {}
    for method in bench.tasks[task].methods:
        rec = records.get(f"{task}/{setting}/{method}/{bench.plot.trial}")
        if rec is None or not rec.get("steps") or not (out_dir / rec["steps"]).is_file():
            continue
        label = f"{bench.methods[method].label}: {rec['reason']}"
        series[label] = read_series(out_dir / rec["steps"], np.asarray(rec["T_e_c"], dtype=np.float64))
    if not series:
        return []
    name = f"fig3_{task}_{setting}.png"
    title = (f"{bench.tasks[task].label}, {bench.settings[setting].label} "
             f"({bench.settings[setting].eval_type}), trial {bench.plot.trial}")
    plot_fig3(series, out_dir / name, title)
    return [name]
