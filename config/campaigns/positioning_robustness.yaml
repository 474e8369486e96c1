# Does the positioning controller of config/scenarios/positioning.yaml hold over a rig's
# friction and mass? 64 Sobol draws:
#   friction_osc_campaign config/campaigns/positioning_robustness.yaml --controller \
#     "python:friction_osc_ros.testing.controllers:pid_coulomb(20.0, 5.0, 6.0, 0.001, 0.6)"
# config/tuning/pid_coulomb_positioning.yaml tunes that controller's gains over it.
name: positioning_robustness
scenario: ../scenarios/positioning.yaml
vary:
  plant.params.mu_static: {uniform: [0.8, 1.3]}
  plant.params.mu_kinetic: {uniform: [0.5, 0.7]}
  plant.params.mass: {normal: {mean: 1.0, stddev: 0.1}, bounds: [0.7, 1.3]}
samples: 64
sampling: sobol
seeds: {per_run: true}
seed: 11
require: {pass_rate: 0.9}
