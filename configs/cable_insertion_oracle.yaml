# The reference upper bound: the oracle estimator (simulator ground truth) in place of a learned one, in the
# PyBullet cable-insertion scene, PBVS, from a large perturbation (paper Sec. IV-C).
#   vgmvs run configs/cable_insertion_oracle.yaml --out runs/cable_insertion_oracle
scene:
  type: pybullet_scene
  name: cable_insertion
robot:
  type: pybullet_panda
  gripper_opening: 0.012  # fingers on the plug overmold
  camera: {height: 240, width: 320, renderer: tiny}
  # mount_error_mm: [2.0, 0.0, 0.0]  # simulate a hand–eye error: the loop still converges
estimator:
  type: oracle
controller:
  type: pbvs
loop:
  rate_hz: 30
  tau_t_mm: 0.05  # tighter than the paper's 0.3 mm so the oracle's terminal error is < 0.1 mm
  tau_R_deg: 0.05
  timeout_s: 60
  settle_s: 0.2
trial:
  perturbation: large
  seed: 0
  setting: none
