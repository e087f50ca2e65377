name: 'Zero-shot: VGM-VS w/o FT in a scene no stand-in was trained on (peg board)'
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
    eval_type: Zero-shot scene
    perturbation: small
    trials: 5
  large:
    label: Large
    eval_type: Zero-shot scene
    perturbation: large
    trials: 5
methods:
  vgmvs_sim3_pair:
    label: VGM-VS w/o FT (pair reader, narrow + on-loop)
    weights: /work/main/runs/pairs_narrow_dagger/model.safetensors
    estimator:
      type: vggt_omega
      checkpoint: /work/main/runs/pairs_narrow_dagger/model.safetensors
      long_side: 160
      threads: 1
    adapter:
      type: sim3
      path: /work/main/runs/zeroshot/sim3_pair.json
    controller:
      type: pbvs
  vgmvs_sim3_h2:
    label: VGM-VS w/o FT (H2, RAM insertion stand-in)
    weights: /work/main/models/vggt_omega_small_scenes/model.safetensors
    estimator:
      type: vggt_omega
      checkpoint: /work/main/models/vggt_omega_small_scenes/model.safetensors
      long_side: 160
      threads: 1
    adapter:
      type: sim3
      path: /work/main/runs/zeroshot/sim3_h2.json
    controller:
      type: pbvs
  oracle:
    label: Oracle (ground truth)
    estimator:
      type: oracle
    controller:
      type: pbvs
tasks:
  peg_board:
    label: peg board (zero-shot)
    scene:
      type: pybullet_scene
      name: peg_board
    robot:
      type: pybullet_panda
      gripper_opening: 0.0096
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
    - vgmvs_sim3_pair
    - vgmvs_sim3_h2
    - oracle
