"""The residual bench (issue 26): task success against a residual left on the converged pose, per task mode.

Each trial: the reference at the scene's target, the servo loop from the ``perturbation`` start (the oracle
estimator converges exactly), then the converged TCP pose is offset by a seeded residual before the task
motion: a translation of |t| in the bin, in a uniformly drawn direction in the plane normal to the task axis,
times a rotation of ``angle_deg`` (uniform in the range) about a uniformly drawn axis, both in the TCP frame.
The same seeds are used for every mode, so open loop and force-guided see the same residuals. The world is
built once per (task, mode); every trial resets the robot (and the part) and tares the wrench.

``vgmvs contact-bench configs/contact/residual.yaml`` runs it and writes ``results.jsonl`` and ``table.md``.
"""

from __future__ import annotations

import json
import math
import time
import zlib
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vgmvs import se3
from vgmvs.config import ConfigError, _format_validation_error, load_yaml, parse_run_config


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ResidualTask(_Strict):
    label: str  # table name, e.g. "RAM insertion"
    run: dict[str, Any]  # a run config (scene with a contact section, robot, oracle estimator, pbvs, loop)


class ResidualBench(_Strict):
    name: str = "residual bench"
    seed: int = 0
    bins_mm: list[tuple[float, float]] = [(0.1, 0.3), (0.3, 0.6), (0.6, 1.0), (1.0, 1.5)]  # |t| ranges
    angle_deg: tuple[float, float] = (0.05, 1.0)  # rotation residual range
    trials: int = Field(10, ge=1)  # per (task, mode, bin)
    modes: list[Literal["open_loop", "force_guided"]] = ["open_loop", "force_guided"]
    perturbation: Literal["none", "small", "large"] = "none"  # where the servo loop starts
    tasks: dict[str, ResidualTask]


def load_residual_bench(path: str | Path) -> ResidualBench:
    from vgmvs.resources import find_config

    file = find_config(str(path))
    try:
        return ResidualBench.model_validate(load_yaml(file))
    except ValidationError as err:
        raise ConfigError(_format_validation_error(str(file), "", err)) from None


def trial_seed(base: int, task: str, bin_index: int, index: int) -> int:
    """Independent of the mode: both modes see the same residual."""
    return zlib.crc32(f"{base}/{task}/{bin_index}/{index}".encode()) & 0x7FFFFFFF


def sample_residual(rng: np.random.Generator, t_range_mm: tuple[float, float], angle_range_deg: tuple[float, float],
                    axis_e: np.ndarray) -> np.ndarray:
    """T_e_e': the residual in the TCP frame (module docstring). Its translation is normal to ``axis_e``."""
    axis = np.asarray(axis_e, dtype=np.float64)
    axis /= np.linalg.norm(axis)
    d = rng.normal(size=3)
    d -= (d @ axis) * axis
    d /= np.linalg.norm(d)
    t = d * rng.uniform(*t_range_mm) / 1000.0
    k = rng.normal(size=3)
    k /= np.linalg.norm(k)
    R = se3.rotvec_to_matrix(k * math.radians(rng.uniform(*angle_range_deg)))
    return se3.make(R, t)


def run_residual_trial(cfg, parts, T_e_res: np.ndarray, mode: str) -> dict[str, Any]:
    """Servo to the target with the oracle, offset by the residual, run the scene's task in ``mode``."""
    from vgmvs.loop import servo
    from vgmvs.perturbation import sample_start_ee
    from vgmvs.runner import capture_reference

    _, T_w_e0 = capture_reference(parts)
    rng = np.random.default_rng(cfg.trial.seed)
    look_at = parts.scene.look_at_point()
    T_w_e_start = sample_start_ee(T_w_e0, parts.robot.T_e_c, look_at, cfg.trial.perturbation, rng,
                                  feasible=lambda T: parts.robot.check_start(T, look_at))
    parts.robot.reset(T_w_e_start)
    controller = parts.controller_entry.cls(parts.controller_config, T_e_c=parts.robot.T_e_c,
                                            dt=1.0 / cfg.loop.rate_hz)
    reason, records = servo(parts.robot, parts.estimator, controller, cfg.loop, T_w_e0_true=T_w_e0)
    out: dict[str, Any] = {"servo": reason, "servo_e_t_mm": records[-1].e_t_mm if records else None}
    if reason != "converged":
        out.update(success=False, reason="not_converged")
        return out
    parts.robot.advance(cfg.loop.settle_s)
    T_w_conv = parts.robot.ee_pose()
    parts.robot.reset(T_w_conv @ T_e_res)
    parts.scene.config.task_mode = mode
    out["success"] = bool(parts.scene.run_task(parts.robot, T_w_conv))
    out.update(getattr(parts.scene, "last_task_info", {}))
    return out


def run_residual_bench(bench: ResidualBench, out_dir: Path, registry=None, log=print) -> list[dict[str, Any]]:
    from vgmvs.runner import build_components

    out_dir.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    with open(out_dir / "results.jsonl", "w") as fh:
        for tname, task in bench.tasks.items():
            for mode in bench.modes:
                cfg = parse_run_config(task.run, f"tasks.{tname}.run")
                parts = build_components(cfg, registry, f"tasks.{tname}.run")
                axis = np.asarray(parts.scene.spec.task.axis_e, dtype=np.float64)
                try:
                    for b, t_range in enumerate(bench.bins_mm):
                        wall = time.perf_counter()
                        for i in range(bench.trials):
                            seed = trial_seed(bench.seed, tname, b, i)
                            T_e_res = sample_residual(np.random.default_rng(seed), t_range, bench.angle_deg, axis)
                            cfg.trial.seed = seed
                            cfg.trial.perturbation = bench.perturbation
                            row = {"task": tname, "mode": mode, "bin": list(t_range), "index": i, "seed": seed,
                                   "residual_mm": float(np.linalg.norm(T_e_res[:3, 3]) * 1000),
                                   "residual_deg": math.degrees(se3.angle(T_e_res))}
                            row.update(run_residual_trial(cfg, parts, T_e_res, mode))
                            rows.append(row)
                            fh.write(json.dumps(row) + "\n")
                            fh.flush()
                        ok = sum(r["success"] for r in rows[-bench.trials:])
                        log(f"{tname} {mode} {t_range[0]}-{t_range[1]} mm: {ok}/{bench.trials} "
                            f"({time.perf_counter() - wall:.0f} s)")
                finally:
                    parts.close()
    (out_dir / "table.md").write_text(format_table(bench, rows))
    return rows


def format_table(bench: ResidualBench, rows: list[dict[str, Any]]) -> str:
    """Success rate per (task, mode) row and residual bin column, with the trial counts."""
    head = "| task | task motion | " + " | ".join(f"{lo:g}–{hi:g} mm" for lo, hi in bench.bins_mm) + " |"
    lines = [head, "|" + "---|" * (2 + len(bench.bins_mm))]
    for tname, task in bench.tasks.items():
        for mode in bench.modes:
            cells = []
            for lo, hi in bench.bins_mm:
                sel = [r for r in rows if r["task"] == tname and r["mode"] == mode and tuple(r["bin"]) == (lo, hi)]
                ok = sum(r["success"] for r in sel)
                cells.append(f"{100 * ok / len(sel):.0f} % ({ok}/{len(sel)})" if sel else "–")
            lines.append(f"| {task.label} | {mode.replace('_', ' ')} | " + " | ".join(cells) + " |")
    lo, hi = bench.angle_deg
    return "\n".join(lines) + (f"\n\nResidual rotation {lo:g}–{hi:g} deg about a random axis; translation normal to "
                               f"the task axis; seed {bench.seed}.\n")
