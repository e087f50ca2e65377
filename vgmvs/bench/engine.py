"""Runs a bench plan: local worker processes or Ray tasks, a JSONL log of finished trials, resume.

``DIR/trials.jsonl`` gets one line per finished trial as soon as it finishes (written by the parent only,
flushed and fsynced), so a bench that is killed loses at most the trials in flight. ``DIR/bench.json`` holds the
config and the plan's fingerprint. ``--resume`` with another config or plan keeps a finished trial only if its
trial fingerprint (id, expanded run config, recording) is unchanged, so an edit reruns the trials it changed and
nothing else. Each line also records a digest of every file its run reads (``inputs``): a trial whose checkpoint
or artifact was overwritten in place since runs again. Trials recorded with reason "error" (a component raised,
or a Ray worker was lost twice) are run again on resume. The log is the same whichever backend wrote it, so a
bench started with one backend resumes with the other.

Backends: ``local`` (in this process, or a spawn-context process pool) and ``ray`` (one Ray task per trial on a
local or existing cluster, the optional extra ``vgmvs[ray]``). A Ray task runs the trial in a scratch folder on
its node and returns its files with the record; this process writes them, so the nodes need no shared disk. A
task whose worker or node is lost is submitted once more, then recorded with its error.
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

from vgmvs.bench.config import BenchConfig, TrialSpec, diff_paths, fingerprint, trial_fingerprint
from vgmvs.config import ConfigError
from vgmvs.resources import input_digests

LOG_NAME = "trials.jsonl"
STATE_NAME = "bench.json"
# Test hook: the parent exits abruptly (like a kill) after writing this many new trial lines.
ABORT_ENV = "VGMVS_BENCH_ABORT_AFTER"
# Test hook (ray backend): comma list of trial ids whose worker process dies (os._exit) on the first attempt;
# an id ending in "!" dies on every attempt.
CRASH_ENV = "VGMVS_BENCH_CRASH_TRIALS"
BACKENDS = ("local", "ray")
RAY_INSTALL_HINT = 'pip install "vgmvs[ray]"'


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
    finished = read_log(log_path)
    # a trial whose input files (checkpoints, artifacts) changed since it ran runs again; lines written before
    # the digests were recorded have none and count as before
    digests = {t.id: input_digests(t.run) for t in plan}
    stale = {k for k, v in finished.items() if k in digests and v.get("inputs") not in (None, digests[k])}
    if stale:
        changed_files = sorted({p for k in stale for p, d in finished[k]["inputs"].items() if digests[k].get(p) != d})
        print(f"--resume: {len(stale)} finished trials read files that changed since ({', '.join(changed_files[:5])}); "
              "they run again", file=sys.stderr)
        finished = {k: v for k, v in finished.items() if k not in stale}
    if old.get("fingerprint") != fp:
        # another config, or the same one with other --trials/--tasks/--settings/--methods: the bench moves to
        # the new plan. A finished trial counts if the new plan holds it unchanged (its trial fingerprint: id,
        # expanded run config, recording); a trial whose run the edit changed runs again.
        wanted = {t.id: trial_fingerprint(t) for t in plan}
        kept = {k: v for k, v in finished.items()
                if k in wanted and v.get("trial_fingerprint") == wanted[k] and v.get("reason") != "error"}
        changed = diff_paths(old.get("config"), state["config"])
        what = (f"a changed config ({', '.join(changed)})" if changed else
                f"another plan ({old.get('trials')} trials with filters {old.get('filters')} then, {len(plan)} "
                f"with {filters} now)")
        print(f"--resume: {out_dir} continues with {what}; {len(kept)} of its {len(finished)} finished trials "
              "count for it", file=sys.stderr)
        state_path.write_text(json.dumps(state, indent=2) + "\n")
        return kept
    ids = {t.id for t in plan}
    return {k: v for k, v in finished.items() if k in ids and v.get("reason") != "error"}


def _append(log, record: dict[str, Any]) -> None:
    log.write(json.dumps(record) + "\n")
    log.flush()
    os.fsync(log.fileno())


def run_plan(todo: list[TrialSpec], out_dir: Path, *, workers: int = 1, reuse: str = "perception",
             on_done: Callable[[dict[str, Any]], None] | None = None, backend: str = "local",
             address: str | None = None) -> list[dict[str, Any]]:
    """Run ``todo`` (in order, grouped by (task, method)); append each record to the log as it finishes.

    ``backend="local"``: ``workers`` <= 1 runs in this process; more uses a spawn-context process pool.
    ``backend="ray"``: one Ray task per trial (see ``_run_ray``); ``address`` is the cluster's (``auto``,
    ``HOST:PORT``; None starts a local Ray unless one is initialised already), ``workers`` > 1 caps the trials
    in flight.
    """
    from vgmvs.bench import worker

    if backend not in BACKENDS:
        raise ConfigError(f"--backend: unknown backend {backend!r}; available: {', '.join(BACKENDS)}")

    abort_after = int(os.environ.get(ABORT_ENV, "0") or 0)
    records: list[dict[str, Any]] = []
    out_dir.mkdir(parents=True, exist_ok=True)
    fingerprints = {t.id: trial_fingerprint(t) for t in todo}
    inputs = {t.id: input_digests(t.run) for t in todo}
    with open(out_dir / LOG_NAME, "a") as log:
        def finish(rec: dict[str, Any]) -> None:
            if rec.get("reason") == "interrupted":  # Ctrl-C inside a trial's loop (it stopped the arm and
                raise KeyboardInterrupt  # returned): the bench stops too, and the cut-short trial is not kept
            rec.setdefault("trial_fingerprint", fingerprints.get(rec["id"]))
            rec.setdefault("inputs", inputs.get(rec["id"]))
            _append(log, rec)
            records.append(rec)
            if on_done is not None:
                on_done(rec)
            if abort_after and len(records) >= abort_after:
                os._exit(137)

        if backend == "ray":
            _run_ray(todo, out_dir, reuse, finish, address=address, max_in_flight=workers if workers > 1 else None)
            return records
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
                                   initargs=(threads, os.getpid()))
        try:
            pending = {pool.submit(worker.run_spec, spec, str(out_dir), reuse) for spec in todo}
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    finish(fut.result())
        except KeyboardInterrupt:
            # Ctrl-C: the workers ignore SIGINT (init_worker) and would finish their trials first; end them now.
            # Finished trials are in the log already (--resume).
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.kill()
            raise
        except BrokenProcessPool as exc:
            raise BenchError(f"a worker process died ({exc}); {len(records)} trials finished in this run are "
                             f"kept in {out_dir / LOG_NAME}: rerun with --resume (fewer --workers if memory "
                             f"ran out)") from None
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return records


def _write_files(out_dir: Path, files: dict[str, bytes]) -> None:
    """A trial's files from a Ray task into the bench folder, each replaced atomically."""
    root = out_dir.resolve()
    for rel, data in files.items():
        dest = (out_dir / rel).resolve()
        if root not in dest.parents:
            raise BenchError(f"a trial returned a file outside the bench folder: {rel!r}")
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(dest.name + ".tmp")
        tmp.write_bytes(data)
        tmp.replace(dest)


