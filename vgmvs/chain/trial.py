"""A chained trial: for each stage, servo through its references, do its task motion, grasp, retreat.

``plan_stages`` records the demonstration of every stage once (each with the world as that stage sees it: after
the first stage's grasp the part is in the gripper) and chooses the references; ``run_chain_trial`` then runs
one trial from a seeded start. The first stage starts at a perturbed pose around its target (vgmvs.perturbation);
each later one where the previous left the arm. The trial succeeds when every stage's task does.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from vgmvs import se3
from vgmvs.chain.config import LongHorizon
from vgmvs.chain.covisibility import mutual_covisibility
from vgmvs.chain.demonstration import Demonstration, path_through, record
from vgmvs.chain.estimator import ChainEstimator, Switching
from vgmvs.chain.selection import overlap, select
from vgmvs.chain.world import GraspedPart, resolve
from vgmvs.config import ConfigError, RunConfig
from vgmvs.interfaces import RunObserver
from vgmvs.loop import pose_error, servo
from vgmvs.perturbation import sample_start_ee
from vgmvs.runner import Components, _guarded
from vgmvs.safety import SafeRobot, SafetyViolation
from vgmvs.task import LinearTask, move_linear, run_linear_task
from vgmvs.types import StepRecord


@dataclass
class StagePlan:
    name: str
    T_w_target: np.ndarray
    task: LinearTask
    demo: Demonstration
    references: list[int]  # demonstration indices, path order; the last is the target
    grasp: GraspedPart | None
    retreat_mm: float

    def chain(self, parts: Components, switching: Switching) -> ChainEstimator:
        frames = [self.demo.frames[i] for i in self.references]
        poses = [self.demo.T_w_c(i) for i in self.references]
        return ChainEstimator(parts.estimator, frames, poses, switching, adapter=parts.adapter,
                              tool_mask=self.demo.tool_mask())

    def consecutive_overlaps(self, grid_px: int = 8) -> list[float]:
        """Covisibility of each reference with the next (the rule keeps them above its level)."""
        r = self.references
        return [round(overlap(self.demo, a, b, grid_px), 3) for a, b in zip(r[:-1], r[1:])]


def _after_task(T_w_target: np.ndarray, task: LinearTask, retreat_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """(TCP at the end of the ideal task motion, then after the retreat back along the task axis)."""
    axis = np.asarray(task.axis_e, dtype=np.float64)
    axis /= np.linalg.norm(axis)
    T_end = T_w_target @ se3.make(t=axis * task.length_mm / 1000.0)
    return T_end, T_end @ se3.make(t=-axis * retreat_mm / 1000.0)


def plan_stages(lh: LongHorizon, parts: Components, demos: Sequence[Demonstration] | None = None) -> list[StagePlan]:
    """Record each stage's demonstration (or take ``demos``) and choose its references by ``lh.references``."""
    scene, robot = parts.scene, parts.robot
    plans: list[StagePlan] = []
    T_start = None
    if demos is None and lh.demo_path is not None:
        from pathlib import Path

        files = [Path(lh.demo_path) / f"demo_{stage.name}.npz" for stage in lh.stages]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise ConfigError(f"long_horizon.demo_path: no {', '.join(missing)}; write them with "
                             "`vgmvs long-horizon demo CONFIG --out DIR`")
        demos = [Demonstration.load(f) for f in files]
    for i, stage in enumerate(lh.stages):
        T_target = scene.target_ee_pose() if stage.target is None else resolve(stage.target, scene, np.eye(4), None)
        task = stage.task or scene.spec.task
        if demos is not None:
            demo = demos[i]
        else:
            poses, marks = path_through([resolve(p, scene, T_target, T_start) for p in stage.demo],
                                        lh.step_mm, lh.step_deg)
            demo = record(robot, poses, marks)
        demo.meta["stage"] = stage.name
        T_end, T_start = _after_task(T_target, task, stage.retreat_mm)
        grasp = None
        if stage.grasp is not None:
            grasp = GraspedPart(scene, robot, stage.grasp)
            robot.reset(T_end)
            grasp.apply()  # the later stages' demonstrations see the part in the gripper
        plans.append(StagePlan(stage.name, T_target, task, demo, select(demo, lh.references, lh.level, lh.grid_px),
                               grasp, stage.retreat_mm))
    for plan in plans:
        if plan.grasp is not None:
            plan.grasp.undo()
    return plans


class _Shifted(RunObserver):
    """Passes steps on with the step index and time continued across stages (one timeline per trial)."""

    def __init__(self, inner: RunObserver, k0: int, t0: float) -> None:
        self.inner, self.k0, self.t0 = inner, k0, t0

    def on_step(self, record: StepRecord, frame, estimate) -> None:
        self.inner.on_step(replace(record, k=record.k + self.k0, t_sim=record.t_sim + self.t0), frame, estimate)


@dataclass
class StageResult:
    name: str
    reason: str
    iterations: int
    e_t_mm: float | None
    e_R_deg: float | None
    success: bool | None
    references: list[int] = field(default_factory=list)  # the chain, as demonstration indices
    switches: list[tuple[int, int, str]] = field(default_factory=list)  # demonstration indices
    active: list[int] = field(default_factory=list)  # per step: the active reference's demonstration index
    records: list[StepRecord] = field(default_factory=list)


