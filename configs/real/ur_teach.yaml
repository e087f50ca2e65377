# Teach a target on a Universal Robots arm with a wrist RealSense D405, then record the spiral around it
# (paper Sec. IV-A: r_max 10 cm, length 30 cm, 8 turns, 1 deg jitter, 2 min at 90 Hz; docs/real_robot.md).
#   pip install "vgmvs[ur,realsense]"
#   vgmvs teach configs/real/ur_teach.yaml --out taught/target --collect
# The robot block is the one of configs/real/ur.yaml (keep them the same: the run servoes with this mount).
# No scene: the world is the real one and the target is the pose you teach.
robot:
  type: ur
  host: 127.0.0.1  # PLACEHOLDER: the controller's address on the robot network (remote control on)
  mount:  # PLACEHOLDER: T_e_c, the camera in the TCP frame, from `vgmvs calibrate hand-eye` (docs/hand_eye.md)
    position: [0.0, 0.05, 0.0]
    quat_xyzw: [0.0, 0.0, 0.0, 1.0]
  camera:
    type: realsense
    serial: null  # PLACEHOLDER: the D405's serial (`rs-enumerate-devices`); null: the only one connected
    image_hw: [480, 640]
    fps: 90  # the spiral's camera_fps (paper: 90 Hz at 480x640)
  max_linear_speed: 0.05  # m/s while servoing (the servoL setpoint stream is limited to it)
  max_angular_speed: 0.25  # rad/s
  frequency_hz: 500  # RTDE rate: 500 on e-Series, 125 on CB3
spiral:
  r_max_mm: 100
  length_mm: 300
  turns: 8
  rotation_jitter_deg: 1.0
  duration_s: 120
  camera_fps: 90
  seed: 0
capture:
  control_hz: 100  # commands along the spiral (Hz); robot states are recorded at this rate
  max_path_error_mm: 10.0
safety:  # docs/safety.md: the spiral runs behind the same limits as a run
  workspace_min: [0.2, -0.3, 0.05]  # PLACEHOLDER
  workspace_max: [0.7, 0.3, 0.6]  # PLACEHOLDER
  max_distance_m: 0.35
  max_linear_speed: 0.08
  max_angular_speed_deg: 20
