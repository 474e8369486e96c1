# Where does the free plant on a moving belt stop sticking? No controller: the verdict is the
# plant's own, and eq. 14 of the paper decides it (pure slip iff v0 > v0* = omega mu_k N / k
# from rest). The report's map draws that closed-form boundary over the simulated verdicts:
#   friction_osc_campaign config/campaigns/belt_stick_boundary.yaml --report belt.html
name: belt_stick_boundary
scenario:
  name: free_belt
  plant: {params: {base_velocity: 0.5, mu_static: 1.0, mu_kinetic: 0.6, normal_force: 1.0}}
  duration: 15.0
  assessments:
    - {kind: no_stick_after, t: 1.0}
    - {kind: stick_fraction, after: 5.0, below: 0.2}
vary:
  plant.params.base_velocity: {uniform: [0.2, 1.0]}
  plant.params.mu_kinetic: {uniform: [0.3, 0.9]}
samples: 128
sampling: sobol
seed: 1
# Eq. 14 says exactly half of this box slips (the area where v0 > mu_k): the pass rate's
# interval must hold 0.5.
require: {pass_rate: 0.4}
report: {map: [plant.params.base_velocity, plant.params.mu_kinetic]}
