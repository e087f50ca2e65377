# The reduced grid CI runs (1-2 trials per cell, a couple of minutes on 2 cores):
#   vgmvs bench configs/bench/ci.yaml --out runs/bench_ci
# The kinematic robot with the oracle, and one PyBullet task with the oracle on a camera that does not render
# (blank images, true poses: the oracle needs no pixels), through every setting of the paper's protocol.
name: "CI bench (reduced grid)"
seed: 0
loop: {rate_hz: 30, tau_t_mm: 0.3, tau_R_deg: 0.3, timeout_s: 60, settle_s: 0.2}
settings:
  small: {label: Small, eval_type: Init. pose pert., perturbation: small, trials: 2}
  large: {label: Large, eval_type: Init. pose pert., perturbation: large, trials: 2}
  occlusion_50: {label: 50% occ., eval_type: Scene dist., perturbation: small, disturbance: occlusion_50, trials: 1}
  dynamic: {label: Dynamic, eval_type: Scene dist., perturbation: small, disturbance: dynamic, trials: 1}
methods:
  oracle:
    label: Oracle
    weights: "none (ground truth)"
    estimator: {type: oracle}
  oracle_noisy:
    label: Oracle + noise
    weights: "none (ground truth + 0.1 mm / 0.05 deg Gaussian noise, reseeded per trial)"
    estimator: {type: oracle, translation_noise_mm: 0.1, rotation_noise_deg: 0.05}
    reseed_estimator: true
tasks:
  kinematic:
    label: Kinematic
    scene: {type: kinematic_scene}
    robot: {type: kinematic}
    settings: [small, large]
    methods: [oracle, oracle_noisy]
  cable_insertion:
    label: Cable insertion (no rendering)
    scene: {type: pybullet_scene, name: cable_insertion}
    robot: {type: pybullet_panda, gripper_opening: 0.012, camera: {height: 48, width: 64, render: false}}
    settings: [large, occlusion_50, dynamic]
    methods: [oracle]
plot: {task: kinematic, setting: large, trial: 0}
