# The realistic profile's frame delay against loop.command_from (docs/loop.md): the paper's rule ("current",
# the increment applied to the TCP pose when the command is sent) beside "capture" (applied to the pose at the
# frame's exposure, where the estimate was measured). RAM insertion's pose cells and the cable scenes' Large cell,
# the realistic robot and the methods of configs/bench/table1_realistic.yaml (same seeds, artifacts and
# checkpoints):
#   vgmvs bench docs/bench/realistic_capture/bench.yaml --trials 10 --workers 1 --out runs/realistic_capture
name: "The frame delay and loop.command_from (realistic profile)"
seed: 0
loop: {rate_hz: 30, tau_t_mm: 0.3, tau_R_deg: 0.3, timeout_s: 60, settle_s: 0.2}
settings:
  small: {label: Small, eval_type: Init. pose pert., perturbation: small, trials: 10}
  large: {label: Large, eval_type: Init. pose pert., perturbation: large, trials: 10}
methods:
  orb_ibvs: &orb
    label: ORB-IBVS
    weights: "none (OpenCV ORB keypoints and descriptors)"
    estimator: {type: orb_ibvs, geometric: homography, grid: [8, 8], per_cell: 4, tool_mask: {auto: true}}
    controller: {type: ibvs, gain: 30.0, interaction: current, max_linear_speed: 0.1, max_angular_speed: 0.5}
  orb_ibvs_capture:
    <<: *orb
    label: "ORB-IBVS, command_from: capture"
    loop: {command_from: capture}
  vgmvs_ft: &ft
    label: VGM-VS
    weights: "VGGT-Ω small preset, task-scene stand-in + camera head and hand–eye fine-tuned per scene"
    estimator: {type: vggt_omega, checkpoint: models/vggt_omega_small_scenes/model.safetensors, long_side: 160,
                threads: 1}
    adapter: {type: finetune, path: "artifacts/{task}/standin/finetune.safetensors"}
    controller: {type: pbvs}
  vgmvs_ft_capture:
    <<: *ft
    label: "VGM-VS, command_from: capture"
    loop: {command_from: capture}
  oracle: &oracle
    label: Oracle (ground truth)
    weights: "none: the simulator's ground-truth relative pose"
    estimator: {type: oracle}
    controller: {type: pbvs}
  oracle_capture:
    <<: *oracle
    label: "Oracle, command_from: capture"
    loop: {command_from: capture}
tasks:
  ram_insertion:
    label: RAM insertion
    scene: {type: pybullet_scene, name: ram_insertion}
    robot:
      type: pybullet_thor
      gripper_opening: 0.004
      camera: {height: 240, width: 320, renderer: tiny}
      mount_error_mm: [2.0, -1.0, 1.5]
      mount_error_deg: [0.5, -0.3, 0.4]
      realism: {}
    settings: [small, large]
    methods: [oracle, oracle_capture, vgmvs_ft, vgmvs_ft_capture, orb_ibvs, orb_ibvs_capture]
  cable_picking:
    label: Cable picking
    scene: {type: pybullet_scene, name: cable_picking}
    robot:
      type: pybullet_panda
      gripper_opening: 0.04
      camera: {height: 240, width: 320, renderer: tiny}
      mount_error_mm: [2.0, -1.0, 1.5]
      mount_error_deg: [0.5, -0.3, 0.4]
      realism: {}
    settings: [large]
    methods: [oracle, oracle_capture, vgmvs_ft, vgmvs_ft_capture, orb_ibvs, orb_ibvs_capture]
    overrides:  # the cable scenes' own stand-in
      vgmvs_ft: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft_capture: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
  cable_insertion:
    label: Cable insertion
    scene: {type: pybullet_scene, name: cable_insertion}
    robot:
      type: pybullet_panda
      gripper_opening: 0.012
      camera: {height: 240, width: 320, renderer: tiny}
      mount_error_mm: [2.0, -1.0, 1.5]
      mount_error_deg: [0.5, -0.3, 0.4]
      realism: {}
    settings: [large]
    methods: [oracle, oracle_capture, vgmvs_ft, vgmvs_ft_capture, orb_ibvs, orb_ibvs_capture]
    overrides:  # the cable scenes' own stand-in
      vgmvs_ft: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft_capture: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
plot: {task: ram_insertion, setting: large, trial: 0}
