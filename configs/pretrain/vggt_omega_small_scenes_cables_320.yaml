# The cable scenes' stand-in at the camera's full resolution (240x320 model input, long_side 320), stage L:
#   vgmvs pretrain scene-data  configs/pretrain/vggt_omega_small_scenes_cables_320.yaml --out runs/standin_l
#   vgmvs pretrain scene-train configs/pretrain/vggt_omega_small_scenes_cables_320.yaml --out runs/standin_l
# Why: the cable scenes are flat, untextured polygons (seen from above: a grey holder and a cable on a dark-green mat of 5 % contrast noise; a
# laptop whose ports sit just above the gripper). At 128x160 the false fixed points of the 128x160 model
# (10-30 mm / 2-8 deg from the goal) differ from the reference by 1-2 px edge shifts; at 240x320 by 2-4 px.
# The samplers and seeds are those of vggt_omega_small_scenes_cables.yaml, fewer shards (a 240x320 training
# step costs 4x a 128x160 one, so fewer pairs are drawn in the same hours). Starts from the 128x160 model
# (DINOv3 RoPE: any grid). Measured 2026-12-17 (stage L, 60 min, 1 986 steps;
# models/vggt_omega_small_scenes_cables/MODEL_CARD.md, History, item 12):
# held-out not better than the 128x160 model's on the same poses (better only in the largest bins), the same
# premature stops on the arm, 3x the estimate time (55 ms). Not shipped.
data:
  tasks:
    cable_picking: configs/cable_picking.yaml
    cable_insertion: configs/cable_insertion.yaml
  seed: 0
  shards_per_task: 10
  views_per_shard: 500
  model_hw: [240, 320]
  p_approach: 0.35
  t_local_m: [0.0002, 0.06]
  r_local_deg: [0.02, 10.0]
  forward_limit_m: 0.02
  t_approach_m: [0.02, 0.32]
  r_approach_deg: [0.1, 32.0]
val_shards_per_task: 2
extra_data:
  orbit:
    seed: 1
    shards_per_task: 5
    views_per_shard: 500
    p_orbit: 0.7
    p_approach: 0.0
    t_local_m: [0.0002, 0.02]
    r_local_deg: [0.02, 3.0]
    t_orbit_m: [0.0003, 0.03]
    r_orbit_deg: [0.02, 1.0]
  approach:
    seed: 2
    shards_per_task: 3
    views_per_shard: 500
    p_approach: 1.0
    t_approach_m: [0.1, 0.32]
    r_approach_deg: [8.0, 40.0]
train:
  init: models/vggt_omega_small_scenes_cables/model.safetensors
  seed: 1
  batch_size: 16
  lr: 0.00015
  time_budget_min: 60
  eps_point_mm: [3.0, 0.3]
  eps_rot_deg: [1.5, 0.3]
  anneal_fraction: 0.6
  p_rotation: 0.35
  rot_weight: 0.5
  eval_minutes: 20
  eval_views: 500
  threads: 2
