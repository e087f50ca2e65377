"""Runs a bench plan: worker processes, a JSONL log of finished trials, resume.

``DIR/trials.jsonl`` gets one line per finished trial as soon as it finishes (written by the parent only,
flushed and fsynced), so a bench that is killed loses at most the trials in flight. ``DIR/bench.json`` holds the
config and the plan's fingerprint; ``--resume`` refuses when they changed. Trials recorded with reason "error"
(a component raised) are run again on resume.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from vgmvs.bench.config import BenchConfig, TrialSpec, diff_paths, fingerprint
from vgmvs.config import ConfigError

LOG_NAME = "trials.jsonl"
STATE_NAME = "bench.json"
# Test hook: the parent exits abruptly (like a kill) after writing this many new trial lines.
ABORT_ENV = "VGMVS_BENCH_ABORT_AFTER"


class BenchError(RuntimeError):
    """The bench could not run to the end (a worker process died); finished trials are kept for --resume."""


def read_log(path: Path) -> dict[str, dict[str, Any]]:
    """Finished trials by id. A torn last line (the process was killed mid-write) is ignored."""
    done: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return done
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        done[rec["id"]] = rec
    return done


def prepare_dir(out_dir: Path, bench: BenchConfig, plan: list[TrialSpec], resume: bool,
                filters: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Create or check DIR; return the finished trials that count (same plan, not errored)."""
    state_path, log_path = out_dir / STATE_NAME, out_dir / LOG_NAME
    fp = fingerprint(bench, plan)
    state = {"fingerprint": fp, "trials": len(plan), "filters": filters, "config": bench.model_dump(mode="json")}
    if not resume:
        if log_path.exists() or state_path.exists():
            raise ConfigError(f"{out_dir} already holds a bench ({LOG_NAME}); pass --resume to continue it, "
                              f"or choose another --out")
        out_dir.mkdir(parents=True, exist_ok=True)
        state_path.write_text(json.dumps(state, indent=2) + "\n")
        return {}
    if not state_path.is_file():
        raise ConfigError(f"--resume: {out_dir} holds no bench to resume ({STATE_NAME} missing); run without "
                          f"--resume to start one")
    old = json.loads(state_path.read_text())
    if old.get("fingerprint") != fp:
        changed = diff_paths(old.get("config"), state["config"])
        what = []
        if changed:
            what.append("config fields changed: " + ", ".join(changed))
        if old.get("trials") != len(plan) or old.get("filters") != filters:
            what.append(f"plan changed: {old.get('trials')} trials with filters {old.get('filters')} then, "
                        f"{len(plan)} trials with filters {filters} now (--trials/--tasks/--settings/--methods)")
        if not what:
            what.append("the expanded trial configs differ (a plugin default or a {task} substitution changed)")
        raise ConfigError(f"--resume: the bench in {out_dir} was started with a different config "
                          f"(fingerprint {old.get('fingerprint')} then, {fp} now); " + "; ".join(what)
                          + ". Resume with the same config and options, or start a new bench with another --out.")
    ids = {t.id for t in plan}
    return {k: v for k, v in read_log(log_path).items() if k in ids and v.get("reason") != "error"}


def _append(log, record: dict[str, Any]) -> None:
    log.write(json.dumps(record) + "\n")
    log.flush()
    os.fsync(log.fileno())


def run_plan(todo: list[TrialSpec], out_dir: Path, *, workers: int = 1, reuse: str = "perception",
             on_done: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run ``todo`` (in order, grouped by (task, method)); append each record to the log as it finishes.

    ``workers`` <= 1 runs in this process; more uses a spawn-context process pool.
    """
    from vgmvs.bench import worker

    abort_after = int(os.environ.get(ABORT_ENV, "0") or 0)
    records: list[dict[str, Any]] = []
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / LOG_NAME, "a") as log:
        def finish(rec: dict[str, Any]) -> None:
            _append(log, rec)
            records.append(rec)
            if on_done is not None:
                on_done(rec)
            if abort_after and len(records) >= abort_after:
                os._exit(137)

        if workers <= 1:
            try:
                for spec in todo:
                    finish(worker.run_spec(spec, str(out_dir), reuse))
            finally:
                worker.close_cache()
            return records
        threads = max(1, (os.cpu_count() or 1) // workers)
        ctx = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker.init_worker,
                                   initargs=(threads,))
        try:
            pending = {pool.submit(worker.run_spec, spec, str(out_dir), reuse) for spec in todo}
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    finish(fut.result())
        except BrokenProcessPool as exc:
            raise BenchError(f"a worker process died ({exc}); {len(records)} trials finished in this run are "
                             f"kept in {out_dir / LOG_NAME}: rerun with --resume (fewer --workers if memory "
                             f"ran out)") from None
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return records


def progress_callback(total: int, already: int) -> tuple[Callable[[dict[str, Any]], None], Callable[[], None]]:
    """A tqdm bar on stderr and its close function."""
    from tqdm import tqdm

    bar = tqdm(total=total, initial=already, unit="trial", file=sys.stderr, dynamic_ncols=True)

    def on_done(rec: dict[str, Any]) -> None:
        bar.set_postfix_str(f"{rec['id']}: {rec['reason']}", refresh=False)
        bar.update(1)

    return on_done, bar.close
