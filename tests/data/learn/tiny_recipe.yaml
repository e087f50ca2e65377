# A `vgmvs learn` recipe for the tests: 10 views, a 0.5 s spiral (2 s on a cell), the tiny preset (tests/plugins/pretrain/test_learn.py,
# tests/plugins/hardware/test_cell_views.py); the shipped recipe is configs/learn/target.yaml.
pretrain:
  data: {seed: 0, shards_per_task: 1, views_per_shard: 4}
  val_shards_per_task: 1
  extra_data:
    orbit: {seed: 1, shards_per_task: 1, views_per_shard: 2, p_orbit: 0.7}
  train: {init: null, preset: vggt_omega_tiny, batch_size: 2, warmup_steps: 1, points: 16, eval_views: 3,
          checkpoint_minutes: 0.01, eval_minutes: 0.01, threads: 1, p_rotation: 0.25}
workers: 1
estimator: {type: vggt_omega, long_side: 64, threads: 1}
spiral: {r_max_mm: 20, length_mm: 40, turns: 1, duration_s: 0.5, camera_fps: 30}
capture: {control_hz: 60}
adapt: adapt/sim3_vggt_omega_small
estimate: {render_views_per_s: 10.0, anchor_min: 0.0, spiral_min: 0.0, fit_min: 0.0}
cell:
  pretrain: {train: {p_rotation: 0.0}}
  settle_s: 0.05
  max_draws_per_view: 20
  spiral: {r_max_mm: 10, length_mm: 20, duration_s: 2.0, camera_fps: 10}  # slow enough for the fake arm's 5 cm/s
  capture: {}
  estimate: {s_per_view: 0.1, spiral_min: 0.0}
