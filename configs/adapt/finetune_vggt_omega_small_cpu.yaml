# VGM-VS fine-tuning sized for a 2-core CPU (what produced artifacts/<scene>/finetune.safetensors).
# Deviations from the paper's values (configs/adapt/finetune_vggt_omega_small.yaml), all for CPU time:
#   40 epochs instead of 200, warm-up 4; p_rand 0 and no augmentation, so the frozen aggregator's tokens of
#   every (reference, image) pair are computed once and cached, and each epoch trains the head alone;
#   the hand–eye starts at the calibrated (nominal) mount instead of identity.
#   vgmvs adapt configs/adapt/finetune_vggt_omega_small_cpu.yaml --dataset data/ram_insertion \
#       --out artifacts/ram_insertion/finetune.safetensors
estimator:
  type: vggt_omega
  checkpoint: models/vggt_omega_small_sim/model.safetensors
  long_side: 160
adapter:
  type: finetune
  train:
    epochs: 40
    batch_size: 32
    warmup_epochs: 4
    p_id: 0.01
    p_rand: 0.0
    lr: 3.0e-4
    lr_hand_eye: 1.0e-3
    T_e_c_init: nominal
    val_fraction: 0.1
    val_block: 50
    seed: 0
    threads: 2
  augment:
    enabled: false
