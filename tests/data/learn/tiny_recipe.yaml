# A `vgmvs learn` recipe for the tests: 10 views, one on-loop round of 1 start, a 0.5 s spiral (2 s on a cell), the
# tiny preset, both adapters with a 1-epoch fine-tune (tests/plugins/pretrain/test_learn.py,
# tests/plugins/hardware/test_cell_views.py); the shipped recipe is configs/learn/target.yaml.
pretrain:
  data: {seed: 0, shards_per_task: 1, views_per_shard: 4}
  val_shards_per_task: 1
  extra_data:
    orbit: {seed: 1, shards_per_task: 1, views_per_shard: 2, p_orbit: 0.7}
  train: {init: null, preset: vggt_omega_tiny, batch_size: 2, warmup_steps: 1, points: 16, eval_views: 3,
          checkpoint_minutes: 0.01, eval_minutes: 0.01, threads: 1, p_rotation: 0.25}
workers: 1
rounds:
  - {name: loop_a, shards: 1, starts_per_shard: 1, seed: 5, kind_probs: [1, 0, 0], view_weight: 0.3, budget_share: 0.4,
     train: {lr: 1.0e-4, seed: 3}}
estimator: {type: vggt_omega, long_side: 64, threads: 1}
spiral: {r_max_mm: 20, length_mm: 40, turns: 1, duration_s: 0.5, camera_fps: 30}
capture: {control_hz: 60}
adapters:
  sim3: {config: adapt/sim3_vggt_omega_small, file: sim3.json, overrides: {}}
  finetune: {config: adapt/finetune_vggt_omega_small_standin, file: finetune.safetensors,
             overrides: {adapter.train.epochs: 1, adapter.train.batch_size: 4, adapter.train.warmup_epochs: 0,
                         adapter.train.val_block: 2, adapter.train.threads: 1, adapter.train.progress: false,
                         adapter.train.translation_scale: none}}  # a random tiny head has no scale to fit
run_adapter: finetune
estimate: {render_views_per_s: 10.0, s_per_start: 1.0, anchor_min: 0.0, spiral_min: 0.0,
           adapter_min: {sim3: 0.0, finetune: 0.0}}
cell:
  pretrain: {train: {p_rotation: 0.0}}
  settle_s: 0.05
  max_draws_per_view: 20
  spiral: {r_max_mm: 10, length_mm: 20, duration_s: 2.0, camera_fps: 10}  # slow enough for the fake arm's 5 cm/s
  capture: {}
  estimate: {s_per_view: 0.1, spiral_min: 0.0}
