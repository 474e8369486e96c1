# Tune the friction-compensating PID's gains over the positioning campaign's uncertainty:
#   friction_osc_tune config/tuning/pid_coulomb_positioning.yaml --report tune.html
# Every candidate is judged on the campaign's 64 draws (the same for all); the best is then
# judged on held-out draws (the campaign's seed + 1).
name: pid_coulomb_positioning
campaign: ../campaigns/positioning_robustness.yaml
controller: python:friction_osc_ros.testing.controllers:pid_coulomb
fixed: {period: 0.001, coulomb: 0.6}
gains:
  kp: {range: [2.0, 200.0], scale: log}
  ki: {range: [0.0, 60.0]}
  kd: {range: [0.5, 40.0], scale: log}
objective: {maximize: pass_rate}
tie_break: {minimize: control_effort.mean}
candidates: 60
optimizer: differential_evolution
seed: 1
