# far starts (30-45 cm, 30-45 deg: beyond the paper's large range) in the single-stage RAM insertion scene, with the
# oracle estimator (issue 26, docs/long_horizon.md): references chosen along a scripted approach vs the target alone.
#   vgmvs long-horizon bench long_horizon/ram_insertion_far_oracle --trials 10 --references auto,single
run:
  scene: {type: pybullet_scene, name: ram_insertion}
  robot:
    type: pybullet_thor
    gripper_opening: 0.004  # fingers on the DIMM module
    camera: {height: 120, width: 160, renderer: tiny}  # the oracle reads no pixels (see cable_pick_insert_oracle)
  estimator: {type: oracle}
  controller: {type: pbvs}
  loop: {rate_hz: 30, tau_t_mm: 0.05, tau_R_deg: 0.05, timeout_s: 60, settle_s: 0.2}
  trial: {perturbation: large, seed: 0, setting: none}
  safety: {max_distance_m: 0.6, workspace_margin_m: 0.6}  # far starts lie up to ~0.5 m from the target
long_horizon:
  perturbation: far
  references: auto
  grid_px: 4
  level: 0.5
  step_mm: 10
  step_deg: 3
  switching: {converged_t_mm: 5.0, converged_R_deg: 2.0, early: true}
  stages:
    - name: insert
      demo:  # straight back along the tool axis from the target: 45 cm, a key pose at 20 cm
        - {relative_to: target, position: [0.0, 0.0, -0.45]}
        - {relative_to: target, position: [0.0, 0.0, -0.20]}
        - {relative_to: target}
