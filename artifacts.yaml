# Files that configs need and the commands that make them. `vgmvs run` quotes the command when a file is
# missing. {scene} stands for a scene name (ram_insertion, cable_picking, cable_insertion).
- path: models/vggt_omega_small_sim/model.safetensors
  made_by: >-
    vgmvs pretrain run configs/pretrain/vggt_omega_small_sim.yaml --out runs/pretrain
    && cp runs/pretrain/model.safetensors models/vggt_omega_small_sim/
- path: data/{scene}
  made_by: vgmvs collect configs/collect/{scene}.yaml --out data/{scene}
- path: models/vggt_omega_small_scenes/model.safetensors
  made_by: >-
    vgmvs pretrain scene-train configs/pretrain/vggt_omega_small_scenes.yaml --out runs/standin
    && vgmvs pretrain export runs/standin/checkpoint.pt --out models/vggt_omega_small_scenes/model.safetensors
    (the bundled file took nine stages, the last two with on-loop views from `vgmvs pretrain scene-dagger`,
    stage H2's with --kind-probs 0.1 0.3 0.6: models/vggt_omega_small_scenes/MODEL_CARD.md)
- path: models/vggt_omega_small_scenes_cables/model.safetensors
  made_by: >-
    nine stages (models/vggt_omega_small_scenes_cables/MODEL_CARD.md has each command): I, vgmvs pretrain
    scene-train configs/pretrain/vggt_omega_small_scenes.yaml --out runs/standin_i
    --set train.init=models/vggt_omega_small_scenes/model.safetensors (and stage I's other overrides); J, vgmvs
    pretrain scene-train configs/pretrain/vggt_omega_small_scenes_cables.yaml --out runs/standin_j
    --set train.init=runs/standin_i/model.safetensors; K, vgmvs pretrain scene-dagger (from J) and scene-train
    with those views from J; D2, vgmvs pretrain scene-data, scene-dagger (from K) and scene-train
    configs/pretrain/vggt_omega_small_scenes_cables_depth.yaml --out runs/standin_d2 (init: stage K); D3 to
    D7, five more scene-dagger rounds (D5 to D7: --kind-probs 0.1 0.3 0.6) and short scene-train runs on the
    same config; then cp runs/standin_d7/model.safetensors models/vggt_omega_small_scenes_cables/
- path: artifacts/{scene}/standin/sim3.json
  made_by: >-
    vgmvs collect configs/collect/{scene}.yaml --out data/{scene} --set capture.thin=18 --set capture.control_hz=60
    && vgmvs adapt configs/adapt/sim3_vggt_omega_small.yaml --dataset data/{scene}
    --set estimator.checkpoint=models/vggt_omega_small_scenes/model.safetensors
    --out artifacts/{scene}/standin/sim3.json
    (cable scenes: --set estimator.checkpoint=models/vggt_omega_small_scenes_cables/model.safetensors)
- path: artifacts/{scene}/standin/finetune.safetensors
  made_by: >-
    vgmvs collect configs/collect/{scene}.yaml --out data/{scene} --set capture.thin=18 --set capture.control_hz=60
    && vgmvs adapt configs/adapt/finetune_vggt_omega_small_standin.yaml --dataset data/{scene}
    --out artifacts/{scene}/standin/finetune.safetensors
    (cable scenes: --set estimator.checkpoint=models/vggt_omega_small_scenes_cables/model.safetensors)
