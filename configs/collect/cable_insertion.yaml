# Scene data for the metric adapters (paper Sec. III-E / IV-A) in the PyBullet cable_insertion scene: a conical
# spiral (here r_max 5 cm, 15 cm along the approach axis opposite to the task motion, see below; 8 turns,
# 1 deg jitter), two minutes at 90 Hz: 10 801 image–pose pairs (reference included). Resumable: rerun the same command.
#   vgmvs collect configs/collect/cable_insertion.yaml --out data/cable_insertion
# Small sets: --set capture.max_frames=500, or --set capture.thin=9 (10 Hz, 1 201 frames).
scene:
  type: pybullet_scene
  name: cable_insertion
robot:
  type: pybullet_panda
  gripper_opening: 0.012  # fingers on the plug overmold (as in configs/cable_insertion_oracle.yaml)
  camera: {height: 240, width: 320, renderer: tiny, fps: 90}
spiral:
  # Half the paper's cone (same 18 deg opening): the sweep backs off horizontally toward the robot base, and
  # with the laptop where scenes/cable_insertion.yaml puts it the Panda cannot follow the paper's 30 cm
  # continuously (IK fails at ~16 cm back: the arm folds to its joint-4 limit). Measured with the sequential
  # IK along the path; move the laptop or the base away and restore r_max_mm 100 / length_mm 300.
  r_max_mm: 50
  length_mm: 150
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
