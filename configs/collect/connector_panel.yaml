# Scene data for the metric adapters in the unseen connector panel (scenes/connector_panel.yaml): the paper's
# spiral, 10 Hz (thin 9), 1 201 frames (what `vgmvs learn` records for its Sim(3) fit, configs/learn/target.yaml).
#   vgmvs collect configs/collect/connector_panel.yaml --out data/connector_panel
scene:
  type: pybullet_scene
  name: connector_panel
robot:
  type: pybullet_panda
  gripper_opening: 0.009
  camera: {height: 240, width: 320, renderer: tiny, fps: 90}
  mount_error_mm: [2.0, -1.0, 1.5]
  mount_error_deg: [0.5, -0.3, 0.4]
spiral: {r_max_mm: 100, length_mm: 300, turns: 8, rotation_jitter_deg: 1.0, duration_s: 120, camera_fps: 90, seed: 0}
capture: {control_hz: 240, thin: 9}
record: {rerun: null, image_every: 30}
