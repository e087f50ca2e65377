"""VGM-VS on the arm, servoing to held-out references: draw them, one scene per reference, its spiral, a bench.

A held-out reference is a target a user could teach somewhere else in the task's scene, drawn by the
reference-set engine (``vgmvs_pretrain.references.sample_reference``: the target moved along and across the
target object or onto another part, standoff 0.5-2x, any yaw about the approach axis, tilts up to 15 deg) with a
seed no training run uses. On the arm it is the task's scene YAML with another ``target`` (the TCP pose whose
camera, by the robot's true mount, is the reference camera) and ``look_at``, so collect, adapt and bench run on
it unchanged. Draws the arm cannot stand at (a collision, out of reach) are redrawn. Into OUT it writes:

* ``scenes/TASK_refK.yaml`` and ``collect/TASK_refK.yaml`` (the paper's spiral around the new target);
* ``bench.yaml``: anchored VGM-VS against every held-out reference, four ways:
  ``map_sim3`` / ``map_ft`` the scene map alone (the task's shipped Sim(3) or fine-tune, nothing recorded at the
  reference: "VGM-VS w/o FT" and "VGM-VS"), ``ref_sim3`` / ``ref_ft`` adapted at the reference (a Sim(3) fit, or
  the camera head and hand-eye fine-tuned on the anchored reading, on the reference's own spiral: the paper's
  per-task step, item 2 of the scene-map issue);
* ``commands.sh``: collect, adapt (timed: ``OUT/adapt_seconds.csv``) and bench, in order.

    python scripts/heldout_bench.py --out OUT [--tasks ram_insertion ...] [--refs 8] [--adapt 0 1]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import yaml

MODELS = {"ram_insertion": "models/vggt_omega_small_scenes/model.safetensors",
          "cable_picking": "models/vggt_omega_small_scenes_cables/model.safetensors",
          "cable_insertion": "models/vggt_omega_small_scenes_cables/model.safetensors"}
SEED = 33_033  # the held-out draw; the (removed) reference-set training data used seeds 10 and 10 + 1_000_003


def variant_scene(scene_yaml: Path, rig, T_w_c0: np.ndarray, look_at: np.ndarray, name: str) -> dict:
    """The scene YAML's content with the target and look-at point of another reference camera."""
    from scipy.spatial.transform import Rotation

    from vgmvs import se3

    spec = yaml.safe_load(scene_yaml.read_text())
    body = spec["target"].get("relative_to")
    T_w_b = np.eye(4) if body is None else rig.scene._T_nominal[body]
    T_b_e0 = se3.inv(T_w_b) @ T_w_c0 @ se3.inv(rig.T_e_c)
    p_b = (se3.inv(T_w_b) @ np.append(look_at, 1.0))[:3]
    rpy = Rotation.from_matrix(T_b_e0[:3, :3]).as_euler("xyz", degrees=True)
    spec["name"] = name
    spec["description"] = f"{spec.get('description', '')} (held-out reference {name})"
    spec["target"] = {"relative_to": body, "position": [round(float(v), 6) for v in T_b_e0[:3, 3]],
                      "rpy_deg": [round(float(v), 4) for v in rpy]}
    spec["look_at"] = {"relative_to": body, "position": [round(float(v), 6) for v in p_b]}
    return spec


def reachable(run_config: Path, scene_path: Path) -> str | None:
    """None if the robot of ``run_config`` can stand at the scene's target without a collision, else why not."""
    from vgmvs.config import load_run_config
    from vgmvs.runner import build_components
    from vgmvs.types import RobotError

    cfg = load_run_config(run_config, [f"scene.path={scene_path}", "scene.name=null", "estimator.anchored=false"])
    parts = build_components(cfg)
    try:
        T = parts.scene.target_ee_pose()
        why = parts.robot.check_start(T, parts.scene.look_at_point())
        if why:
            return why
        parts.robot.reset(T)
        parts.robot.capture()
    except RobotError as err:
        return str(err)
    finally:
        parts.close()
    return None


