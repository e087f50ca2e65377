# Table I under the realistic profile (robot.realism, docs/realism.md): the same grid, methods, seeds and
# artifacts as configs/bench/table1.yaml, with a D405-like camera (noise, motion blur, fixed exposure, lens
# distortion, a slightly wrong K), a frame between capture and command, control latency and joint tracking
# error on every task's robot. Every method of a task servoes the same realistic robot.
#   vgmvs bench configs/bench/table1_realistic.yaml --tasks ram_insertion --methods orb_ibvs,vgmvs_ft \
#     --settings small,large --trials 5 --workers 2 --out runs/table1_realistic --publish docs/bench/realistic
# The VGM-VS artifacts are the ideal bench's (collected and fitted without the profile): a real cell would
# collect its data with its own camera; see docs/realism.md.
# (the paper runs 100 trials per pose-perturbation setting and 20 per scene disturbance: omit --trials)
#
# VGM-VS artifacts: the pre-trained model is the project's task-scene stand-in for VGGT-Ω (`vgmvs pretrain
# scene-train`, models/vggt_omega_small_scenes/MODEL_CARD.md), adapted to each scene with `vgmvs collect` +
# `vgmvs adapt` (sim3 / finetune). Their paths below use {task}, replaced by the task name; artifacts.yaml gives
# the commands that make them.
name: "Table I in simulation, realistic profile (vgmvs)"
seed: 0
loop:  # paper Sec. IV-B: converged below 0.3 mm / 0.3 deg; non-convergent after one minute; 30 Hz
  rate_hz: 30
  tau_t_mm: 0.3
  tau_R_deg: 0.3
  timeout_s: 60
  settle_s: 0.2
# paper Sec. IV-C. The paper does not say where scene-disturbance trials start: here from small perturbations.
settings:
  small: {label: Small, eval_type: Init. pose pert., perturbation: small, trials: 100}
  large: {label: Large, eval_type: Init. pose pert., perturbation: large, trials: 100}
  occlusion_25: {label: 25% occ., eval_type: Scene dist., perturbation: small, disturbance: occlusion_25, trials: 20}
  occlusion_50: {label: 50% occ., eval_type: Scene dist., perturbation: small, disturbance: occlusion_50, trials: 20}
  dynamic: {label: Dynamic, eval_type: Scene dist., perturbation: small, disturbance: dynamic, trials: 20}

methods:  # the same settings as the per-scene run configs (configs/<task>_<method>.yaml)
  orb_ibvs:
    label: ORB-IBVS
    weights: "none (OpenCV ORB keypoints and descriptors)"
    estimator:
      type: orb_ibvs
      geometric: homography  # RANSAC model: with ~10 matches an 8-point F fits outliers too; H (4 points) does not
      grid: [8, 8]           # spatial spread of the kept matches
      per_cell: 4
      tool_mask: {auto: true}  # mask the fingers and the held part (they move with the camera)
    controller:
      type: ibvs
      gain: 30.0             # 1/s; lambda * dt = 1 at 30 Hz
      interaction: current   # L from the current points and depth (the baselines' choice)
      max_linear_speed: 0.1  # m/s
      max_angular_speed: 0.5  # rad/s
  artvs:
    label: ART-VS (dense SIFT)
    weights: "ART-VS with the weight-free dense-SIFT descriptor (not DINOv2: no DINOv2 weights in this project)"
    estimator:
      type: artvs
      descriptor: {type: dense_sift}
      native_hw: [224, 224]  # coarse phase / one tile
      grid: 2                # G x G tiles once the mean pixel error <= tau * initial
      tau: 0.2
      n_pairs: 24
      pairs_per_tile: 12
      tool_mask: {auto: true}
    controller: {type: ibvs, gain: 30.0, interaction: current}
  vgmvs_sim3:
    label: VGM-VS w/o FT
    weights: "VGGT-Ω small preset, task-scene stand-in (models/vggt_omega_small_scenes) + Sim(3) fitted per scene"
    estimator: &vggt
      type: vggt_omega
      checkpoint: models/vggt_omega_small_scenes/model.safetensors  # vgmvs pretrain (see its MODEL_CARD.md)
      long_side: 160  # 240x320 camera -> 128x160 model input, as pre-trained
      threads: 1
      anchored: true  # read against the model's anchor view of the task (docs/stand_in.md)
      anchor: "{task}"
    adapter: {type: sim3, path: "artifacts/{task}/standin/sim3.json"}
    controller: {type: pbvs}
  vgmvs_ft:
    label: VGM-VS
    weights: "VGGT-Ω small preset, task-scene stand-in + camera head and hand–eye fine-tuned per scene"
    estimator: *vggt
    adapter: {type: finetune, path: "artifacts/{task}/standin/finetune.safetensors"}
    controller: {type: pbvs}
  oracle:
    label: Oracle (ground truth)
    weights: "none: the simulator's ground-truth relative pose (the loop's floor, not a method of the paper)"
    estimator: {type: oracle}
    controller: {type: pbvs}

