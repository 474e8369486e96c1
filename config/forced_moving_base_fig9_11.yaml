# Forced response with moving base (paper section 4.3, Figs. 9-11): v0 = 0.5 m/s, mu_s = 1.0,
# mu_k = 0.8, delta = 1 s/m, u_s = 0.5 m, eta = 1.25 (one-transition orbit of Fig. 11a).
friction_oscillator:
  ros__parameters:
    mass: 1.0
    stiffness: 1.0
    normal_force: 1.0
    mu_static: 1.0
    mu_kinetic: 0.8
    friction_law: 'exponential'
    decay: 1.0
    base_velocity: 0.5
    drive_amplitude: 0.5
    drive_frequency: 1.25
