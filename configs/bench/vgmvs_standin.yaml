# VGM-VS with the task-scene stand-in (models/vggt_omega_small_scenes/MODEL_CARD.md): both variants
# in RAM insertion, the scene the stand-in has been trained for so far, small and large perturbations, the
# paper's protocol (non-convergent after 60 s of simulated time), plus the premature-convergence guard table.
#   vgmvs bench configs/bench/vgmvs_standin.yaml --settings large --trials 20 --workers 2 --out runs/vgmvs_standin
name: 'VGM-VS with the task-scene stand-in: RAM insertion, small and large perturbations'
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
    estimator: &standin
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
    estimator: *standin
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
      mount_error_mm: [2.0, -1.0, 1.5]
      mount_error_deg: [0.5, -0.3, 0.4]
    settings: [small, large]
    methods: [vgmvs_sim3, vgmvs_ft]
guard:
  loop: {converge_ticks: 3}
plot:
  task: ram_insertion
  setting: large
  trial: 0
