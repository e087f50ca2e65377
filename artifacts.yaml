# Files that configs need and the commands that make them. `vgmvs run` quotes the command when a file is
# missing. {scene} stands for a scene name (ram_insertion, cable_picking, cable_insertion).
- path: models/vggt_omega_small_sim/model.safetensors
  made_by: >-
    vgmvs pretrain run configs/pretrain/vggt_omega_small_sim.yaml --out runs/pretrain
    && cp runs/pretrain/model.safetensors models/vggt_omega_small_sim/
- path: data/{scene}
  made_by: vgmvs collect configs/collect/{scene}.yaml --out data/{scene}
- path: artifacts/{scene}/sim3.json
  made_by: >-
    vgmvs collect configs/collect/{scene}.yaml --out data/{scene}
    && vgmvs adapt configs/adapt/sim3_vggt_omega_small.yaml --dataset data/{scene} --out artifacts/{scene}/sim3.json
- path: artifacts/{scene}/finetune.safetensors
  made_by: >-
    vgmvs collect configs/collect/{scene}.yaml --out data/{scene}
    && vgmvs adapt configs/adapt/finetune_vggt_omega_small.yaml --dataset data/{scene}
    --out artifacts/{scene}/finetune.safetensors
- path: models/vggt_omega_small_scenes/model.safetensors
  made_by: >-
    vgmvs pretrain scene-train configs/pretrain/vggt_omega_small_scenes.yaml --out runs/standin
    && vgmvs pretrain export runs/standin/checkpoint.pt --out models/vggt_omega_small_scenes/model.safetensors
    (the bundled file took eight stages, one of them with on-loop views from `vgmvs pretrain scene-dagger`:
    models/vggt_omega_small_scenes/MODEL_CARD.md)
- path: artifacts/{scene}/standin/sim3.json
  made_by: >-
    vgmvs collect configs/collect/{scene}.yaml --out data/{scene} --set capture.thin=18 --set capture.control_hz=60
    && vgmvs adapt configs/adapt/sim3_vggt_omega_small.yaml --dataset data/{scene}
    --set estimator.checkpoint=models/vggt_omega_small_scenes/model.safetensors
    --out artifacts/{scene}/standin/sim3.json
- path: artifacts/{scene}/standin/finetune.safetensors
  made_by: >-
    vgmvs collect configs/collect/{scene}.yaml --out data/{scene} --set capture.thin=18 --set capture.control_hz=60
    && vgmvs adapt configs/adapt/finetune_vggt_omega_small_cpu.yaml --dataset data/{scene}
    --set estimator.checkpoint=models/vggt_omega_small_scenes/model.safetensors
    --set adapter.train.loss=relative --set adapter.train.p_id=0.05
    --out artifacts/{scene}/standin/finetune.safetensors
