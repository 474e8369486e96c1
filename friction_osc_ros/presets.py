"""Parameter sets of the paper's figures (pure: no plotting, no ROS).

The paper does not print u0 or omega; every preset takes m = k = Fn = 1 (u0 = 1 m, omega = 1
rad/s), as an independent check of the paper did (docs/model.md, section 7).
"""
from .dynamics import OscillatorParams

#: What every preset assumes that the paper does not print.
ASSUMED = 'u0 = Fn/k = 1 m, omega = 1 rad/s (m = k = Fn = 1; not printed in the paper)'
#: Figs. 3-4: moving base, Coulomb's law (section 3.1).
MOVING_BASE_COULOMB = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)
#: Figs. 5-6: moving base, negative-slope law (section 3.2).
MOVING_BASE_EXPONENTIAL = MOVING_BASE_COULOMB.replace(friction_law='exponential', decay=1.0)
#: The Stribeck law with viscous damping: the stick-slip experiment of Canudas de Wit et al.
#: (IEEE TAC 1995, Table I: F_C = 1 N, F_S = 1.5 N, v_s = 1 mm/s, sigma_2 = 0.4 N s/m, m = 1 kg),
#: a spring k = 2 N/m pulled at 0.1 m/s.
MOVING_BASE_STRIBECK = OscillatorParams(mass=1.0, stiffness=2.0, normal_force=1.0,
                                        mu_static=1.5, mu_kinetic=1.0, friction_law='stribeck',
                                        stribeck_velocity=1e-3, stribeck_exponent=2.0,
                                        viscous_damping=0.4, base_velocity=0.1)
#: LuGre friction on the same experiment: Table I (sigma_0 = 1e5 N/m) with the largest bristle
#: damping that keeps it dissipative, sigma_1 = sigma_2 F_C / (F_S - F_C) = 0.8 N s/m (Table I's
#: sqrt(1e5) N s/m is not: `lugre.dissipativity_violation`; the node warns, or refuses it when
#: `strict`).
MOVING_BASE_LUGRE = MOVING_BASE_STRIBECK.replace(friction_law='lugre', bristle_stiffness=1e5,
                                                 bristle_damping=0.8)
#: Figs. 7-8: forced response with a fixed base (section 4.2).
FIG78 = OscillatorParams(mu_static=0.5, mu_kinetic=0.1, base_velocity=0.0,
                         drive_amplitude=1.0, drive_frequency=0.1)
#: Figs. 9-11: forced response with a moving base, negative-slope law (section 4.3).
FIG10 = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, friction_law='exponential', decay=1.0,
                         base_velocity=0.5, drive_amplitude=0.5)
#: The frequency ratios of Fig. 11's five responses.
FIG11_ETAS = (1.250, 1.370, 1.415, 1.424, 1.431)
