# Hand–eye calibration of the Panda's wrist camera in PyBullet, against a ChArUco board on the table
# (docs/hand_eye.md). The simulated mount is off the nominal one by mount_error_*; the calibration does not
# read it, and the report compares its result with it ("vs the simulator's true mount"):
#   vgmvs calibrate hand-eye configs/calibrate/hand_eye_panda.yaml --out runs/hand_eye/hand_eye.yaml
scene:
  type: pybullet_scene
  name: charuco_board
robot:
  type: pybullet_panda
  camera: {height: 480, width: 640, supersample: 3, depth: false, renderer: tiny}
  mount_error_mm: [2.0, -1.5, 1.0]  # the true camera sits 2.7 mm ...
  mount_error_deg: [0.8, -0.6, 0.5]  # ... and 1.1 deg off the nominal mount
board:  # must match the printed (here: the scene's) board
  squares: [7, 5]
  square_mm: 25.0
  marker_mm: 18.0
  dictionary: DICT_5X5_100
  margin_mm: 8.0
plan:
  poses: 20
  start: scene  # the scene's target pose sees the board
  tilt_deg: [12.0, 35.0]
  roll_deg: 20.0
  image_region: [[0.04, 0.04], [0.96, 0.56]]  # the fingers cover the image below 58% of its height
  settle_s: 0.3
method: tsai
min_poses: 6
