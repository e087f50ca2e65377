# The task-scene stand-in for VGGT-Ω pre-training (models/vggt_omega_small_scenes/MODEL_CARD.md):
#   vgmvs pretrain scene-train configs/pretrain/vggt_omega_small_scenes.yaml --out runs/standin
# Rerunning the same command resumes both the rendering and the training.
data:
  # the task's run config: its scene and the robot that servos in it, with that robot's real camera mount
  # (mount_error: the calibration the loop uses is off by it). The views are what this robot's own camera sees,
  # so its reference image is the one the loop gets (a model trained on another mount's reference stops short).
  tasks:
    ram_insertion: configs/ram_insertion.yaml
    cable_picking: configs/cable_picking.yaml
    cable_insertion: configs/cable_insertion.yaml
  seed: 0
  shards_per_task: 24
  views_per_shard: 500
  model_hw: [128, 160]
  p_approach: 0.35
  t_local_m: [0.0002, 0.06]
  r_local_deg: [0.02, 10.0]
  forward_limit_m: 0.02
  t_approach_m: [0.02, 0.32]
  r_approach_deg: [0.1, 32.0]
val_shards_per_task: 2
extra_data:
  orbit:  # dense near-goal views: 70 % orbits (tilt about a pivot on the optical axis), 30 % local <= 2 cm / 3 deg
    seed: 1
    shards_per_task: 12
    views_per_shard: 500
    p_orbit: 0.7
    p_approach: 0.0
    t_local_m: [0.0002, 0.02]
    r_local_deg: [0.02, 3.0]
    t_orbit_m: [0.0003, 0.03]
    r_orbit_deg: [0.02, 1.0]
  approach:  # far, tilted starts like the benchmark's large ones (15-30 cm, 15-30 deg after look-at), denser
    seed: 2
    shards_per_task: 6
    views_per_shard: 500
    p_approach: 1.0
    t_approach_m: [0.1, 0.32]
    r_approach_deg: [8.0, 40.0]
train:
  init: models/vggt_omega_small_sim/model.safetensors
  batch_size: 24
  lr: 0.0003
  time_budget_min: 60
  eps_point_mm: [20.0, 0.3]
  eps_rot_deg: [3.0, 0.3]
  rot_weight: 0.5
  threads: 2
