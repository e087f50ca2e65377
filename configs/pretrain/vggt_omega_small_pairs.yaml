# The pair-reading stand-in: one model for the three task scenes, trained on references drawn over
# each task's workspace (never on the task's own reference, nor on the held-out references):
#   vgmvs pretrain scene-train configs/pretrain/vggt_omega_small_pairs.yaml --out runs/pairs
# Rerunning the same command resumes both the rendering and the training. The curve in eval_log.jsonl is the
# held-out references' (seed + 1_000_003); "canonical" beside it is each task's own reference (the bench's).
data:
  # each task's run config: its scene and the robot that servos in it, with that robot's real camera mount
  tasks:
    ram_insertion: configs/ram_insertion.yaml
    cable_picking: configs/cable_picking.yaml
    cable_insertion: configs/cable_insertion.yaml
  seed: 0
  views_per_shard: 200  # the tasks' own held-out views (val: 2 shards a task); they are not trained on
  model_hw: [128, 160]
val_shards_per_task: 2
references:
  seed: 10
  shards_per_task: 96  # training references per task
  val_shards_per_task: 8  # held-out references per task
  views_per_reference: 40
  spread:  # the targets a user could teach in the task's workspace
    along_mm: 45.0
    across_mm: 25.0
    p_other_part: 0.25
    standoff: [0.5, 2.0]
    yaw_deg: 180.0
    tilt_deg: 15.0
  views:  # the cluster around each reference: local offsets, approach starts (up to 32 cm, 32 deg), orbits
    p_approach: 0.3
    p_orbit: 0.3
    t_local_m: [0.0002, 0.06]
    r_local_deg: [0.02, 10.0]
    t_approach_m: [0.02, 0.32]
    r_approach_deg: [0.1, 32.0]
    t_orbit_m: [0.0003, 0.03]
    r_orbit_deg: [0.02, 1.0]
  p_moved: 0.25  # moved-target shards: the dynamic body displaced 0-70 mm, yaw +-10 deg in every view
  moved_mm: [0.0, 70.0]
  moved_yaw_deg: 10.0
train:
  init: models/vggt_omega_small_scenes/model.safetensors  # stage H2 (RAM insertion)
  seed: 24
  batch_size: 24
  lr: 0.0002
  time_budget_min: 90
  p_identity: 0.05
  p_view_pair: 0.25
  p_canonical: 0.0
  # start absolute: a small ε collapses rotation (models/vggt_omega_small_scenes/MODEL_CARD.md, History, item 1)
  eps_point_mm: [200.0, 0.5]
  eps_rot_deg: [20.0, 0.3]
  anneal_fraction: 0.8
  rot_weight: 0.5
  eval_minutes: 10
  eval_views: 200
  checkpoint_minutes: 3
  threads: 2
