# Move the mass from rest at x = 0 to x = 0.5 m on a fixed base (v0 = 0) in 10 s, with a noisy
# encoder, a noisy velocity estimate and a saturated, lagging force actuator: the positioning
# test of friction compensation. A PID with Coulomb feed-forward on the planned move:
#   friction_osc_test config/scenarios/positioning.yaml --controller \
#     "python:friction_osc_ros.testing.controllers:pid_coulomb(20.0, 5.0, 6.0, 0.001, 0.6)"
name: positioning
plant:
  params: {base_velocity: 0.0, mu_static: 1.0, mu_kinetic: 0.6, normal_force: 1.0}
duration: 10.0
step_size: 0.001
controller: {period: 0.001}
inputs:
  reference_position:
    - {at: 0.0, value: 0.0}
    - {at: 0.5, ramp_to: 0.5, over: 2.0}
sensors:
  position: {noise: {type: gaussian, stddev: 1.0e-4}}
  velocity: {noise: {type: gaussian, stddev: 1.0e-3}}
actuator:
  force: {min: -8.0, max: 8.0, time_constant: 0.005}
seed: 1
assessments:
  - {kind: following_error, signal: x, below: 0.05}
  - {kind: settles, signal: x, target: 0.5, tolerance: 0.005, by: 5.0, hold: 4.0}
  - {kind: control_effort, after: 0.0, below: 40.0}
