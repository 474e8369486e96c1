# Hold the mass at x = 0.5 m on a fixed base against force-disturbance steps, with a noisy,
# quantized, delayed position sensor, a noisy velocity sensor and a saturated, rate-limited,
# delayed actuator. A PD controller (kp = 20, kd = 6) is enough:
#   friction_osc_test config/scenarios/disturbance_rejection.yaml \
#     --controller "python:friction_osc_ros.testing.controllers:pid(0.5, 20.0, 0.0, 6.0, 0.002)"
name: disturbance_rejection
plant:
  params: {base_velocity: 0.0, mu_static: 0.3, mu_kinetic: 0.2}
duration: 20.0
step_size: 0.001
controller: {period: 0.002}
inputs:
  disturbance_force:
    - {at: 8.0, step: 2.0}
    - {at: 12.0, step: 0.0}
sensors:
  position: {noise: {type: gaussian_quantized, mean: 0.0, stddev: 1.0e-4, bias_mean: 0.0,
             bias_stddev: 0.0, dynamic_bias_stddev: 0.0, dynamic_bias_correlation_time: 0.0,
             precision: 1.0e-5}, delay: 0.002, dropout: 0.0}
  velocity: {noise: {type: gaussian, stddev: 1.0e-3}}
actuator:
  force: {min: -12.0, max: 12.0, rate_limit: 200.0, time_constant: 0.0, delay: 0.001,
          deadband: 0.0}
seed: 1
assessments:
  - {kind: settles, signal: x, target: 0.5, tolerance: 0.02, by: 6.0, hold: 1.5}
  - {kind: max_abs, signal: force_applied, limit: 12.0}
  - {kind: rms_error, signal: x, reference: 0.5, after: 14.0, below: 0.03}
