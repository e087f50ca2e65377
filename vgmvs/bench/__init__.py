"""The benchmark: the paper's Table I and Fig. 3, reproduced in simulation (`vgmvs bench`).

``run_bench`` plans the trials of a bench config (``vgmvs.bench.config``), runs the missing ones in worker
processes (``vgmvs.bench.engine`` / ``worker``), then writes results.json, table.md, table.csv, the Fig.-3-style
plots and README.md into the output folder (``report``, ``plots``). Metrics: ``vgmvs.bench.metrics``.
"""

from __future__ import annotations

import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vgmvs.bench.config import (
    PAPER_SETTINGS,
    BenchConfig,
    MethodSpec,
    SettingSpec,
    TaskSpec,
    TrialSpec,
    fingerprint,
    load_bench_config,
    parse_bench_config,
    plan_trials,
    trial_seed,
)
from vgmvs.bench.metrics import best_flags, cell_metrics
from vgmvs.bench.report import strip_timing

__all__ = ["run_bench", "BenchOutcome", "BenchConfig", "MethodSpec", "SettingSpec", "TaskSpec", "TrialSpec",
           "PAPER_SETTINGS", "load_bench_config", "parse_bench_config", "plan_trials", "trial_seed", "fingerprint",
           "cell_metrics", "best_flags", "strip_timing"]

PUBLISHED = ("table.md", "table.csv", "README.md")


@dataclass
class BenchOutcome:
    out_dir: Path
    cells: list[dict[str, Any]]  # one per (task, setting, method), table order, with metrics
    results: dict[str, Any]  # the results.json document
    ran: int  # trials run by this call
    errors: int  # trials whose components raised (reason "error")
    plots: list[str]
    wall_time_s: float


def run_bench(config: BenchConfig | str | Path, out_dir: str | Path, *, trials: int | None = None,
              workers: int = 1, resume: bool = False, tasks: list[str] | None = None,
              settings: list[str] | None = None, methods: list[str] | None = None,
              record_trial: bool | None = None, progress: bool = False, command: str | None = None,
              publish: str | Path | None = None, report_only: bool = False, backend: str = "local",
              address: str | None = None) -> BenchOutcome:
    """Run (or resume) a bench and write its outputs into ``out_dir``; see the module docstring.

    ``report_only`` (with ``resume``) writes the outputs from the trials finished so far and runs nothing
    (inspect a bench that is still running, or was interrupted). ``backend``: ``local`` (``workers``
    processes) or ``ray`` (one Ray task per trial; ``address`` of an existing cluster, or None for a local
    one); the outputs are the same.
    """
    from vgmvs.bench import engine, plots, report
    from vgmvs.plugins import default_registry

    wall = time.perf_counter()
    source = str(config) if not isinstance(config, BenchConfig) else "<bench config>"
    bench = config if isinstance(config, BenchConfig) else load_bench_config(config)
    if record_trial is not None:
        bench = bench.model_copy(update={"record_trial": record_trial})
    registry = default_registry()
    plan = plan_trials(bench, registry, trials=trials, tasks=tasks, settings=settings, methods=methods,
                       source=source)
    out = Path(out_dir)
    filters = {"trials": trials, "tasks": tasks, "settings": settings, "methods": methods}
    done = engine.prepare_dir(out, bench, plan, resume, filters)
    todo = [] if report_only else [t for t in plan if t.id not in done]
    on_done, close = engine.progress_callback(len(plan), len(done)) if progress and todo else (None, lambda: None)
    try:
        new = engine.run_plan(todo, out, workers=workers, reuse=bench.reuse, on_done=on_done, backend=backend,
                              address=address)
    finally:
        close()
    records = {**done, **{r["id"]: r for r in new}}
    fp = fingerprint(bench, plan)
    cells, doc = report.write_outputs(out, bench, plan, records, fp)
    written = plots.write_fig3(out, bench, records)
    elapsed = time.perf_counter() - wall
    command = command or " ".join(sys.argv)
    (out / "README.md").write_text(report.readme(bench, cells, command=command, wall_time_s=elapsed, ran=len(new),
                                                 resumed=len(done), workers=workers, plots=written,
                                                 registry_report=registry.report))
    if publish is not None:
        dest = Path(publish)
        dest.mkdir(parents=True, exist_ok=True)
        guard = ("table_guard.md", "table_guard.csv") if bench.guard is not None else ()
        for stale in sorted(set(p.name for p in dest.glob("fig3_*.png")) - set(written)):
            (dest / stale).unlink()  # a plot of a cell this bench no longer draws: README.md no longer shows it
        for name in (*PUBLISHED, *guard, *written):
            shutil.copyfile(out / name, dest / name)
    errors = sum(1 for r in records.values() if r.get("reason") == "error")
    return BenchOutcome(out, cells, doc, len(new), errors, written, elapsed)
