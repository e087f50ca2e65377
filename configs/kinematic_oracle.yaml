# The loop with no simulator: a free-flying camera and an estimator that knows the truth.
scene:
  type: kinematic_scene
robot:
  type: kinematic
estimator:
  type: oracle
controller:
  type: pbvs
loop:
  tau_t_mm: 0.3
  tau_R_deg: 0.3
trial:
  perturbation: large
  seed: 0
