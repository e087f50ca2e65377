# The two-stage cable task with the oracle estimator (docs/long_horizon.md): pick the USB-C plug from its
# holder, then insert it into the laptop's port, in one world (scenes/cable_pick_insert.yaml), through references
# chosen automatically from a scripted demonstration.
#   vgmvs long-horizon run long_horizon/cable_pick_insert_oracle --out runs/lh_pick_insert
#   vgmvs long-horizon bench long_horizon/cable_pick_insert_oracle --trials 20 --references auto,hand,single
run:
  scene: {type: pybullet_scene, name: cable_pick_insert}
  robot:
    type: pybullet_panda
    gripper_opening: 0.04  # open for the pick; the grasp closes it to 0.012 on the plug (as in cable_insertion)
    # the oracle reads no pixels: small images keep the bench fast (the covisibility reads the depth on a 4 px
    # grid); a learned estimator wants the single-stage scenes' 240 x 320
    camera: {height: 120, width: 160, renderer: tiny}
  estimator: {type: oracle}
  controller: {type: pbvs}
  loop: {rate_hz: 30, tau_t_mm: 0.05, tau_R_deg: 0.05, timeout_s: 60, settle_s: 0.2}
  trial: {perturbation: large, seed: 0, setting: none}
  safety: {max_angle_deg: 120}  # the insertion stage starts turned ~105 deg from its target (the plug pointed down)
long_horizon:
  references: auto  # auto (the covisibility rule) | hand (the demonstration's waypoints) | single (the target)
  grid_px: 4
  level: 0.5  # the rule: every demonstration frame shares >= 50 % of its surface with its reference
  step_mm: 10
  step_deg: 3
  switching: {converged_t_mm: 5.0, converged_R_deg: 2.0, early: true}
  stages:
    - name: pick  # the scene's target and task (cable_picking's)
      demo:  # from 25 cm above the plug straight down to the pre-grasp pose (a key pose at 12 cm)
        - {relative_to: target, position: [0.0, 0.0, -0.25]}
        - {relative_to: target, position: [0.0, 0.0, -0.12]}
        - {relative_to: target}
      grasp:  # the plug as cable_insertion holds it, along the tool axis, shell forward
        hold:
          plug: {position: [0.0, 0.0, 0.0], rpy_deg: [0, 90, 0]}
          plug_shell: {position: [0.0, 0.0, 0.0143], rpy_deg: [0, 90, 0]}
        hide: [cable_1, cable_2, cable_3]
        gripper_opening: 0.012
      retreat_mm: 60
    - name: insert  # cable_insertion's target and task
      target: {relative_to: port, position: [-0.0240, 0.0, 0.0], rpy_deg: [180, -90, 0]}
      task: {axis_e: [0, 0, 1], length_mm: 12.0, lateral_tol_mm: 0.3, angle_tol_deg: 1.5, speed_mm_s: 20.0}
      demo:  # up from the holder, across to 10 cm in front of the port, then along the port axis
        - {relative_to: start}
        - {relative_to: start, position: [0.0, 0.0, -0.10]}
        - {relative_to: target, position: [0.0, 0.0, -0.10]}
        - {relative_to: target}
