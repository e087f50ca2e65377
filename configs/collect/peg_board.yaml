# Scene data for the metric adapters in the zero-shot peg board (scenes/peg_board.yaml): the paper's spiral,
# 10 Hz (thin 9), 1 201 frames. Used for zero-shot on the arm (models/vggt_omega_small_scenes/MODEL_CARD.md, item 21).
#   vgmvs collect configs/collect/peg_board.yaml --out data/peg_board
scene:
  type: pybullet_scene
  name: peg_board
robot:
  type: pybullet_panda
  gripper_opening: 0.0096
  camera: {height: 240, width: 320, renderer: tiny, fps: 90}
  mount_error_mm: [2.0, -1.0, 1.5]
  mount_error_deg: [0.5, -0.3, 0.4]
spiral: {r_max_mm: 100, length_mm: 300, turns: 8, rotation_jitter_deg: 1.0, duration_s: 120, camera_fps: 90, seed: 0}
capture: {control_hz: 240, thin: 9}
record: {rerun: null, image_every: 30}
