"""Runs one planned trial in a (worker) process, reusing components across the trials of a (task, method).

Loading a model per trial is slow, so a worker keeps the estimator (and adapter) of the (task, method) it last
ran; by default (``reuse: perception``) it builds the scene and robot afresh for every trial and captures the
reference at the scene's target (deterministic: every worker and every trial sees the same image), so a trial
cannot depend on the trials the worker ran before it (a simulated arm's IK starts from its current joints).
``reuse: all`` keeps the world too (the robot is reset to the start pose, the scene's disturbance re-applied).
The controller is always built fresh by the runner.
An estimator whose config has a ``seed`` gets the trial seed and is rebuilt for that trial, so its noise does
not depend on which trials the worker ran before (a resumed bench gives the same results).

``run_spec`` writes a trial's files (``steps.csv``, a recording) under the bench folder itself;
``run_spec_detached`` is for a worker whose disk is not the bench's (a Ray node): it runs the trial in a scratch
folder and returns the files with the record, for the bench process to write.
"""

from __future__ import annotations

import hashlib
import os
import random
import signal
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vgmvs.bench.config import TrialSpec
from vgmvs.config import RunConfig, resolve_component
from vgmvs.plugins import default_registry
from vgmvs.runner import Components, build_components, capture_reference, make_observers, run_trial
from vgmvs.types import Frame


@dataclass
class _Cached:
    key: tuple[str, str]
    world: dict[str, Any]  # the scene / robot / controller sections the components were built from
    perception: dict[str, Any]  # the estimator / adapter sections of the current estimator
    parts: Components
    reference: tuple[Frame, np.ndarray]


_CACHE: _Cached | None = None


def init_worker(threads: int | None, parent: int) -> None:
    """Pool initializer: share the cores between workers before torch / BLAS are imported, and end this
    worker when the bench process (pid ``parent``) is gone (killed: its workers would otherwise wait for work
    forever)."""
    if threads:
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
            os.environ.setdefault(var, str(threads))
    # Ctrl-C reaches the whole process group: the bench process handles it (one line, exit 130) and ends the
    # workers; a worker's own KeyboardInterrupt would print a traceback per worker
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    # The bench passes its pid: a worker started while the bench was being killed reaches this point after its
    # parent is gone, when getppid() is already the reaper's and the kernel's death signal was armed too late.
    if os.getppid() != parent:
        os._exit(1)

    def watch_parent() -> None:  # the portable fallback for the kernel's death signal
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch_parent, name="vgmvs-bench-parent-watch", daemon=True).start()


def _die_with_parent() -> None:
    """Linux: have the kernel SIGKILL this worker when the bench process dies. The watch thread alone needs the
    GIL, which a long C call (a render, an import) can hold for seconds; the kernel's signal does not wait."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # no libc symbol: the watch thread still ends the worker
        pass


def seed_everything(seed: int) -> None:
    """Seed the global generators a component might use (Python, numpy legacy, OpenCV, torch if loaded)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    if "cv2" in sys.modules:
        sys.modules["cv2"].setRNGSeed(seed % 2**31)
    if "torch" in sys.modules:
        sys.modules["torch"].manual_seed(seed)


def _sections(run: dict[str, Any], names: tuple[str, ...]) -> dict[str, Any]:
    return {k: run.get(k) for k in names}


def close_cache() -> None:
    global _CACHE
    if _CACHE is not None:
        try:
            _CACHE.parts.close()
        finally:
            _CACHE = None


def _build_world(cfg: RunConfig, parts: Components, source: str) -> None:
    """A fresh robot and scene in place of the old ones (closed)."""
    registry = default_registry()
    parts.robot.close()
    rob = resolve_component("robot", cfg.robot, registry, source)
    scn = resolve_component("scene", cfg.scene, registry, source)
    parts.robot = rob.entry.cls(rob.config)
    parts.scene = scn.entry.cls(scn.config)
    parts.scene.build(parts.robot)


def _build_perception(cfg: RunConfig, parts: Components, source: str) -> None:
    """A fresh estimator (and adapter, attached to it) in place of the old ones (closed)."""
    registry = default_registry()
    parts.estimator.close()
    est = resolve_component("estimator", cfg.estimator, registry, source)
    parts.estimator = est.entry.cls(est.config)
    parts.adapter = None
    if cfg.adapter is not None:
        ad = resolve_component("adapter", cfg.adapter, registry, source)
        parts.adapter = ad.entry.cls(ad.config)
        parts.adapter.attach(parts.estimator)


def _components(spec: TrialSpec, cfg: RunConfig, reuse: str) -> tuple[Components, tuple[Frame, np.ndarray]]:
    global _CACHE
    world = _sections(spec.run, ("scene", "robot", "controller"))
    perception = _sections(spec.run, ("estimator", "adapter"))
    c = _CACHE
    if reuse != "none" and c is not None and c.key == spec.cache_key and c.world == world:
        if c.perception != perception:  # e.g. the estimator's seed follows the trial: rebuild perception
            _build_perception(cfg, c.parts, spec.id)
            c.perception = perception
        if reuse == "perception":
            _build_world(cfg, c.parts, spec.id)
            # rendered again, not reused: reusing the image here moved a guarded VGM-VS trial's end by 0.005 mm
            # (issue 27 item 5; why is not known)
            c.reference = capture_reference(c.parts)
        return c.parts, c.reference
    close_cache()
    parts = build_components(cfg, source=spec.id)
    try:
        reference = capture_reference(parts)  # at the scene's target, before any disturbance
    except Exception:
        parts.close()
        raise
    _CACHE = _Cached(spec.cache_key, world, perception, parts, reference)
    return parts, reference


