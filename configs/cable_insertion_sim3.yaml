# VGM-VS w/o FT (closed-form Sim(3) fitted on the scene) in the PyBullet USB-C cable insertion (Panda) scene, from a large perturbation (paper Sec. IV-C).
#   vgmvs run configs/cable_insertion_sim3.yaml --out runs/cable_insertion_sim3
# The artifacts it needs are committed; docs/end_to_end.md shows the commands that make them again.
scene:
  type: pybullet_scene
  name: cable_insertion
robot:
  type: pybullet_panda
  gripper_opening: 0.012
  camera: {height: 240, width: 320, renderer: tiny}
  # the true camera mount differs from the calibrated one (hand–eye error); the dataset was collected with it
  mount_error_mm: [2.0, -1.0, 1.5]
  mount_error_deg: [0.5, -0.3, 0.4]
estimator:
  type: vggt_omega
  checkpoint: models/vggt_omega_small_scenes_cables/model.safetensors  # the cable scenes' stand-in (models/vggt_omega_small_scenes_cables/MODEL_CARD.md)
  long_side: 160  # 240x320 camera -> 128x160 model input, as pre-trained
  threads: 1
  anchored: true  # R and every image read against the model's anchor view, composed (docs/stand_in.md)
  anchor: cable_insertion  # models/.../anchors/cable_insertion.json: the view the stand-in was trained against
adapter:
  type: sim3
  path: artifacts/cable_insertion/standin/sim3.json  # artifacts.yaml: the command that makes it
controller:
  type: pbvs
loop:
  rate_hz: 30
  tau_t_mm: 0.3  # paper Sec. IV-B
  tau_R_deg: 0.3
  timeout_s: 60
  settle_s: 0.2
trial:
  perturbation: large
  seed: 0
record:
  plot: true  # plot.png: increments and errors over the steps
  rerun: recording.rrd  # relative paths land in --out; open with `rerun runs/.../recording.rrd`
