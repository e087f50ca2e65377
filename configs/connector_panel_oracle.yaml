# The unseen connector panel (scenes/connector_panel.yaml) with the simulator's ground truth as the estimator:
#   vgmvs run configs/connector_panel_oracle.yaml --out runs/connector_panel_oracle
# Its own stand-in: vgmvs learn configs/connector_panel_oracle.yaml --out runs/learn/connector_panel (docs/new_scene.md)
scene:
  type: pybullet_scene
  name: connector_panel
robot:
  type: pybullet_panda
  gripper_opening: 0.009  # closed on the plug's boot
  camera: {height: 240, width: 320, renderer: tiny}
  mount_error_mm: [2.0, -1.0, 1.5]  # the same hand–eye error as the task scenes' VGM-VS configs
  mount_error_deg: [0.5, -0.3, 0.4]
estimator:
  type: oracle
controller:
  type: pbvs
loop:
  rate_hz: 30
  tau_t_mm: 0.05
  tau_R_deg: 0.05
  timeout_s: 60
  settle_s: 0.2
trial:
  perturbation: large
  seed: 0
  setting: none
