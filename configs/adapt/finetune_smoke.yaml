# A minutes-long smoke run of the fine-tuning on CPU (random-weight small model: checks the pipeline, not accuracy).
#   vgmvs adapt configs/adapt/finetune_smoke.yaml --dataset data/kinematic --out /tmp/ft_smoke.safetensors
estimator:
  type: vggt_omega
  preset: vggt_omega_small
  allow_random_weights: true
  long_side: 160
  device: cpu
adapter:
  type: finetune
  train:
    epochs: 2
    batch_size: 8
    steps_per_epoch: 2
    warmup_epochs: 1
    lr: 1.0e-3
