# The paper reports the feature baselines as inapplicable on cable insertion (too few correspondences on the
# untextured parts); here they run, and their failures (estimator_failed, few_features) are data.
# ART-VS baseline on cable insertion. descriptor dense_sift is the WEIGHT-FREE stand-in (no DINOv2 weights exist
# here): results from this config are "ART-VS layout with dense SIFT", not ART-VS with DINOv2. For the real
# method set descriptor: {type: dinov2, arch: vits14, checkpoint: /path/to/dinov2_vits14_pretrain.pth}.
scene:
  type: pybullet_scene
  name: cable_insertion
robot:
  type: pybullet_panda
  gripper_opening: 0.012  # fingers on the plug overmold
  camera: {height: 240, width: 320, renderer: tiny}  # the sim default; ORB runs at this native size
estimator:
  type: artvs
  descriptor:
    type: dense_sift
  native_hw: [224, 224]   # coarse phase / one tile (the ViT's native input)
  grid: 2                 # G x G tiles at G*n once the mean pixel error <= tau * initial; grid 1 = ViT-VS
  tau: 0.2
  n_pairs: 24
  pairs_per_tile: 12
  tool_mask:              # the fingers and the held part move with the camera: zero feature error at any pose
    auto: true            # mask pixels whose depth equals the reference's on the start frame
controller:
  type: ibvs
  gain: 30.0              # 1/s; lambda * dt = 1 at 30 Hz
  interaction: current
loop:
  rate_hz: 30
  tau_t_mm: 0.3
  tau_R_deg: 0.3
trial:
  perturbation: large
  seed: 0
