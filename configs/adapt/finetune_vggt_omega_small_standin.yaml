# VGM-VS fine-tuning of the task-scene stand-in (models/vggt_omega_small_scenes) on a scene's spiral: what
# produced artifacts/<scene>/standin/finetune.safetensors. The CPU settings of finetune_vggt_omega_small_cpu.yaml
# (40 epochs, tokens cached, hand–eye started at the calibrated mount) plus four choices beyond the paper, each
# measured on the arm (docs/adaptation.md, "Fine-tuning the stand-in"):
#   loss: relative        each pair's error over its own motion + eps (the paper's loss: decimetre pairs dominate)
#   translation_scale: fit a learned scalar on the head's translation, started at the scale-only fit, so the head
#                         refines a metric model instead of rescaling itself
#   p_ref_id: 0.1         the reference paired with itself: keeps the loop's fixed point at the goal (without it
#                         the fine-tuned head predicted 0.5-2 mm at the identity pair)
#   lr: 3.0e-5            a gentle head update (3e-4 moved the near-goal predictions further)
#   lr_hand_eye: 1.0e-4   (2026-12-20; was 1e-3) at 1e-3 the learned hand–eye absorbed the head's far-pair error and
#                         ended 26–49 mm from the true mount; at 1e-4 it ends 7–10 mm from it, and
#                         40 large starts per scene converge as often or more (docs/adaptation.md)
#   vgmvs adapt configs/adapt/finetune_vggt_omega_small_standin.yaml --dataset data/ram_insertion \
#       --out artifacts/ram_insertion/standin/finetune.safetensors
estimator:
  type: vggt_omega
  checkpoint: models/vggt_omega_small_scenes/model.safetensors
  long_side: 160
adapter:
  type: finetune
  train:
    epochs: 40
    batch_size: 32
    warmup_epochs: 4
    lr: 3.0e-5
    lr_hand_eye: 1.0e-4
    loss: relative
    relative_eps_mm: 1.0
    relative_eps_deg: 0.3
    translation_scale: fit
    p_id: 0.05
    p_ref_id: 0.1
    p_rand: 0.0
    T_e_c_init: nominal
    val_fraction: 0.1
    val_block: 50
    seed: 0
    threads: 2
  augment:
    enabled: false
