# The bundled model's pre-training (see plugins/vgmvs_pretrain and models/vggt_omega_small_sim/MODEL_CARD.md)
data:
  seed: 0
  train_scenes: 600
  val_scenes: 60
  views_per_scene: 12
  model_hw: [128, 160]
train:
  preset: vggt_omega_small
  batch_size: 16
  lr: 0.0004
  warmup_steps: 200
  max_steps: 3200
  time_budget_min: 60
  threads: 2
  checkpoint_every: 100
  eval_every: 500
