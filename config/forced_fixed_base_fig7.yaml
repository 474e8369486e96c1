# Forced response, fixed base (paper section 4.2, Figs. 7-8): mu_s = 0.5, mu_k = 0.1,
# eta = 0.1, u_s = 1 m (F0 = k u_s), Coulomb; set friction_law: 'exponential' for the thick line.
friction_oscillator:
  ros__parameters:
    mass: 1.0
    stiffness: 1.0
    normal_force: 1.0
    mu_static: 0.5
    mu_kinetic: 0.1
    friction_law: 'coulomb'
    decay: 1.0
    base_velocity: 0.0
    drive_amplitude: 1.0
    drive_frequency: 0.1