def _record_observers(spec: TrialSpec, cfg: RunConfig, parts: Components,
                      out_dir: Path) -> tuple[list, str | None, str | None]:
    if not spec.record:
        return [], None, None
    rel = f"recordings/{spec.task}_{spec.setting}_{spec.method}_{spec.index:03d}.rrd"
    (out_dir / rel).parent.mkdir(parents=True, exist_ok=True)
    rec_cfg = cfg.model_copy(update={"record": cfg.record.model_copy(update={"rerun": str(out_dir / rel)})})
    try:
        return make_observers(rec_cfg, run_name=spec.id, T_e_c=parts.robot.T_e_c), rel, None
    except Exception as exc:  # recording is a debugging aid: a missing rerun must not cost the trial
        return [], None, f"{type(exc).__name__}: {exc}"


def _base(spec: TrialSpec) -> dict[str, Any]:
    return {"id": spec.id, "task": spec.task, "setting": spec.setting, "method": spec.method, "index": spec.index,
            "seed": spec.seed, "perturbation": spec.run["trial"]["perturbation"],
            "disturbance": spec.run["trial"]["setting"]}


def error_record(spec: TrialSpec, error: str, traceback_text: str | None, wall_time_s: float,
                 **extra: Any) -> dict[str, Any]:
    """The record of a trial that did not run to its end (reason "error": a resumed bench runs it again)."""
    return {**_base(spec), "reason": "error", "converged": False, "iterations": 0, "e_t_mm": None, "e_R_deg": None,
            "success": None, "error": error, "traceback": traceback_text, **extra,
            "timing": {"wall_time_s": wall_time_s, "steps": 0}}


def run_spec_detached(spec: TrialSpec, reuse: str = "perception",
                      cwd: str | None = None) -> tuple[dict[str, Any], dict[str, bytes]]:
    """``run_spec`` in a scratch folder; returns the record and the files it wrote (path relative to the bench
    folder -> bytes). ``cwd``: the bench process's working directory, where the config's relative paths
    (checkpoints, artifacts) point; entered when this machine has it."""
    if cwd and os.path.isdir(cwd) and os.getcwd() != cwd:
        os.chdir(cwd)
    with tempfile.TemporaryDirectory(prefix="vgmvs-trial-") as tmp:
        record = run_spec(spec, tmp, reuse)
        root = Path(tmp)
        files = {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
    return record, files


def run_spec(spec: TrialSpec, out_dir: str, reuse: str = "perception") -> dict[str, Any]:
    """Run one trial, write its steps.csv, return its JSON-friendly record (never raises for trial errors)."""
    from vgmvs.outputs import to_jsonable, write_steps_csv

    out = Path(out_dir)
    wall = time.perf_counter()
    base = _base(spec)
    seed_everything(spec.seed)
    try:
        cfg = RunConfig.model_validate(spec.run)
        parts, reference = _components(spec, cfg, reuse)
        observers, rec_path, rec_error = _record_observers(spec, cfg, parts, out)
        result = run_trial(cfg, parts, observers, reference=reference)
        T_e_c = parts.robot.T_e_c
        ref_sha1 = hashlib.sha1(np.ascontiguousarray(reference[0].rgb).tobytes()).hexdigest()
        if reuse == "none":
            close_cache()
    except Exception as exc:  # a crash in a component is recorded; a resumed bench runs the trial again
        close_cache()
        return error_record(spec, f"{type(exc).__name__}: {exc}", traceback.format_exc(limit=8),
                            time.perf_counter() - wall)
    steps_path = out / spec.steps_relpath
    steps_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = steps_path.with_suffix(".csv.tmp")
    write_steps_csv(result.steps, tmp)
    tmp.replace(steps_path)
    ticks = [s.tick_ms for s in result.steps]
    est = [s.estimate_ms for s in result.steps]
    start = result.steps[0] if result.steps else None
    info = {k: v for k, v in result.info.items() if k not in ("start_e_t_mm", "start_e_R_deg")}
    record = {
        **base,
        "reason": result.reason,
        "converged": result.converged,
        "iterations": result.iterations,
        "e_t_mm": result.e_t_mm,
        "e_R_deg": result.e_R_deg,
        "success": result.success,
        # the robot's clock runs on across the trials a worker reuses it for: its differences carry round-off
        # that depends on the history, so keep nanoseconds (a resumed bench must give the same numbers)
        "sim_time_s": round(result.sim_time_s, 9),
        "start": {"T_w_e": None if start is None else start.T_w_e, "e_t_mm": result.info.get("start_e_t_mm"),
                  "e_R_deg": result.info.get("start_e_R_deg")},
        "T_w_e0": result.T_w_e0,
        "T_w_e_final": result.T_w_e_final,
        "T_e_c": T_e_c,
        "steps": spec.steps_relpath,
        "reference_sha1": ref_sha1,  # of the reference image: the same for every trial of a scene
        "recording": rec_path,
        "info": info,
        "timing": {
            "wall_time_s": time.perf_counter() - wall,
            "steps": len(ticks),
            "ms_per_step_mean": float(np.mean(ticks)) if ticks else None,
            "ms_per_step_median": float(np.median(ticks)) if ticks else None,
            "estimate_ms_median": float(np.median(est)) if est else None,
        },
    }
    if rec_error:
        record["recording_error"] = rec_error
    return to_jsonable(record)
