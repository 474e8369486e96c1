# Belt-speed steps against demo_controller's active damping (F = -0.8 x'): stick-slip must be
# gone after the first breakaway, whatever the belt speed does.
#   friction_osc_test config/scenarios/belt_speed_steps.yaml --controller demo_controller
name: belt_speed_steps
plant: {preset: moving_base_coulomb}
duration: 30.0
step_size: 0.001
controller: {period: 0.001}
inputs:
  base_velocity:
    - {at: 0.0, value: 0.5}
    - {at: 10.0, ramp_to: 0.3, over: 2.0}
    - {at: 20.0, value: 0.6}
assessments:
  - {kind: no_stick_after, t: 8.0}
  - {kind: stick_fraction, after: 8.0, below: 0.001}
  - {kind: max_abs, signal: force_command, limit: 2.0}
