# VGM-VS end to end: both VGM-VS variants with the task-scene stand-in, every task scene, small
# and large perturbations, the paper's protocol (non-convergent after 60 s of simulated time), plus the
# premature-convergence guard table.
#   vgmvs bench configs/bench/vgmvs_e2e.yaml --settings large --trials 20 --workers 2 --out runs/vgmvs_e2e
# Needs models/vggt_omega_small_scenes/model.safetensors and artifacts/<task>/standin/{sim3.json,
# finetune.safetensors} (artifacts.yaml; docs/end_to_end.md).
name: 'VGM-VS end to end with the task-scene stand-in: small and large perturbations, 3 scenes'
seed: 0
loop:
  rate_hz: 30
  tau_t_mm: 0.3
  tau_R_deg: 0.3
  timeout_s: 60
  settle_s: 0.2
settings:
  small:
    label: Small
    eval_type: Init. pose pert.
    perturbation: small
    trials: 20
  large:
    label: Large
    eval_type: Init. pose pert.
    perturbation: large
    trials: 20
methods:
  vgmvs_sim3:
    label: VGM-VS w/o FT
    weights: VGGT-Ω small preset, task-scene stand-in (models/vggt_omega_small_scenes) + Sim(3) fitted per scene
    estimator: &id001
      type: vggt_omega
      checkpoint: models/vggt_omega_small_scenes/model.safetensors
      long_side: 160
      threads: 1
      anchored: true  # read against the model's anchor view of the task (docs/stand_in.md)
      anchor: "{task}"
    adapter:
      type: sim3
      path: artifacts/{task}/standin/sim3.json
    controller:
      type: pbvs
  vgmvs_ft:
    label: VGM-VS
    weights: VGGT-Ω small preset, task-scene stand-in + camera head and hand–eye fine-tuned per scene
    estimator: *id001
    adapter:
      type: finetune
      path: artifacts/{task}/standin/finetune.safetensors
    controller:
      type: pbvs
tasks:
  ram_insertion:
    label: RAM insertion
    scene:
      type: pybullet_scene
      name: ram_insertion
    robot:
      type: pybullet_thor
      gripper_opening: 0.004
      camera:
        height: 240
        width: 320
        renderer: tiny
      mount_error_mm:
      - 2.0
      - -1.0
      - 1.5
      mount_error_deg:
      - 0.5
      - -0.3
      - 0.4
    settings:
    - small
    - large
    methods:
    - vgmvs_sim3
    - vgmvs_ft
  cable_picking:
    label: Cable picking
    scene:
      type: pybullet_scene
      name: cable_picking
    robot:
      type: pybullet_panda
      gripper_opening: 0.04
      camera:
        height: 240
        width: 320
        renderer: tiny
      mount_error_mm:
      - 2.0
      - -1.0
      - 1.5
      mount_error_deg:
      - 0.5
      - -0.3
      - 0.4
    settings:
    - small
    - large
    methods:
    - vgmvs_sim3
    - vgmvs_ft
    overrides:  # the cable scenes' own stand-in (models/vggt_omega_small_scenes_cables/MODEL_CARD.md)
      vgmvs_sim3:
        estimator:
          checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors
      vgmvs_ft:
        estimator:
          checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors
  cable_insertion:
    label: Cable insertion
    scene:
      type: pybullet_scene
      name: cable_insertion
    robot:
      type: pybullet_panda
      gripper_opening: 0.012
      camera:
        height: 240
        width: 320
        renderer: tiny
      mount_error_mm:
      - 2.0
      - -1.0
      - 1.5
      mount_error_deg:
      - 0.5
      - -0.3
      - 0.4
    settings:
    - small
    - large
    methods:
    - vgmvs_sim3
    - vgmvs_ft
    overrides:  # the cable scenes' own stand-in (models/vggt_omega_small_scenes_cables/MODEL_CARD.md)
      vgmvs_sim3:
        estimator:
          checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors
      vgmvs_ft:
        estimator:
          checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors
guard:  # beyond the paper: the same trials with the premature-convergence guard, a second table
  loop:
    converge_ticks: 3
plot:
  task: ram_insertion
  setting: large
  trial: 0
