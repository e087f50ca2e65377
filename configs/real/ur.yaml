# VGM-VS on a Universal Robots arm (CB3 / e-Series) with a wrist RealSense D405, servoing to a taught target
# (docs/real_robot.md).
#   pip install "vgmvs[ur,realsense]"       (Debian/Ubuntu: apt-get install libusb-1.0-0 for the camera)
# Every value marked PLACEHOLDER is yours to set: the controller's address, the camera's serial, the hand–eye
# mount (from `vgmvs calibrate hand-eye`), the workspace box of your cell, the taught target and its adaptation.
#   vgmvs robot check configs/real/ur.yaml                                  # connection, camera rate, latency
#   vgmvs teach configs/real/ur_teach.yaml --out taught/target --collect     # target + spiral dataset
#   vgmvs adapt configs/adapt/... (docs/real_robot.md)                           # metric scale from the dataset
#   vgmvs run configs/real/ur.yaml --dry-run --out runs/ur_dry           # live images, no motion
#   vgmvs run configs/real/ur.yaml --out runs/ur
scene:
  type: taught
  path: taught/target  # PLACEHOLDER: the folder `vgmvs teach --out` wrote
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
    fps: 30
  max_linear_speed: 0.05  # m/s while servoing (the servoL setpoint stream is limited to it)
  max_angular_speed: 0.25  # rad/s
  frequency_hz: 500  # RTDE rate: 500 on e-Series, 125 on CB3
estimator:
  type: vggt_omega
  checkpoint: hf://facebook/VGGT-Omega/vggt_omega_1b_512.pt  # the official weights (gated; docs/vggt.md), on a GPU
adapter:
  type: sim3
  path: taught/target/sim3.json  # PLACEHOLDER: `vgmvs adapt` on taught/target/dataset
controller:
  type: pbvs
loop:
  rate_hz: 30
  tau_t_mm: 0.3
  tau_R_deg: 0.3
  timeout_s: 60
trial:
  perturbation: small  # the arm moves (at robot.reset_speed) to a start pose near the target, then servoes back
  seed: 0
safety:  # docs/safety.md; set the box to your cell (table, fixtures, cables)
  workspace_min: [0.2, -0.3, 0.05]  # PLACEHOLDER
  workspace_max: [0.7, 0.3, 0.6]  # PLACEHOLDER
  max_distance_m: 0.15
  max_linear_speed: 0.08
  max_angular_speed_deg: 20
record:
  plot: true
