# The cable scenes' stand-in with the dense auxiliary loss: stage D2 of models/vggt_omega_small_scenes_cables
# (2026-12-19; its model card has the measured figures, and its History item 13):
#   vgmvs pretrain scene-data  configs/pretrain/vggt_omega_small_scenes_cables_depth.yaml --out runs/standin_d2 --workers 2
#   vgmvs pretrain scene-dagger configs/pretrain/vggt_omega_small_scenes_cables_depth.yaml --weights MODEL \
#     --out runs/standin_d2 --name dagger_k --shards 12 --starts-per-shard 10 --seed 301 --workers 2
#   vgmvs pretrain scene-train configs/pretrain/vggt_omega_small_scenes_cables_depth.yaml --out runs/standin_d2 \
#     --workers 2 --set "extra_views=[dagger_k]" --set "train.view_weights={dagger_k: 0.3}" --set train.time_budget_min=55
# (D2 started from stage K, which was the shipped file then.) Stages D3 to D7 (D7: the shipped file since
# 2026-12-20) added five more scene-dagger rounds (--seed 302, 303, then 305, 306, 307 with --kind-probs 0.1 0.3 0.6),
# each driven by the stage before, with short scene-train runs from it (the model card has the commands). train.init names the shipped file, so a rerun is
# a further stage.
# Why: the cable scenes are flat, weakly textured polygons; a tilt and the sideways move that keeps the target
# in place differ there only by perspective. VGGT learns geometry from dense depth and point supervision; here
# the VGGT-Ω depth head (dropped at servo time) is trained on the simulator's exact depth of every view, so the
# aggregator the camera head reads has to encode each surface's depth. The samplers and seeds are those of
# vggt_omega_small_scenes_cables.yaml, with depth labels (store_depth), so a new --out is needed (shards
# rendered without depth are refused). A pose-only start checkpoint gets a fresh depth head.
data:
  tasks:
    cable_picking: configs/cable_picking.yaml
    cable_insertion: configs/cable_insertion.yaml
  seed: 0
  shards_per_task: 16
  views_per_shard: 500
  model_hw: [128, 160]
  p_approach: 0.35
  t_local_m: [0.0002, 0.06]
  r_local_deg: [0.02, 10.0]
  forward_limit_m: 0.02
  t_approach_m: [0.02, 0.32]
  r_approach_deg: [0.1, 32.0]
  store_depth: true
val_shards_per_task: 2
extra_data:
  orbit:
    seed: 1
    shards_per_task: 8
    views_per_shard: 500
    p_orbit: 0.7
    p_approach: 0.0
    t_local_m: [0.0002, 0.02]
    r_local_deg: [0.02, 3.0]
    t_orbit_m: [0.0003, 0.03]
    r_orbit_deg: [0.02, 1.0]
  approach:
    seed: 2
    shards_per_task: 4
    views_per_shard: 500
    p_approach: 1.0
    t_approach_m: [0.1, 0.32]
    r_approach_deg: [8.0, 40.0]
train:
  init: models/vggt_omega_small_scenes_cables/model.safetensors
  seed: 1
  batch_size: 24
  lr: 0.00015
  time_budget_min: 60
  eps_point_mm: [3.0, 0.3]
  eps_rot_deg: [1.5, 0.3]
  anneal_fraction: 0.6
  p_rotation: 0.35
  rot_weight: 0.5
  depth_weight: 0.5
  eval_minutes: 15
  eval_views: 500
  threads: 2
