# The oracle in the cable_insertion_contact contact scene, then the force-guided task motion against the wrist F/T sensor
#   vgmvs run cable_insertion_contact_oracle --out runs/cable_insertion_contact_fg    (docs/force_feedback.md; scene.task_mode=open_loop: the paper's push)
scene:
  type: pybullet_scene
  name: cable_insertion_contact
  task_mode: force_guided
robot:
  type: pybullet_panda
  gripper_opening: 0.012
  drive: kinematic  # exact joint tracking: the contact, not the arm's PD lag, is what the task meets
  camera: {height: 240, width: 320, renderer: tiny}
estimator:
  type: oracle
controller:
  type: pbvs
loop:
  rate_hz: 30
  tau_t_mm: 0.05
  tau_R_deg: 0.05
  timeout_s: 60
  settle_s: 0.2
trial:
  perturbation: large
  seed: 0
  setting: none
