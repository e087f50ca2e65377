"""What a bench leaves in DIR besides the trial log: results.json, table.md, table.csv and README.md (and, with
a ``guard`` block, table_guard.md / table_guard.csv from the guarded trials).

Everything in results.json except the ``timing`` entries is a function of the config alone, so an interrupted
and resumed bench writes the same file as an uninterrupted one (``strip_timing`` removes what may differ).
"""

from __future__ import annotations

import csv
import datetime
import importlib.metadata
import json
import platform
from pathlib import Path
from typing import Any

from vgmvs.bench.config import BenchConfig, TrialSpec, table_order
from vgmvs.bench.metrics import BEST_RULES, best_flags, cell_metrics


def aggregate(bench: BenchConfig, plan: list[TrialSpec], records: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per (task, setting, method) in table order, with its metrics."""
    cells: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    planned: dict[tuple[str, str, str], int] = {}
    for spec in table_order(plan, bench):
        key = (spec.task, spec.setting, spec.method)
        cells.setdefault(key, [])
        planned[key] = planned.get(key, 0) + 1
        if spec.id in records:
            cells[key].append(records[spec.id])
    out = []
    for (task, setting, method), trials in cells.items():
        s = bench.settings[setting]
        out.append({"task": task, "setting": setting, "method": method, "task_label": bench.tasks[task].label,
                    "eval_type": s.eval_type, "setting_label": s.label, "method_label": bench.methods[method].label,
                    "planned": planned[(task, setting, method)], **cell_metrics(trials)})
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for c in out:
        groups.setdefault((c["task"], c["setting"]), []).append(c)
    for group in groups.values():
        for c, flags in zip(group, best_flags(group)):
            c["best"] = flags
    return out


def strip_timing(doc: Any) -> Any:
    """The document without its ``timing`` entries (wall-clock numbers that differ run to run)."""
    if isinstance(doc, dict):
        return {k: strip_timing(v) for k, v in doc.items() if k != "timing"}
    if isinstance(doc, list):
        return [strip_timing(v) for v in doc]
    return doc


def results_doc(bench: BenchConfig, plan: list[TrialSpec], records: dict[str, dict[str, Any]],
                cells: list[dict[str, Any]], fp: str) -> dict[str, Any]:
    trials = [records[s.id] for s in table_order(plan, bench) if s.id in records]
    return {"schema": 1, "name": bench.name, "fingerprint": fp, "complete": len(trials) == len(plan),
            "planned_trials": len(plan), "config": bench.model_dump(mode="json"), "cells": cells, "trials": trials,
            "timing": {"trials_wall_time_s": sum(t.get("timing", {}).get("wall_time_s", 0.0) for t in trials)}}


def _fmt(value: float | None, decimals: int, bold: bool) -> str:
    if value is None:
        return "--"
    text = f"{value:.{decimals}f}"
    return f"**{text}**" if bold else text


COLUMNS = [("conv_rate", "Conv. (%) ↑"), ("e_t_mm", "e_t (mm) ↓"), ("e_R_deg", "e_R (°) ↓"), ("iterations", "Iter. ↓"),
           ("success_rate", "Success (%) ↑")]


def _planned(cell: dict[str, Any]) -> int:
    return cell.get("planned", cell["trials"])  # cells of results written before the count existed have none


def table_markdown(bench: BenchConfig, cells: list[dict[str, Any]], guard: bool = False) -> str:
    """Table I's layout: task, evaluation type and setting are written once per group; best per setting bold.

    ``guard``: the title and a line say that these trials ran with the bench's guard (its loop overrides).
    """
    head = ["Task", "Eval. type", "Setting", "Method", *(name for _, name in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * 4 + ["---:"] * len(COLUMNS)) + "|"]
    prev: tuple[str, str, str] = ("", "", "")
    for c in cells:
        task = c["task_label"] if c["task"] != prev[0] else ""
        ev = c["eval_type"] if (c["task"], c["eval_type"]) != (prev[0], prev[1]) else ""
        st = c["setting_label"] if (c["task"], c["setting"]) != (prev[0], prev[2]) else ""
        prev = (c["task"], c["eval_type"], c["setting"])
        vals = [_fmt(c[k], BEST_RULES[k][1], c["best"].get(k, False)) for k, _ in COLUMNS]
        lines.append("| " + " | ".join([task, ev, st, c["method_label"], *vals]) + " |")
    out = [f"# {bench.name}", "", *lines, ""]
    if guard and bench.guard is not None:
        g = bench.guard
        what = ", ".join(f"{k}: {v}" for k, v in g.loop.items()) or "no loop changes"
        extra = "".join(f"; `{m}`: {json.dumps(o, sort_keys=True)}" for m, o in g.overrides.items())
        out = [f"# {bench.name}: {g.label}", "",
               f"The trials of `table.md` (same seeds and start poses), run with the loop overrides {what}{extra} "
               "(beyond the paper; docs/loop.md).", "", *lines, ""]
    counts = sorted({(c["trials"]) for c in cells})
    out.append(f"Trials per cell: {', '.join(map(str, counts))}. Conv. and Success are over all trials; e_t, e_R and "
               "Iter. are means over converged trials (paper Sec. IV-D). `--` : not measured (no converged trial, or "
               "no task check in the scene). Best per setting in bold.")
    short = [c for c in cells if c["trials"] < _planned(c)]
    if short:  # a bench still running or resumed in parts: say so where the numbers are read
        done = sum(c["trials"] for c in cells)
        listed = ", ".join(f"{c['task_label']} / {c['setting_label']} / {c['method_label']} ({c['trials']} of "
                           f"{_planned(c)})" for c in short[:8])
        more = f" and {len(short) - 8} more" if len(short) > 8 else ""
        out.append("")
        out.append(f"**Incomplete: {done} of {sum(map(_planned, cells))} trials.** Cells short of their "
                   f"planned trials: {listed}{more}.")
    shown = {c["task"] for c in cells}
    notes = [f"- {t.label}: {t.notes}" for name, t in bench.tasks.items() if t.notes and name in shown]
    missing = [c for c in cells if c["trials"] == 0]
    if missing:
        notes.append(f"- {len(missing)} cells have no finished trial yet (an interrupted or running bench)")
    if notes:
        out += ["", "Notes:", *notes]
    out += ["", "## Spread, failures and time", "",
            "| Task | Setting | Method | N | e_t median / p90 (mm) | e_R median / p90 (°) | ms / step | Reasons |",
            "|---|---|---|---:|---:|---:|---:|---|"]
    for c in cells:
        ms = c["timing"]["ms_per_step_mean"]
        reasons = ", ".join(f"{k} {v}" for k, v in c["reasons"].items())
        out.append(f"| {c['task_label']} | {c['setting_label']} | {c['method_label']} | {c['trials']} | "
                   f"{_fmt(c['e_t_mm_median'], 2, False)} / {_fmt(c['e_t_mm_p90'], 2, False)} | "
                   f"{_fmt(c['e_R_deg_median'], 2, False)} / {_fmt(c['e_R_deg_p90'], 2, False)} | "
                   f"{_fmt(ms, 1, False)} | {reasons} |")
    return "\n".join(out) + "\n"


CSV_FIELDS = ["task", "eval_type", "setting", "method", "task_label", "setting_label", "method_label", "trials",
              "converged", "conv_rate", "e_t_mm", "e_R_deg", "iterations", "success_rate", "e_t_mm_median",
              "e_t_mm_p90", "e_R_deg_median", "e_R_deg_p90", "ms_per_step_mean", "reasons"]


def write_table_csv(cells: list[dict[str, Any]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        for c in cells:
            row = {k: c.get(k) for k in CSV_FIELDS}
            row["ms_per_step_mean"] = c["timing"]["ms_per_step_mean"]
            row["reasons"] = ";".join(f"{k}={v}" for k, v in c["reasons"].items())
            w.writerow({k: ("" if v is None else v) for k, v in row.items()})


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def readme(bench: BenchConfig, cells: list[dict[str, Any]], *, command: str, wall_time_s: float, ran: int,
           resumed: int, workers: int, plots: list[str], registry_report: Any = None) -> str:
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"# {bench.name}", "", f"Generated {now} by:", "", "```", command, "```", "",
             f"This invocation ran {ran} trials ({resumed} were already done) with {workers} worker(s) in "
             f"{wall_time_s:.1f} s wall time.", "", "## Methods", "",
             "| Method | Label | Weights | Estimator | Adapter | Controller |", "|---|---|---|---|---|---|"]
    used = {c["method"] for c in cells}
    for name, m in bench.methods.items():
        if name not in used:
            continue
        adapter = m.adapter["type"] if m.adapter else "none"
        lines.append(f"| `{name}` | {m.label} | {m.weights} | `{m.estimator.get('type')}` | `{adapter}` | "
                     f"`{m.controller.get('type')}` |")
    lines += ["", "## Settings", "", "| Setting | Eval. type | Start perturbation | Scene disturbance | Trials |",
              "|---|---|---|---|---:|"]
    used_settings = {c["setting"] for c in cells}
    for name, s in bench.settings.items():
        if name in used_settings:
            n = sorted({c["trials"] for c in cells if c["setting"] == name})
            lines.append(f"| {s.label} | {s.eval_type} | {s.perturbation} | {s.disturbance} | "
                         f"{', '.join(map(str, n))} |")
    lines += ["", "## Time per trial (wall, this machine)", "", "| Task | Setting | Method | s / trial | ms / step |",
              "|---|---|---|---:|---:|"]
    for c in cells:
        st = c["timing"].get("s_per_trial_mean")
        ms = c["timing"]["ms_per_step_mean"]
        lines.append(f"| {c['task_label']} | {c['setting_label']} | {c['method_label']} | "
                     f"{_fmt(st, 2, False)} | {_fmt(ms, 1, False)} |")
    lines += estimate_lines(bench, cells, workers)
    dists = ["vgmvs", "numpy", "scipy", "pydantic", "torch", "pybullet", "opencv-python-headless", "rerun-sdk"]
    lines += ["", "## Versions", "", f"- Python {platform.python_version()} on {platform.platform()}"]
    lines += [f"- {d} {_version(d)}" for d in dists]
    if registry_report is not None:
        lines.append(f"- plugins loaded: {', '.join(registry_report.loaded) or '(none)'}")
        for name, err in registry_report.failed:
            lines.append(f"- plugin failed to load: {name}: {err}")
    lines += ["", "## Files", "", "- `table.md`, `table.csv`: the table (Table I layout) and every metric per cell",
              *(["- `table_guard.md`, `table_guard.csv`: the same trials with the premature-convergence guard "
                 f"({bench.guard.label}); steps under `trials_guard/`"] if bench.guard is not None else []),
              "- `results.json`: every trial (seed, start pose, reason, metrics, path of its steps.csv) and every cell",
              "- `trials.jsonl`: the trial log the bench resumes from; `bench.json`: its config and fingerprint",
              "- `trials/<task>/<setting>/<method>/<index>/steps.csv`: per-step records"]
    lines += [f"- `{p}`: Fig.-3-style plots" for p in plots]
    return "\n".join(lines) + "\n"


def estimate_lines(bench: BenchConfig, cells: list[dict[str, Any]], workers: int) -> list[str]:
    """Wall time the measured cells would take at 10 trials per cell and at the config's own counts."""
    timed = [c for c in cells if c["timing"].get("s_per_trial_mean") is not None]
    if not timed:
        return []
    at10 = sum(c["timing"]["s_per_trial_mean"] * 10 for c in timed)
    own = sum(c["timing"]["s_per_trial_mean"] * bench.settings[c["setting"]].trials for c in timed)
    w = max(1, workers)
    return ["", "## Estimated wall time", "",
            f"From the mean time per trial of the {len(timed)} measured cells (sequential sum / {w} worker(s); "
            "cells not run here are not included, and a cell measured on few trials is a rough guide):", "",
            f"- `--trials 10`: {at10 / 3600:.2f} h of trials, about {at10 / w / 3600:.2f} h with {w} worker(s)",
            f"- the config's own counts (paper: 100 / 20): {own / 3600:.2f} h of trials, about "
            f"{own / w / 3600:.2f} h with {w} worker(s)"]


def add_time_per_trial(cells: list[dict[str, Any]], plan: list[TrialSpec], records: dict[str, dict[str, Any]],
                       bench: BenchConfig) -> None:
    by_cell: dict[tuple[str, str, str], list[float]] = {}
    for spec in plan:
        rec = records.get(spec.id)
        if rec is not None:
            by_cell.setdefault((spec.task, spec.setting, spec.method), []).append(
                rec.get("timing", {}).get("wall_time_s", 0.0))
    for c in cells:
        times = by_cell.get((c["task"], c["setting"], c["method"]), [])
        c["timing"]["s_per_trial_mean"] = sum(times) / len(times) if times else None


def write_outputs(out_dir: Path, bench: BenchConfig, plan: list[TrialSpec], records: dict[str, dict[str, Any]],
                  fp: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """results.json, table.md, table.csv (and table_guard.md / .csv); returns (cells, results document)."""
    paper = [t for t in plan if not t.guard]
    cells = aggregate(bench, paper, records)
    add_time_per_trial(cells, paper, records, bench)
    doc = results_doc(bench, plan, records, cells, fp)
    guarded = [t for t in plan if t.guard]
    if guarded:
        doc["guard_cells"] = aggregate(bench, guarded, records)
        add_time_per_trial(doc["guard_cells"], guarded, records, bench)
    (out_dir / "results.json").write_text(json.dumps(doc, indent=1) + "\n")
    (out_dir / "table.md").write_text(table_markdown(bench, cells))
    write_table_csv(cells, out_dir / "table.csv")
    if guarded:
        (out_dir / "table_guard.md").write_text(table_markdown(bench, doc["guard_cells"], guard=True))
        write_table_csv(doc["guard_cells"], out_dir / "table_guard.csv")
    return cells, doc
