# Scene data for the metric adapters (paper Sec. III-E / IV-A) in the PyBullet cable_insertion scene: a conical
# spiral (r_max 10 cm, 30 cm along the approach axis opposite to the task motion, 8 turns, 1 deg jitter),
# two minutes at 90 Hz: 10 801 image–pose pairs (reference included). Resumable: rerun the same command.
# It stops early in this scene for now: see the note under spiral.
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
  # KNOWN PROBLEM (the scene layout, not the sweep): with the laptop where scenes/cable_insertion.yaml puts it,
  # the horizontal sweep backs off toward the robot base at table height. At t = 24.6 s the Panda's link 6
  # rests on the table (contact force ~860 N at 0.01 mm penetration, under the 0.5 mm collision margin, so
  # not reported), the arm is held back and the collection stops with tracking_error (TCP 10 mm off the
  # path); further on (t = 63 s) the path is also beyond the arm's continuous reach (joint-4 limit). A half
  # cone (r_max 50, length 150) gets to 40.7 s. Raise or move the laptop away from the base to collect the
  # full sweep; the frames written before the stop are valid pairs.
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
