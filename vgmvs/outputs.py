"""What `vgmvs run` leaves in its output folder: result.json, steps.csv and plot.png."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from vgmvs.types import RunResult, StepRecord


def to_jsonable(value: Any) -> Any:
    """numpy arrays and scalars -> lists and floats, recursively."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_json_document(path: Path, fmt: str, what: str) -> dict[str, Any]:
    """The JSON file ``path`` whose ``format`` field is ``fmt`` (a ``what``: "sim3 file", "anchor file"); a
    one-line ConfigError when it is not valid JSON or of another format."""
    from vgmvs.config import ConfigError

    try:
        doc = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not a {what} (invalid JSON: {exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        found = doc.get("format") if isinstance(doc, dict) else None
        raise ConfigError(f"{path}: not a {what} (format {found!r}, expected {fmt!r})")
    return doc


def write_steps_csv(records: list[StepRecord], path: Path) -> None:
    rows = [r.as_row() for r in records]
    with open(path, "w", newline="") as f:
        if not rows:
            f.write("k\n")
            return
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def write_result(result: RunResult, config: dict[str, Any], out_dir: Path, plot: bool = True) -> dict[str, Any]:
    """Write result.json, steps.csv (and plot.png); return the result.json content."""
    out_dir.mkdir(parents=True, exist_ok=True)
    doc = {**result.summary(), "T_w_e_final": result.T_w_e_final, "T_w_e0": result.T_w_e0, "config": config}
    doc = to_jsonable(doc)
    (out_dir / "result.json").write_text(json.dumps(doc, indent=2) + "\n")
    write_steps_csv(result.steps, out_dir / "steps.csv")
    if plot and result.steps:
        plot_steps(result.steps, out_dir / "plot.png", title=f"{result.reason}, {result.iterations} steps")
    return doc


def plot_steps(records: list[StepRecord], path: Path, title: str = "") -> None:
    """Predicted increments and ground-truth errors over the steps (log scale), like the paper's Fig. 3."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = [r.k for r in records]
    series = {
        "increment |t| (mm)": [r.increment_t_mm for r in records],
        "error e_t (mm)": [r.e_t_mm for r in records],
        "increment angle (deg)": [r.increment_R_deg for r in records],
        "error e_R (deg)": [r.e_R_deg for r in records],
    }
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, keys in zip(axes, (list(series)[:2], list(series)[2:])):
        for key in keys:
            ys = [np.nan if v is None else max(v, 1e-4) for v in series[key]]
            ax.semilogy(k, ys, label=key)
        ax.set_xlabel("step")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
