# Moving base, Coulomb's law (paper section 3.1, Figs. 3-4): stick-slip limit cycle (eq. 11).
# u0 = Fn/k = 1 m and omega = 1 rad/s (not printed in the paper; implied).
friction_oscillator:
  ros__parameters:
    mass: 1.0
    stiffness: 1.0
    normal_force: 1.0
    mu_static: 1.0
    mu_kinetic: 0.8
    friction_law: 'coulomb'
    base_velocity: 0.5
    drive_amplitude: 0.0
    drive_frequency: 0.0
