# A `vgmvs learn` recipe for the tests: the correspondences reading (configs/learn/correspondences.yaml) at tiny
# size: 8 views, the tiny preset, seconds of training, no round, no spiral, no adapter
# (tests/plugins/pretrain/test_correspondence_train.py).
pretrain:
  data: {seed: 0, shards_per_task: 1, views_per_shard: 4}
  val_shards_per_task: 1
  extra_data:
    orbit: {seed: 1, shards_per_task: 1, views_per_shard: 2, p_orbit: 0.7}
  train: {init: null, preset: vggt_omega_tiny, objective: correspondences, p_swap: 0.0, batch_size: 2,
          warmup_steps: 0, lr_schedule: constant, grad_clip: null, head_lr: 1.0e-3, points: 16, eval_views: 3,
          checkpoint_minutes: 0.01, eval_minutes: 0.01, threads: 1, p_occluder: 0.0, photometric_jitter: false}
workers: 1
rounds: []
estimator: {type: vggt_omega, reading: correspondences, long_side: 64, threads: 1}
spiral: null
capture: null
adapters: {}
run_adapter: null
estimate: {render_views_per_s: 10.0, s_per_start: 1.0, anchor_min: 0.0, spiral_min: 0.0, adapter_min: {}}
cell:
  pretrain: {}
  settle_s: 0.05
  max_draws_per_view: 20
  spiral: {}
  capture: {}
  estimate: {s_per_view: 0.1, spiral_min: 0.0}
