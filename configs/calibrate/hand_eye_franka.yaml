# Hand–eye calibration of a Franka Panda / FR3's wrist RealSense D405 with a printed ChArUco board
# (docs/hand_eye.md, docs/real_robot.md step 2).
#   pip install "vgmvs[franka,realsense]"
#   vgmvs calibrate board configs/calibrate/hand_eye_franka.yaml --out board   # board/charuco_board.png: print it
#   (measure a printed square: it must be board.square_mm; fix the board flat on the table)
#   jog the arm so the camera sees the whole board from ~35 cm, roughly head-on, then:
#   vgmvs calibrate hand-eye configs/calibrate/hand_eye_franka.yaml --out runs/hand_eye/hand_eye.yaml
# Copy the result's mount: block into the robot section of configs/real/franka.yaml and franka_teach.yaml.
# Every value marked PLACEHOLDER is yours to set.
robot:
  type: franka
  host: 127.0.0.1  # PLACEHOLDER: the robot's FCI address
  mount:  # PLACEHOLDER: your best guess of T_e_c (from the CAD of the bracket): the planner aims the camera with it
    position: [0.0, 0.05, 0.0]
    quat_xyzw: [0.0, 0.0, 0.0, 1.0]
  camera:
    type: realsense
    serial: null  # PLACEHOLDER: the D405's serial; null: the only one connected
    image_hw: [480, 640]
    fps: 30
  reset_speed: 0.05  # m/s of the moves between the poses
  relative_dynamics_factor: 0.1
board:  # what you printed (`vgmvs calibrate board` writes this one)
  squares: [7, 5]
  square_mm: 25.0  # PLACEHOLDER: measure the printed square and put the measured value here
  marker_mm: 18.0
  dictionary: DICT_5X5_100
  margin_mm: 8.0
plan:
  poses: 20
  start: current  # the arm stays where you jogged it; the poses are planned around the board it sees there
  tilt_deg: [12.0, 35.0]
  roll_deg: 20.0
  image_region: [[0.04, 0.04], [0.96, 0.96]]  # PLACEHOLDER: keep the fingers out if the camera sees them
  settle_s: 1.0  # the arm rests this long before each image (vibration, auto-exposure)
method: tsai
min_poses: 12
safety:  # docs/safety.md: every planned pose must lie inside these (around the start pose)
  workspace_min: [0.2, -0.4, 0.1]  # PLACEHOLDER: your cell; the TCP stays above the table and the board
  workspace_max: [0.8, 0.4, 0.7]  # PLACEHOLDER
  max_distance_m: 0.35  # of any pose from the start pose
  max_linear_speed: 0.08
  max_angular_speed_deg: 30
