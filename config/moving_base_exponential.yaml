# Moving base, negative-slope (exponential) law (paper section 3.2, Figs. 5-6), delta = 1 s/m.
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
    drive_amplitude: 0.0
    drive_frequency: 0.0
