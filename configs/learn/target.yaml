# The recipe of `vgmvs learn`: the stand-in learns a new scene (or a new target in a known scene) from its own views.
#   vgmvs learn configs/peg_board_oracle.yaml --out runs/learn/peg_board --budget-min 60
# Every number of the command is in this file (docs/new_scene.md; a scene-train field left out of `pretrain` takes
# scene-train's default, as DIR/pretrain.yaml lists); `--set recipe.KEY=VALUE` overrides one, e.g.
# `--set recipe.pretrain.train.lr=1e-4`. The recipe is the per-reference probe of docs/scene_map.md (the stand-in
# retrained at a held-out reference, runs/heldout/pretrain_ref7.yaml): 6 + 2 orbit + 1 approach shards of 500 views
# and 1 held-out shard, from the shipped stand-in.

# A `vgmvs pretrain scene-train` config without data.tasks, data.model_hw and train.time_budget_min: learn sets the
# task to the run config, the input size to what the run's estimator reads its camera at, and the training budget
# to --budget-min less the other steps' estimate (below). DIR/pretrain.yaml is the config it writes.
pretrain:
  data:
    seed: 0
    shards_per_task: 6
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
      shards_per_task: 2
      views_per_shard: 500
      p_orbit: 0.7
      p_approach: 0.0
      t_local_m: [0.0002, 0.02]
      r_local_deg: [0.02, 3.0]
      t_orbit_m: [0.0003, 0.03]
      r_orbit_deg: [0.02, 1.0]
    approach:  # the coarse regime of large starts
      seed: 2
      shards_per_task: 1
      views_per_shard: 500
      p_approach: 1.0
      t_approach_m: [0.1, 0.32]
      r_approach_deg: [8.0, 40.0]
  train:
    init: models/vggt_omega_small_scenes/model.safetensors  # the shipped stand-in; --init replaces it
    batch_size: 24
    lr: 2.0e-4
    eps_point_mm: [2.0, 0.3]
    eps_rot_deg: [1.0, 0.3]
    anneal_fraction: 0.6
    p_rotation: 0.25  # synthetic pure rotations of the wide reference render (simulation only)
    rot_weight: 0.5
    threads: 2
    eval_minutes: 6.0  # the held-out curve's spacing (training minutes); each evaluation's time comes on top
    eval_views: 1000
    checkpoint_minutes: 3.0  # what an interrupted run loses at most

workers: 2  # processes rendering the views (simulation)

# the estimator of DIR/run.yaml when the run config has no vggt_omega one (learn sets checkpoint, anchored, anchor)
estimator: {type: vggt_omega, long_side: 160, threads: 1}

# the metric adapter: the paper's spiral around the target (Sec. IV-A, configs/collect/peg_board.yaml), then this
# `vgmvs adapt` config fitted on it with the new model, anchored
spiral: {r_max_mm: 100, length_mm: 300, turns: 8, rotation_jitter_deg: 1.0, duration_s: 120, camera_fps: 90, seed: 0}
capture: {control_hz: 240, thin: 9}
adapt: adapt/sim3_vggt_omega_small

# wall minutes of the steps other than training; the training gets --budget-min less their sum
# TODO(lead): replace with `vgmvs learn`'s own measurements (each MODEL_CARD.md lists every step's minutes)
estimate:
  render_views_per_s: 24.2  # docs/stand_in.md: 12 000 rig views in 496 s on 2 processes
  anchor_min: 0.5  # TODO(lead): not measured (one scene build, one capture, the estimator built once)
  spiral_min: 3.5  # docs/scene_map.md, ref7's spiral
  fit_min: 1.4  # docs/scene_map.md, ref7's Sim(3) fit

# On a real cell (a robot that is not rendered, e.g. robot.type franka or ur with a taught target) the views are
# recorded by the arm: these values are merged over the ones above (a mapping merges key by key).
cell:
  pretrain:
    data: {shards_per_task: 2, views_per_shard: 150}  # PLACEHOLDER: as many views as the cell's time allows
    extra_data:
      orbit: {shards_per_task: 1, views_per_shard: 150}
      approach: {shards_per_task: 1, views_per_shard: 100}
    train:
      p_rotation: 0.0  # no wide render of the reference on a cell: no synthetic pure rotations
  settle_s: 0.3  # wait after each move before the exposure (s): the arm at rest, no motion blur
  max_draws_per_view: 20  # a shard gives up after this many draws per view (most drawn views refused)
  spiral: {}  # e.g. {camera_fps: 30} for the camera's own rate
  capture: {control_hz: 100}  # the arms stream Cartesian goals at 100 Hz (configs/real/*_teach.yaml)
  estimate:
    s_per_view: 2.0  # PLACEHOLDER: seconds per recorded view on your cell (move + settle + capture); measure it
    spiral_min: 3.0  # PLACEHOLDER: the spiral's 120 s sweep in real time and the moves to and from it; measure it