def estimator_section(task: str) -> dict:
    return {"type": "vggt_omega", "checkpoint": MODELS[task], "long_side": 160, "threads": 1, "anchored": True,
            "anchor": task}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--tasks", nargs="+", default=list(MODELS))
    ap.add_argument("--refs", type=int, default=8, help="held-out references per task")
    ap.add_argument("--adapt", type=int, nargs="*", default=[0, 1],
                    help="which references of each task get the per-reference adaptation (collect + adapt)")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--finetune-config", default="configs/adapt/finetune_standin_reference.yaml",
                    help="the fine-tune recipe run on each reference's spiral")
    ap.add_argument("--thin", type=int, default=4, help="collect: keep every n-th frame of the 90 Hz spiral")
    args = ap.parse_args()

    from vgmvs_pretrain.config import ReferenceSpread
    from vgmvs_pretrain.references import approach_axis_w, other_parts, sample_reference
    from vgmvs_pretrain.scene_rig import TaskSceneRig

    from vgmvs.resources import folder

    out = Path(args.out).resolve()
    for sub in ("scenes", "collect", "sim3", "ft", "data"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    configs = folder("configs")
    spread = ReferenceSpread()
    bench_tasks: dict = {}
    commands = ["set -e", f'echo "reference,step,seconds" > {out}/adapt_seconds.csv']
    for t_index, task in enumerate(args.tasks):
        run_config = configs / f"{task}.yaml"
        rig = TaskSceneRig(str(run_config))
        try:
            scene_yaml = folder("scenes") / f"{task}.yaml"
            parts = other_parts(rig.scene, rig.look_at, spread.other_part_max_m)
            axis_w = approach_axis_w(rig)
            rng = np.random.default_rng([SEED, t_index])
            k, draws = 0, 0
            while k < args.refs and draws < 20 * args.refs:
                draws += 1
                ref = sample_reference(rig.T_w_c0, rig.T_e_c, rig.look_at, axis_w, parts, spread, rng)
                name = f"{task}_ref{k}"
                scene_path = out / "scenes" / f"{name}.yaml"
                scene_path.write_text(f"# held-out reference {k} of {task} ({ref.kind}), scripts/heldout_bench.py\n"
                                      + yaml.safe_dump(variant_scene(scene_yaml, rig, ref.T_w_c0, ref.look_at, name),
                                                       sort_keys=False))
                problem = reachable(run_config, scene_path)
                if problem:
                    print(f"{name} ({ref.kind}): redrawn, the arm cannot be at its target: {problem}")
                    continue
                print(f"{name} ({ref.kind}): ok")
                methods = ["map_sim3", "map_ft"] + (["ref_sim3", "ref_ft"] if k in args.adapt else [])
                bench_tasks[name] = {
                    "label": f"{task} held-out ref {k} ({ref.kind})",
                    "scene": {"type": "pybullet_scene", "path": str(scene_path)},
                    "robot": yaml.safe_load(run_config.read_text())["robot"],
                    "settings": ["small", "large"], "methods": methods,
                    "overrides": {m: {"estimator": estimator_section(task)} for m in methods}
                    | {"map_sim3": {"estimator": estimator_section(task),
                                    "adapter": {"type": "sim3", "path": f"artifacts/{task}/standin/sim3.json"}},
                       "map_ft": {"estimator": estimator_section(task),
                                  "adapter": {"type": "finetune",
                                              "path": f"artifacts/{task}/standin/finetune.safetensors"}}}}
                if k in args.adapt:
                    collect = yaml.safe_load((configs / "collect" / f"{task}.yaml").read_text())
                    collect["scene"] = {"type": "pybullet_scene", "path": str(scene_path)}
                    collect.setdefault("capture", {})["thin"] = args.thin
                    # frames near the target and rotations about it (configs/adapt/finetune_standin_reference.yaml)
                    collect["spiral"].update(pace="geometric", rotation_jitter_deg=4.0)
                    (out / "collect" / f"{name}.yaml").write_text(yaml.safe_dump(collect, sort_keys=False))
                    data = out / "data" / name
                    est = [f"--set estimator.checkpoint={MODELS[task]}", "--set estimator.anchored=true",
                           f"--set estimator.anchor={task}"]
                    for step, cmd in (
                            ("collect", f"vgmvs collect {out / 'collect' / (name + '.yaml')} --out {data}"),
                            ("sim3", f"vgmvs adapt configs/adapt/sim3_vggt_omega_small.yaml --dataset {data} "
                                     f"{' '.join(est)} --out {out / 'sim3' / (name + '.json')}"),
                            ("finetune", f"vgmvs adapt {args.finetune_config} --dataset {data} {' '.join(est)} "
                                         f"--out {out / 'ft' / (name + '.safetensors')}")):
                        commands += [f"s=$(date +%s.%N); {cmd}",
                                     f'echo "{name},{step},$(echo "$(date +%s.%N) - $s" | bc)" >> '
                                     f"{out}/adapt_seconds.csv"]
                k += 1
        finally:
            rig.close()
    estimator = {"type": "vggt_omega", "checkpoint": MODELS["ram_insertion"], "long_side": 160, "threads": 1,
                 "anchored": True}
    bench = {"name": "Anchored VGM-VS servoing to held-out references", "seed": 33,
             "loop": {"rate_hz": 30, "tau_t_mm": 0.3, "tau_R_deg": 0.3, "timeout_s": 20, "settle_s": 0.2},
             "settings": {"small": {"label": "Small", "eval_type": "Held-out reference", "perturbation": "small",
                                    "trials": args.trials},
                          "large": {"label": "Large", "eval_type": "Held-out reference", "perturbation": "large",
                                    "trials": args.trials}},
             "methods": {
                 "map_sim3": {"label": "VGM-VS w/o FT, map alone", "weights": "the scene's stand-in",
                              "estimator": estimator, "adapter": {"type": "sim3"}},
                 "map_ft": {"label": "VGM-VS, map alone", "weights": "the scene's stand-in",
                            "estimator": estimator, "adapter": {"type": "finetune"}},
                 "ref_sim3": {"label": "VGM-VS w/o FT, Sim(3) at the reference", "weights": "the scene's stand-in",
                              "estimator": estimator,
                              "adapter": {"type": "sim3", "path": str(out / "sim3") + "/{task}.json"}},
                 "ref_ft": {"label": "VGM-VS, fine-tuned at the reference", "weights": "the scene's stand-in",
                            "estimator": estimator,
                            "adapter": {"type": "finetune", "path": str(out / "ft") + "/{task}.safetensors"}}},
             "tasks": bench_tasks}
    (out / "bench.yaml").write_text(yaml.safe_dump(bench, sort_keys=False))
    commands.append(f"vgmvs bench {out / 'bench.yaml'} --workers 2 --out {out / 'bench'} --resume")
    (out / "commands.sh").write_text("\n".join(commands) + "\n")
    print(f"wrote {len(bench_tasks)} held-out scenes; run: bash {out / 'commands.sh'}")


if __name__ == "__main__":
    main()
