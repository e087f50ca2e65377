# VGM-VS (paper Sec. III-D): fine-tune the camera head and learn the hand–eye, aggregator frozen.
#   vgmvs adapt configs/adapt/finetune_vggt_omega_small.yaml --dataset data/cable_insertion \
#       --out runs/adapt/finetune.safetensors
# Several GPUs / nodes (the same command under torchrun; batch_size is the global batch):
#   torchrun --nproc_per_node 8 -m vgmvs.cli adapt configs/adapt/finetune_vggt_omega_small.yaml ...
# Interrupted? Run the same command again: it resumes from runs/adapt/finetune.safetensors.work/checkpoint.pt.
# then in a run config:  adapter: {type: finetune, path: runs/adapt/finetune.safetensors}
estimator:
  type: vggt_omega
  checkpoint: models/vggt_omega_small_sim/model.safetensors
  long_side: 160
adapter:
  type: finetune
  train:  # paper values: 200 epochs, batch 64, warm-up 20 epochs then cosine, p_id 0.01, p_rand 0.5, AdamW
    epochs: 200
    batch_size: 64
    warmup_epochs: 20
    p_id: 0.01
    p_rand: 0.5
    lr: 1.0e-4
    lr_hand_eye: 1.0e-3
    weight_decay: 0.01
    lambda_t: 1.0
    lambda_R: 1.0
    d_max_m: 0.3
    theta_max_deg: 30.0
    T_e_c_init: identity  # paper; "nominal" starts from the dataset's calibrated T_e_c
    val_fraction: 0.1
    val_block: 50
    seed: 0
  augment:
    enabled: true
    brightness: 0.3
    contrast: 0.3
    saturation: 0.3
    gamma: 0.3
    blur_prob: 0.5
    blur_sigma: [0.2, 1.5]
