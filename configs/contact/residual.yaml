# Residual bench: task success against a residual on the converged pose, open loop vs force-guided
#   vgmvs contact-bench contact/residual --out runs/contact      (docs/force_feedback.md; ~12 min on 2 cores)
name: contact residual bench
seed: 0
bins_mm: [[0.1, 0.3], [0.3, 0.6], [0.6, 1.0], [1.0, 1.5]]
angle_deg: [0.05, 0.2]  # what the servo leaves (oracle 0.05 deg, VGM-VS ~0.03-0.04 deg); contact_tilt: 0.2-1
trials: 10
modes: [open_loop, force_guided]
perturbation: none  # the oracle servo starts at the target and converges at once; the residual is what is set
tasks:
  ram_insertion:
    label: RAM insertion
    run:
      scene: {type: pybullet_scene, name: ram_insertion_contact}
      robot: {type: pybullet_thor, gripper_opening: 0.004, physics_hz: 240, drive: kinematic, camera: {render: false}}
      estimator: {type: oracle}
      controller: {type: pbvs}
      loop: {rate_hz: 30, tau_t_mm: 0.05, tau_R_deg: 0.05, timeout_s: 10, settle_s: 0.2}
  cable_insertion:
    label: Cable insertion
    run:
      scene: {type: pybullet_scene, name: cable_insertion_contact}
      robot: {type: pybullet_panda, gripper_opening: 0.012, physics_hz: 240, drive: kinematic, camera: {render: false}}
      estimator: {type: oracle}
      controller: {type: pbvs}
      loop: {rate_hz: 30, tau_t_mm: 0.05, tau_R_deg: 0.05, timeout_s: 10, settle_s: 0.2}
