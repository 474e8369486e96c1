# The paper's Figs. 9-11 plant (forced response with a moving base, negative-slope law, eta =
# 1.25) with no controller: a check of the plant itself and of the open-loop stick-slip.
#   friction_osc_test config/scenarios/forced_moving_base.yaml
name: forced_moving_base
plant: {preset: forced_moving_base_fig9_11}
duration: 120.0
step_size: 0.001
assessments:
  - {kind: stick_fraction, after: 60.0, below: 0.5}
  - {kind: max_abs, signal: x, limit: 3.0}
  - {kind: limit_cycle_amplitude, signal: x, after: 60.0, below: 2.0}
