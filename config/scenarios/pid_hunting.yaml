# PID position control of the mass at a fixed base (v0 = 0) under Coulomb friction with
# mu_s > mu_k: the integral winds up while the mass sticks, it breaks away, overshoots and
# sticks again on the other side - the classic hunting limit cycle. The assessments are what a
# position controller should achieve; the PID below fails them, which is the point:
#   friction_osc_test config/scenarios/pid_hunting.yaml \
#     --controller "python:friction_osc_ros.testing.controllers:pid(0.8, 3.0, 4.0, 6.0, 0.001)"
name: pid_hunting
plant:
  params: {base_velocity: 0.0, mu_static: 1.0, mu_kinetic: 0.6, normal_force: 1.0}
duration: 60.0
step_size: 0.001
controller: {period: 0.001}
assessments:
  - {kind: settles, signal: x, target: 0.8, tolerance: 0.01, by: 20.0, hold: 10.0}
  - {kind: limit_cycle_amplitude, signal: x, after: 30.0, below: 0.001}
  - {kind: max_abs, signal: force_command, limit: 10.0}
