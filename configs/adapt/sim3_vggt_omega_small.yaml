# VGM-VS w/o FT (paper Sec. III-C): one scale + rotation for the scene, fitted on a collected dataset.
#   vgmvs adapt configs/adapt/sim3_vggt_omega_small.yaml --dataset data/cable_insertion --out runs/adapt/sim3.json
# then in a run config:  adapter: {type: sim3, path: runs/adapt/sim3.json}  (with the same estimator section)
estimator:
  type: vggt_omega
  checkpoint: models/vggt_omega_small_sim/model.safetensors  # `vgmvs pretrain` output; or an official checkpoint
  long_side: 160  # 240x320 camera -> 128x160 model input (what the small model was pre-trained on)
adapter:
  type: sim3
  val_fraction: 0.1  # held-out share, in contiguous blocks (the same split as the fine-tuning)
  val_block: 50
  max_pairs: 2000  # subsample the training images (one forward pass each)
  seed: 0
