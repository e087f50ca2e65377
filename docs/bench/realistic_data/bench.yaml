# VGM-VS under the realism profile with its fine-tune made from a spiral collected under the same profile, beside
# the realistic Table I's artifact (collected on the ideal simulator). RAM insertion's pose cells and the cable
# scenes' Large cell, 10 trials a cell, the seeds of configs/bench/table1_realistic.yaml. The artifacts it reads
# are made by (docs/realism.md, "Adapting on the realistic camera"), for each SCENE:
#   vgmvs collect configs/collect/SCENE.yaml --out runs/realistic_ft/SCENE/data --set capture.thin=18 \
#     --set capture.control_hz=60 --set 'robot.realism={}'
#   vgmvs adapt configs/adapt/finetune_vggt_omega_small_standin.yaml --dataset runs/realistic_ft/SCENE/data \
#     --out runs/realistic_ft/SCENE/finetune.safetensors
#     (cable scenes: --set estimator.checkpoint=models/vggt_omega_small_scenes_cables/model.safetensors)
# then
#   vgmvs bench docs/bench/realistic_data/bench.yaml --trials 10 --workers 2 --out runs/realistic_data
name: "VGM-VS adapted on the realistic camera (realistic profile)"
seed: 0
loop: {rate_hz: 30, tau_t_mm: 0.3, tau_R_deg: 0.3, timeout_s: 60, settle_s: 0.2}
settings:
  small: {label: Small, eval_type: Init. pose pert., perturbation: small, trials: 10}
  large: {label: Large, eval_type: Init. pose pert., perturbation: large, trials: 10}
methods:
  vgmvs_ft: &ft
    label: "VGM-VS, fine-tuned on ideal images"
    weights: "VGGT-Ω small preset, task-scene stand-in + camera head and hand–eye fine-tuned on the ideal spiral"
    estimator: {type: vggt_omega, checkpoint: models/vggt_omega_small_scenes/model.safetensors, long_side: 160,
                threads: 1}
    adapter: {type: finetune, path: "artifacts/{task}/standin/finetune.safetensors"}
    controller: {type: pbvs}
  vgmvs_ft_real:
    <<: *ft
    label: "VGM-VS, fine-tuned on realistic images"
    weights: "the same stand-in, camera head and hand–eye fine-tuned on a spiral collected under the profile"
    adapter: {type: finetune, path: "runs/realistic_ft/{task}/finetune.safetensors"}
  vgmvs_ft_capture:
    <<: *ft
    label: "VGM-VS, ideal fine-tune, command_from: capture"
    loop: {command_from: capture}
  vgmvs_ft_real_capture:
    <<: *ft
    label: "VGM-VS, realistic fine-tune, command_from: capture"
    adapter: {type: finetune, path: "runs/realistic_ft/{task}/finetune.safetensors"}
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
    methods: [vgmvs_ft, vgmvs_ft_real, vgmvs_ft_capture, vgmvs_ft_real_capture]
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
    methods: [vgmvs_ft, vgmvs_ft_real, vgmvs_ft_capture, vgmvs_ft_real_capture]
    overrides:  # the cable scenes' own stand-in
      vgmvs_ft: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft_real: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft_capture: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft_real_capture: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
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
    methods: [vgmvs_ft, vgmvs_ft_real, vgmvs_ft_capture, vgmvs_ft_real_capture]
    overrides:  # the cable scenes' own stand-in
      vgmvs_ft: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft_real: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft_capture: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
      vgmvs_ft_real_capture: {estimator: {checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors}}
plot: {task: ram_insertion, setting: large, trial: 0}