def _ray_trial(spec: TrialSpec, reuse: str, cwd: str, crash: bool) -> tuple[dict[str, Any], dict[str, bytes]]:
    """The body of one Ray task (module level, so a worker imports it by name)."""
    from vgmvs.bench import worker

    if crash:  # test hook: the worker process dies the way a killed or OOM-killed one does
        os._exit(1)
    return worker.run_spec_detached(spec, reuse, cwd=cwd)


def _crash_plan() -> dict[str, bool]:
    """CRASH_ENV as {trial id: dies on every attempt}."""
    plan = {}
    for item in filter(None, (x.strip() for x in os.environ.get(CRASH_ENV, "").split(","))):
        plan[item.rstrip("!")] = item.endswith("!")
    return plan


def _run_ray(todo: list[TrialSpec], out_dir: Path, reuse: str, finish: Callable[[dict[str, Any]], None], *,
             address: str | None, max_in_flight: int | None) -> None:
    """One Ray task per trial (1 CPU each), records handed to ``finish`` as they complete.

    A task that fails in Ray (its worker process or node lost, the task could not be run) is submitted once
    more; a second failure is recorded as reason "error" with Ray's error, never dropped. Trial errors inside
    a component are already records (``run_spec`` does not raise) and are not retried here.
    """
    import time

    try:
        import ray
        from ray.exceptions import RayError
    except ImportError:
        raise ConfigError(f"--backend ray needs ray, which is not installed: {RAY_INSTALL_HINT}") from None
    from vgmvs.bench import worker

    started = False
    if not ray.is_initialized():
        import logging

        ray.init(address=address, logging_level=logging.WARNING, include_dashboard=False)
        started = True
    crash = _crash_plan()
    task = ray.remote(num_cpus=1, max_retries=0)(_ray_trial)
    cwd = os.getcwd()
    queue = [(spec, 0) for spec in todo]
    queue.reverse()  # pop() from the end keeps the plan order
    pending: dict[Any, tuple[TrialSpec, int, float]] = {}

    def submit() -> None:
        while queue and (max_in_flight is None or len(pending) < max_in_flight):
            spec, attempt = queue.pop()
            dies = spec.id in crash and (attempt == 0 or crash[spec.id])
            pending[task.remote(spec, reuse, cwd, dies)] = (spec, attempt, time.perf_counter())

    try:
        submit()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            spec, attempt, t0 = pending.pop(ref)
            try:
                record, files = ray.get(ref)
            except RayError as exc:
                if attempt == 0:
                    queue.append((spec, 1))
                    submit()
                    continue
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                record, files = worker.error_record(
                    spec, f"{type(exc).__name__} (Ray, after 2 attempts): {first}", None,
                    time.perf_counter() - t0, attempts=attempt + 1), {}
            _write_files(out_dir, files)
            finish(record)
            submit()
    except BaseException:
        # a cluster this bench started ends with its workers in ray.shutdown() below; force-cancelling there
        # races tasks finishing under the Ctrl-C and can abort the driver inside Ray ("Tried to complete task
        # that was not pending", exit 1 instead of 130). On someone else's cluster, ask the tasks to stop.
        if not started:
            for ref in pending:
                try:
                    ray.cancel(ref)
                except Exception:  # noqa: BLE001 - a task that already ended cannot be cancelled; nothing to do
                    pass
        raise
    finally:
        if started:
            ray.shutdown()


def progress_callback(total: int, already: int) -> tuple[Callable[[dict[str, Any]], None], Callable[[], None]]:
    """A tqdm bar on stderr and its close function."""
    from tqdm import tqdm

    bar = tqdm(total=total, initial=already, unit="trial", file=sys.stderr, dynamic_ncols=True)

    def on_done(rec: dict[str, Any]) -> None:
        bar.set_postfix_str(f"{rec['id']}: {rec['reason']}", refresh=False)
        bar.update(1)

    return on_done, bar.close
