# How robust is the hunting PID of config/scenarios/pid_hunting.yaml to the rig's friction,
# mass and encoder noise? 64 Sobol draws x 2 noise levels = 128 runs:
#   friction_osc_campaign config/campaigns/pid_hunting_robustness.yaml \
#     --controller "python:friction_osc_ros.testing.controllers:pid(0.8, 3.0, 4.0, 6.0, 0.001)" \
#     --report campaign.html
name: pid_hunting_robustness
scenario: ../scenarios/pid_hunting.yaml
vary:
  plant.params.mu_static: {uniform: [0.8, 1.2]}
  plant.params.mass: {normal: {mean: 1.0, stddev: 0.05}, bounds: [0.8, 1.2]}
  sensors.position.noise.stddev: {grid: [1.0e-5, 1.0e-3]}
samples: 64
sampling: sobol
seeds: {per_run: true}
seed: 7
require: {pass_rate: 0.95}
