# Scene data for the metric adapters (paper Sec. III-E / IV-A) in the PyBullet cable_insertion scene: a conical
# spiral (r_max 10 cm, 30 cm along the approach axis opposite to the task motion, 8 turns, 1 deg jitter),
# two minutes at 90 Hz: 10 801 image–pose pairs (reference included). Resumable: rerun the same command.
#   vgmvs collect configs/collect/cable_insertion.yaml --out data/cable_insertion
# Small sets: --set capture.max_frames=500, or --set capture.thin=9 (10 Hz, 1 201 frames).
scene:
  type: pybullet_scene
  name: cable_insertion
robot:
  type: pybullet_panda
  gripper_opening: 0.012  # fingers on the plug overmold (as in configs/cable_insertion.yaml)
  camera: {height: 240, width: 320, renderer: tiny, fps: 90}
  # the same true mount as the run configs: the simulated hand–eye error the fine-tuning should learn
  mount_error_mm: [2.0, -1.0, 1.5]
  mount_error_deg: [0.5, -0.3, 0.4]
spiral:
  # The whole paper sweep is followed in this scene since the laptop stands on a 24 cm stand, turned 60 deg
  # (scenes/cable_insertion.yaml): the sweep backs off obliquely, clear of the table and the base. With the old
  # layout (laptop 8 cm high, port facing the base) the Panda's link 6 came down on the table at t ~ 24.6 s
  # (now reported as a collision: contact_force_limit_n) and joint 4 reached its limit at t = 63 s.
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
record:
  rerun: null
  image_every: 30
