# The bench machinery on the reference plugin only: a free-flying camera, an oracle estimator with three noise
# levels. No simulator, no model: seconds to run. `vgmvs bench configs/bench/kinematic.yaml --out /tmp/bench`
name: "Kinematic bench (reference plugin: oracle estimator, free-flying camera)"
seed: 0
loop: {tau_t_mm: 0.3, tau_R_deg: 0.3, timeout_s: 60.0}
settings:
  small: {label: Small, eval_type: Init. pose pert., perturbation: small, trials: 10}
  large: {label: Large, eval_type: Init. pose pert., perturbation: large, trials: 10}
methods:
  oracle:
    label: Oracle
    weights: "none (ground truth)"
    estimator: {type: oracle}
  oracle_noisy:
    label: Oracle + noise
    weights: "none (ground truth + 0.2 mm / 0.1 deg Gaussian noise)"
    estimator: {type: oracle, translation_noise_mm: 0.2, rotation_noise_deg: 0.1}
    reseed_estimator: true
  oracle_scale:
    label: Oracle, 20 % short + noise
    weights: "none (ground truth translation x 0.8 + 0.1 mm / 0.05 deg noise, like an unadapted model)"
    estimator: {type: oracle, scale: 0.8, translation_noise_mm: 0.1, rotation_noise_deg: 0.05}
    reseed_estimator: true
tasks:
  kinematic:
    label: Kinematic
    scene: {type: kinematic_scene}
    robot: {type: kinematic}
    settings: [small, large]
    methods: [oracle, oracle_noisy, oracle_scale]
plot: {task: kinematic, setting: large, trial: 0}
