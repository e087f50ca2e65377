# The recipe of `vgmvs learn`: the stand-in learns a new scene (or a new target in a known scene) from its own views.
#   vgmvs learn configs/peg_board_oracle.yaml --out runs/learn/peg_board --budget-min 60
# Every number of the command is in this file (docs/new_scene.md; a scene-train field left out of `pretrain` takes
# scene-train's default, as DIR/pretrain.yaml lists); `--set recipe.KEY=VALUE` overrides one, e.g.
# `--set recipe.pretrain.train.lr=1e-4`. The recipe is the per-reference probe of docs/scene_map.md (the stand-in
# retrained at a held-out reference, runs/heldout/pretrain_ref7.yaml): 6 + 2 orbit + 1 approach shards of 500 views
# and 1 held-out shard, from the shipped stand-in; then one on-loop round (DAgger), measured to be what makes the
# model converge on the arm (the lead's held-out reference of RAM insertion); then Sim(3) and the fine-tune.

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
    approach:  # the coarse regime of large starts (at ref7 1 shard left 2 of 5 large starts colliding, 4 shards 1)
      seed: 2
      shards_per_task: 4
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

# On-loop rounds after the first training (simulation only: a real cell has no free camera, and the command skips
# them there with a printed line). Each round: `vgmvs pretrain scene-dagger` driven by the latest stage's weights
# (free-camera loops; their visited states rendered and labelled into DIR/data/<name>/), then a training stage from
# those weights into DIR/work/round_<k>/ on every view set so far, each earlier round's set with its view_weight
# (the weights must sum below 1). The training budget is split by budget_share; the first stage takes the rest.
# `train` is scene-train's train section over the first stage's (learn sets init, time_budget_min, view_weights).
# `--set recipe.rounds=[]` trains the first stage only.
rounds:  # measured at RAM insertion's held-out ref7 as 12 + 8 + 8 + 8 training minutes (docs/scene_map.md)
  - {name: dagger_1, shards: 4, starts_per_shard: 10, seed: 404, kind_probs: [0.2, 0.4, 0.4], view_weight: 0.3,
     budget_share: 0.222, train: {eps_point_mm: [1, 0.3], eps_rot_deg: [0.6, 0.3], anneal_fraction: 0.5,
                                  lr: 1.5e-4, p_rotation: 0.25, seed: 7}}
  # driven by the first round's weights (measured with dagger_1 at 0.15 and dagger_2 at 0.25 in this stage)
  - {name: dagger_2, shards: 4, starts_per_shard: 10, seed: 505, kind_probs: [0.1, 0.4, 0.5], view_weight: 0.25,
     budget_share: 0.222, train: {eps_point_mm: [0.6, 0.3], eps_rot_deg: [0.4, 0.3], anneal_fraction: 0.5,
                                  lr: 1.2e-4, p_rotation: 0.25, seed: 8}}
  # large-start heavy: it removed the second fixed point rounds 1-2 left (measured with the weights 0.1 / 0.15 / 0.25)
  - {name: dagger_3, shards: 4, starts_per_shard: 10, seed: 606, kind_probs: [0.0, 0.3, 0.7], view_weight: 0.25,
     budget_share: 0.222, train: {eps_point_mm: [0.6, 0.3], eps_rot_deg: [0.4, 0.3], anneal_fraction: 0.5,
                                  lr: 1.2e-4, p_rotation: 0.25, seed: 9}}

# the estimator of DIR/run.yaml when the run config has no vggt_omega one (learn sets checkpoint, anchored, anchor)
estimator: {type: vggt_omega, long_side: 160, threads: 1}

# the metric adapters: the paper's spiral around the target (Sec. IV-A, configs/collect/peg_board.yaml), then each
# `vgmvs adapt` config below fitted on it with the final model, anchored (each its own step, DIR/<file>; `overrides`
# are that config's --set fields). run_adapter is DIR/run.yaml's; every other one gets DIR/run_<name>.yaml
spiral: {r_max_mm: 100, length_mm: 300, turns: 8, rotation_jitter_deg: 1.0, duration_s: 120, camera_fps: 90, seed: 0}
capture: {control_hz: 240, thin: 9}
adapters:
  sim3: {config: adapt/sim3_vggt_omega_small, file: sim3.json, overrides: {}}  # "VGM-VS w/o FT"
  finetune: {config: adapt/finetune_vggt_omega_small_standin, file: finetune.safetensors, overrides: {}}  # "VGM-VS fine-tuned": camera head + hand-eye
run_adapter: finetune

# wall minutes of the steps other than training; the training gets --budget-min less their sum
# TODO(lead): replace with `vgmvs learn`'s own measurements (each MODEL_CARD.md lists every step's minutes)
estimate:  # measured by `vgmvs learn` at RAM insertion's held-out ref0 (runs' MODEL_CARD.md), quiet 2-core machine
  render_views_per_s: 35.0  # 6 500 views in 3.1 min on 2 processes
  s_per_start: 2.7  # on-loop views: 40 starts in 1.6-2.0 min
  anchor_min: 0.1
  spiral_min: 2.1
  adapter_min:
    sim3: 0.3
    finetune: 1.4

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
