# Stribeck law with viscous damping: the stick-slip experiment of Canudas de Wit et al. (IEEE TAC
# 1995, Table I: F_C = 1 N, F_S = 1.5 N, v_s = 1 mm/s, sigma_2 = 0.4 N s/m, m = 1 kg), a spring
# k = 2 N/m pulled at 0.1 m/s.
friction_oscillator:
  ros__parameters:
    mass: 1.0
    stiffness: 2.0
    normal_force: 1.0
    mu_static: 1.5
    mu_kinetic: 1.0
    friction_law: 'stribeck'
    stribeck_velocity: 0.001
    stribeck_exponent: 2.0
    viscous_damping: 0.4
    base_velocity: 0.1
    drive_amplitude: 0.0
    drive_frequency: 0.0
