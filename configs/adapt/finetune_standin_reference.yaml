# VGM-VS's per-reference step on the scene map: the anchored reading fine-tuned on the spiral recorded around a
# new reference (the camera head, the hand–eye and the aggregator), starting from the scene's stand-in. The
# loop reads R and every image against the model's anchor and composes them (estimator.anchored, docs/stand_in.md);
# training scores that composed reading, T_C_A inv(T_R_A), against the spiral's own kinematics. The
# recipe of finetune_vggt_omega_small_standin.yaml otherwise; the attention layers learn at lr_model (the patch
# embedding stays frozen), and 30 % of the pairs are two spiral views (p_rand: their composed readings too).
# The spiral for it: the paper's, with spiral.pace: geometric (as many frames per decade of distance from the
# target), spiral.rotation_jitter_deg: 4 and capture.thin: 4 (2 701 frames); 18.5 CPU-minutes with this recipe on
# 2 cores (3.4 collect + 15.1 fine-tune), docs/scene_map.md.
#   vgmvs collect COLLECT_CONFIG --out data/ref \
#       --set spiral.pace=geometric --set spiral.rotation_jitter_deg=4 --set capture.thin=4
#   vgmvs adapt configs/adapt/finetune_standin_reference.yaml --dataset data/ref --out ref.safetensors \
#       [--set estimator.checkpoint=models/vggt_omega_small_scenes_cables/model.safetensors --set estimator.anchor=cable_picking]
estimator:
  type: vggt_omega
  checkpoint: models/vggt_omega_small_scenes/model.safetensors
  long_side: 160
  anchored: true
  anchor: null  # the checkpoint's only anchor; name it for a model with several (the cable scenes')
adapter:
  type: finetune
  train:
    epochs: 8
    batch_size: 32
    warmup_epochs: 1
    trainable: attention
    lr_model: 2.0e-5
    lr: 3.0e-5
    lr_hand_eye: 1.0e-4
    loss: relative
    relative_eps_mm: 1.0
    relative_eps_deg: 0.3
    translation_scale: fit
    p_id: 0.05
    p_ref_id: 0.0
    p_rand: 0.3
    T_e_c_init: nominal
    val_fraction: 0.1
    val_block: 50
    seed: 0
    threads: 2
  augment:
    enabled: false
