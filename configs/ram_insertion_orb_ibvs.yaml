# ORB-IBVS baseline (paper Sec. IV-A) on RAM insertion: ORB matches at the camera's native resolution,
# point-feature IBVS twist v = -lambda L+ e integrated over dt = 1/rate_hz, sent through T_e_c like PBVS.
# The loop stops when the *integrated* increment is below tau, i.e. about tau / (gain * dt) from the target.
scene:
  type: pybullet_scene
  name: ram_insertion
robot:
  type: pybullet_thor
  gripper_opening: 0.004  # fingers on the DIMM module
  camera: {height: 240, width: 320, renderer: tiny}  # the sim default; ORB runs at this native size
estimator:
  type: orb_ibvs
  geometric: homography    # RANSAC model: with ~10 matches an 8-point F fits outliers too; H (4 points) does not
  grid: [8, 8]             # spatial spread of the kept matches
  per_cell: 4
  tool_mask:              # the fingers and the held part move with the camera: zero feature error at any pose
    auto: true            # mask pixels whose depth equals the reference's on the start frame
controller:
  type: ibvs
  gain: 30.0               # 1/s; lambda * dt = 1 at 30 Hz (a Gauss-Newton step per tick)
  interaction: current     # L from the current points and current depth (the baselines' choice)
  max_linear_speed: 0.1    # m/s, the whole twist is scaled to respect both limits
  max_angular_speed: 0.5   # rad/s
loop:
  rate_hz: 30
  tau_t_mm: 0.3
  tau_R_deg: 0.3
trial:
  perturbation: large
  seed: 0