def run_chain_trial(lh: LongHorizon, cfg: RunConfig, parts: Components, plans: list[StagePlan], seed: int,
                    observers: Sequence[RunObserver] = ()) -> dict[str, Any]:
    """One trial (module docstring). Returns a JSON-friendly summary; ``["stages"]`` holds StageResults."""
    wall = time.perf_counter()
    for plan in plans:
        if plan.grasp is not None:
            plan.grasp.undo()
    rng = np.random.default_rng(seed)
    parts.scene.apply_disturbance("none", rng)
    switching = Switching(level=lh.switching.level or lh.level, converged_t_mm=lh.switching.converged_t_mm,
                          converged_R_deg=lh.switching.converged_R_deg, early=lh.switching.early, grid_px=lh.grid_px,
                          entry=lh.switching.entry, min_confidence=lh.switching.min_confidence)
    learned = parts.adapter.T_e_c if parts.adapter is not None else None
    T_e_c = learned if learned is not None else parts.robot.T_e_c
    stages: list[StageResult] = []
    k0, t0 = 0, 0.0
    start_error = start_covisibility = None
    for i, plan in enumerate(plans):
        robot = SafeRobot(parts.robot, cfg.safety, plan.T_w_target)
        chain = plan.chain(parts, switching)
        if i == 0:
            kind = lh.perturbation or cfg.trial.perturbation
            look_at = parts.scene.look_at_point()
            T_start = sample_start_ee(plan.T_w_target, robot.T_e_c, look_at, kind, rng,
                                      feasible=lambda T, r=robot, a=look_at: r.check_start(T, a))
            try:
                robot.reset(T_start)
            except SafetyViolation as exc:
                stages.append(StageResult(plan.name, exc.describe(), 0, None, None, False, plan.references))
                break
            start_error = pose_error(robot.ee_pose(), plan.T_w_target)
            start_covisibility = _start_covisibility(plan, robot.capture(), lh.grid_px)
        controller = parts.controller_entry.cls(parts.controller_config, T_e_c=T_e_c, dt=1.0 / cfg.loop.rate_hz)
        controller.reset()
        active: list[int] = []
        log = _ActiveLog(plan, chain, active)
        chain.start(0)
        for obs in observers:
            if hasattr(obs, "on_stage"):  # the recorder of the active reference
                obs.on_stage(plan, chain)
        t_stage = robot.time()
        info: dict[str, Any] = {}
        reason, records = servo(robot, chain, controller, cfg.loop, T_w_e0_true=plan.T_w_target,
                                observers=[log, *(_Shifted(o, k0, t0) for o in observers)], info=info)
        if reason == "converged" and cfg.loop.settle_s > 0:
            reason = _guarded(robot, lambda r=robot: r.advance(cfg.loop.settle_s)) or reason
        e_t, e_R = pose_error(robot.ee_pose(), plan.T_w_target)
        success = False
        if reason == "converged":
            outcome: list[bool] = []

            def task(r=robot, p=plan, out=outcome) -> None:
                out.append(run_linear_task(r, p.T_w_target, p.task))

            reason = _guarded(robot, task) or reason
            success = bool(outcome and outcome[0]) and robot.violation is None
        ref = plan.references
        stages.append(StageResult(plan.name, reason, len(records), e_t, e_R, success, ref,
                                  [(ref[a], ref[b], why) for a, b, why in chain.switches], active, records))
        k0 += len(records)
        t0 += robot.time() - t_stage
        if not success:
            break
        if plan.grasp is not None:
            plan.grasp.apply()
        if plan.retreat_mm > 0:
            axis = -np.asarray(plan.task.axis_e, dtype=np.float64)
            stop = move_linear(robot, LinearTask(axis_e=tuple(axis), length_mm=plan.retreat_mm,
                                                 speed_mm_s=plan.task.speed_mm_s))
            if stop is not None:
                stages[-1].reason, stages[-1].success = f"retreat: {stop}", False
                break
    done = len(stages) == len(plans) and all(s.success for s in stages)
    return {"seed": seed, "success": done, "stages": stages, "wall_s": time.perf_counter() - wall,
            "start_e_t_mm": None if start_error is None else start_error[0],
            "start_e_R_deg": None if start_error is None else start_error[1], "start_covisibility": start_covisibility}


def _start_covisibility(plan: StagePlan, frame, grid_px: int) -> dict[str, float] | None:
    """How much the start view shares with the stage's target reference, and with the chain's best reference
    (mutual covisibility at the true poses): what a learned estimator would have to read there."""
    if frame.depth is None or frame.T_w_c is None:
        return None
    demo = plan.demo
    scores = [mutual_covisibility(frame.depth, frame.T_w_c, demo.frames[i].depth, demo.T_w_c(i), frame.K, grid_px,
                                  demo.tool_mask()) for i in plan.references]
    return {"target": round(scores[-1], 3), "best": round(max(scores), 3)}


class _ActiveLog(RunObserver):
    """Per step, the demonstration index of the reference the estimate was made against."""

    def __init__(self, plan: StagePlan, chain: ChainEstimator, out: list[int]) -> None:
        self.plan, self.chain, self.out = plan, chain, out

    def on_step(self, record: StepRecord, frame, estimate) -> None:
        info = getattr(estimate, "info", None) or {}
        index = info.get("reference_index", self.chain.active)
        self.out.append(self.plan.references[index])