tasks:
  ram_insertion:
    label: RAM insertion
    scene: {type: pybullet_scene, name: ram_insertion}
    robot:
      type: pybullet_thor
      gripper_opening: 0.004  # fingers on the DIMM module
      camera: {height: 240, width: 320, renderer: tiny}
      # the true camera mount differs from the calibrated one (hand–eye error), as in the per-scene configs:
      # the scene datasets were collected with it, and every method servoes with the same robot
      mount_error_mm: [2.0, -1.0, 1.5]
      mount_error_deg: [0.5, -0.3, 0.4]
      realism: &realistic {}  # the full profile with its defaults (plugins/vgmvs_pybullet/realism.py)
    settings: [small, large, occlusion_25, occlusion_50, dynamic]
    methods: [orb_ibvs, artvs, vgmvs_sim3, vgmvs_ft, oracle]
  cable_picking:
    label: Cable picking
    scene: {type: pybullet_scene, name: cable_picking}
    robot:
      type: pybullet_panda
      gripper_opening: 0.04  # open: the fingers straddle the plug during the task motion
      camera: {height: 240, width: 320, renderer: tiny}
      mount_error_mm: [2.0, -1.0, 1.5]
      mount_error_deg: [0.5, -0.3, 0.4]
      realism: *realistic
    settings: [large, dynamic]
    methods: [orb_ibvs, artvs, vgmvs_sim3, vgmvs_ft, oracle]
    overrides:  # the cable scenes' own stand-in (models/vggt_omega_small_scenes_cables/MODEL_CARD.md)
      vgmvs_sim3: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
    notes: "weakly textured: the paper reports the feature baselines as inapplicable (too few correspondences);
      here they run and their failures are counted (reason estimator_failed)."
  cable_insertion:
    label: Cable insertion
    scene: {type: pybullet_scene, name: cable_insertion}
    robot:
      type: pybullet_panda
      gripper_opening: 0.012  # fingers on the plug overmold
      camera: {height: 240, width: 320, renderer: tiny}
      mount_error_mm: [2.0, -1.0, 1.5]
      mount_error_deg: [0.5, -0.3, 0.4]
      realism: *realistic
    settings: [large, dynamic]
    methods: [orb_ibvs, artvs, vgmvs_sim3, vgmvs_ft, oracle]
    overrides:  # the cable scenes' own stand-in (models/vggt_omega_small_scenes_cables/MODEL_CARD.md)
      vgmvs_sim3: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
    notes: "weakly textured: the paper reports the feature baselines as inapplicable (too few correspondences);
      here they run and their failures are counted (reason estimator_failed)."

# no guard table here (table1.yaml has one): the realistic table is Table I's layout only
plot: {task: ram_insertion, setting: large, trial: 0}  # Fig. 3: RAM insertion under large perturbation
