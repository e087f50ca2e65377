name: 'VGM-VS to held-out references: fine-tuning the aggregator too, on a geometric-pace
  spiral'
seed: 24
loop:
  rate_hz: 30
  tau_t_mm: 0.3
  tau_R_deg: 0.3
  timeout_s: 60
  settle_s: 0.2
settings:
  small:
    label: Small
    eval_type: Held-out reference
    perturbation: small
    trials: 5
  large:
    label: Large
    eval_type: Held-out reference
    perturbation: large
    trials: 5
methods:
  vgmvs_sim3:
    label: VGM-VS w/o FT
    weights: runs/pairs_narrow_dagger/model.safetensors
    estimator: &id001
      type: vggt_omega
      checkpoint: /work/main/runs/pairs_narrow_dagger/model.safetensors
      long_side: 160
      threads: 1
    adapter:
      type: sim3
      path: /work/main/runs/deep_ft/sim3/{task}.json
    controller:
      type: pbvs
  vgmvs_ft_head:
    label: VGM-VS (fine-tuned head)
    weights: runs/pairs_narrow_dagger/model.safetensors
    estimator: *id001
    adapter:
      type: finetune
      path: /work/main/runs/deep_ft/ft_head/{task}.safetensors
    controller:
      type: pbvs
  vgmvs_ft_deep:
    label: VGM-VS (fine-tuned head + aggregator)
    weights: runs/pairs_narrow_dagger/model.safetensors
    estimator: *id001
    adapter:
      type: finetune
      path: /work/main/runs/deep_ft/ft_deep/{task}.safetensors
    controller:
      type: pbvs
tasks:
  ref0:
    label: ram_insertion held-out ref 0 (moved)
    scene:
      type: pybullet_scene
      path: /work/main/runs/heldout_dagger/scenes/ram_insertion_ref0.yaml
    robot:
      type: pybullet_thor
      gripper_opening: 0.004
      camera:
        height: 240
        width: 320
        renderer: tiny
      mount_error_mm:
      - 2.0
      - -1.0
      - 1.5
      mount_error_deg:
      - 0.5
      - -0.3
      - 0.4
    settings:
    - small
    - large
    methods:
    - vgmvs_sim3
    - vgmvs_ft_head
    - vgmvs_ft_deep
  ref1:
    label: ram_insertion held-out ref 1 (moved)
    scene:
      type: pybullet_scene
      path: /work/main/runs/heldout_dagger/scenes/ram_insertion_ref1.yaml
    robot:
      type: pybullet_thor
      gripper_opening: 0.004
      camera:
        height: 240
        width: 320
        renderer: tiny
      mount_error_mm:
      - 2.0
      - -1.0
      - 1.5
      mount_error_deg:
      - 0.5
      - -0.3
      - 0.4
    settings:
    - small
    - large
    methods:
    - vgmvs_sim3
    - vgmvs_ft_head
    - vgmvs_ft_deep
