# Data collection with no simulator: the free-flying kinematic camera (blank images) in the kinematic scene.
# The sweep of the paper (Sec. IV-A): r_max 10 cm, length 30 cm, 8 turns, 1 deg jitter, 2 min at 90 Hz.
#   vgmvs collect configs/collect/kinematic.yaml --out data/kinematic
# A small set: --set capture.thin=30 (3 Hz, 241 frames) or --set capture.max_frames=100.
scene:
  type: kinematic_scene
robot:
  type: kinematic
spiral:
  r_max_mm: 100
  length_mm: 300
  turns: 8
  rotation_jitter_deg: 1.0
  duration_s: 120
  camera_fps: 90
  seed: 0
capture:
  control_hz: 240
  thin: 1
  max_frames: null
