# The `vgmvs learn` recipe of a stand-in that reads correspondences: where each of the anchor's patches is in the
# current view (vgmvs_vggt/correspondence.py), the pose by PnP on the anchor's depth, metric, no adapter.
#   vgmvs learn configs/peg_board_oracle.yaml --out runs/learn/peg_board_corr --budget-min 25 --recipe learn/correspondences
# One training stage (scene-train's train.objective: correspondences), no on-loop round, no spiral, no adapter; the
# anchor is recorded with its depth (a depth camera: every simulated one) and, in simulation, the views' tool mask.
# DIR/run.yaml: estimator {type: vggt_omega, checkpoint: model.safetensors, anchored: true, anchor: <name>,
# reading: correspondences, long_side: 160, threads: 1} and no adapter section.
#
# The numbers are the measured probe's (docs/new_scene.md; on the peg board: 10 + 3 orbit + 2
# approach shards of 500 views, 1 held-out shard): aggregator lr 2e-4 and a new head at 1e-3, constant, AdamW
# weight decay 1e-4, batch 16, the anchor always frame 0, no jitter, no occluders, no pure rotations.
# The probe ran two stages (20 min of the plain Huber, then 14 min relative with 5 % identity pairs); this one stage
# does both (ε 30 -> 0.2 px, p_identity 0.05). Measured by `vgmvs learn runs/heldout/run_ref0.yaml --budget-min 25`
# at RAM insertion's held-out ref0 (121° of yaw from the shipped anchor): 50.0 CPU-minutes, then 9/10 small and
# 10/10 large starts within 1 mm / 0.5° on the arm (docs/scene_map.md).

# A `vgmvs pretrain scene-train` config without data.tasks, data.model_hw and train.time_budget_min (learn sets
# them, as for configs/learn/target.yaml). DIR/pretrain.yaml is the config it writes.
pretrain:
  data:
    seed: 0
    shards_per_task: 10
    views_per_shard: 500
    p_approach: 0.35
    t_local_m: [0.0002, 0.06]
    r_local_deg: [0.02, 10.0]
    forward_limit_m: 0.02
    t_approach_m: [0.02, 0.32]
    r_approach_deg: [0.1, 32.0]
  val_shards_per_task: 1
  extra_data:
    orbit:  # dense near-goal orbits: the translation-plus-tilt motions about the target
      seed: 1
      shards_per_task: 3
      views_per_shard: 500
      p_orbit: 0.7
      p_approach: 0.0
      t_local_m: [0.0002, 0.02]
      r_local_deg: [0.02, 3.0]
      t_orbit_m: [0.0003, 0.03]
      r_orbit_deg: [0.02, 1.0]
    approach:  # the coarse regime of large starts
      seed: 2
      shards_per_task: 2
      views_per_shard: 500
      p_approach: 1.0
      t_approach_m: [0.1, 0.32]
      r_approach_deg: [8.0, 40.0]
  train:
    init: models/vggt_omega_small_scenes/model.safetensors  # the shipped stand-in; --init replaces it
    objective: correspondences  # the aggregator and a new correspondence head; the camera head is not trained
    batch_size: 16
    lr: 2.0e-4  # the aggregator's
    head_lr: 1.0e-3  # the correspondence head's
    weight_decay: 1.0e-4
    warmup_steps: 0
    lr_schedule: constant
    grad_clip: null
    huber_px: 2.0  # the flow term's Huber delta (px at the model input)
    eps_flow_px: [30.0, 0.2]  # each sample's flow error / (its mean true flow + ε), ε annealed 30 -> 0.2 px
    anneal_fraction: 0.6
    ce_weight: 0.5  # cross-entropy of the correlation against the current patch that holds each label
    p_identity: 0.05  # the anchor against itself (labels: the patch centres)
    p_swap: 0.0  # the anchor is always frame 0 (scene-train refuses more)
    p_rotation: 0.0
    p_occluder: 0.0
    photometric_jitter: false
    threads: 2
    eval_minutes: 6.0  # the held-out curve's spacing (training minutes); each evaluation's time comes on top
    eval_views: 500  # EPE and PnP poses of the held-out views
    checkpoint_minutes: 3.0  # what an interrupted run loses at most

workers: 2  # processes rendering the views (simulation)

rounds: []  # no on-loop round

# the estimator of DIR/run.yaml when the run config has no vggt_omega one (learn sets checkpoint, anchored, anchor;
# the reading is the model's, so a run config's own `reading` or `symmetric` does not carry over)
estimator: {type: vggt_omega, reading: correspondences, long_side: 160, threads: 1}

# the reading is metric: no spiral, no adapter (learn skips both steps; the card says so)
spiral: null
capture: null
adapters: {}
run_adapter: null

# wall minutes of the steps other than training; the training gets --budget-min less their sum
estimate:  # measured by `vgmvs learn` at RAM insertion's held-out ref0 (configs/learn/target.yaml), 2-core machine
  render_views_per_s: 35.0  # 8 000 views here: 3.8 min on 2 processes
  s_per_start: 2.7  # unused: no on-loop round
  anchor_min: 0.1  # the anchor and its tool mask
  spiral_min: 0.0  # unused: no spiral
  adapter_min: {}

# On a real cell the arm records the views (merged over the values above). The correspondence reading needs the
# anchor's depth: a cell camera without depth gets a flat reference depth at the standoff (cell_views.py), which
# is wrong wherever the scene is not flat, and an anchor without depth the estimator refuses.
cell:
  pretrain:
    data: {shards_per_task: 2, views_per_shard: 150}  # PLACEHOLDER: as many views as the cell's time allows
    extra_data:
      orbit: {shards_per_task: 1, views_per_shard: 150}
      approach: {shards_per_task: 1, views_per_shard: 100}
  settle_s: 0.3
  max_draws_per_view: 20
  spiral: {}
  capture: {}
  estimate:
    s_per_view: 2.0  # PLACEHOLDER: seconds per recorded view on your cell (move + settle + capture); measure it
    spiral_min: 0.0  # unused: no spiral
