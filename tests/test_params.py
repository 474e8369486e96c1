import math

import pytest

from friction_osc_ros.dynamics import OscillatorParams


@pytest.mark.parametrize('field, value', [
    ('mass', 0.0), ('mass', -1.0), ('stiffness', 0.0), ('normal_force', -0.1),
    ('mu_static', -0.5), ('mu_kinetic', -0.1), ('mu_kinetic', 1.5), ('stick_band', 0.0),
    ('stick_band', -1e-4), ('decay', -1.0), ('drive_frequency', -1.0),
    ('mass', math.nan), ('base_velocity', math.inf), ('drive_amplitude', -math.inf),
    ('friction_law', 'stribek'), ('mass', 'heavy'), ('mass', True),
])
def test_invalid_field_is_named(field, value):
    with pytest.raises(ValueError, match=f'`{field}`'):
        OscillatorParams(**{field: value})


def test_derived_groups():
    p = OscillatorParams(mass=4.0, stiffness=16.0, normal_force=8.0, drive_amplitude=2.0,
                         drive_frequency=6.0)
    assert p.omega == 2.0
    assert p.u0 == 0.5
    assert p.u_s == 0.125
    assert p.eta == 3.0
    assert p.kinetic_deflection == pytest.approx(0.8 * 0.5)
    assert p.static_deflection == pytest.approx(1.0 * 0.5)


def test_replace_validates():
    p = OscillatorParams()
    assert p.replace(base_velocity=0.3).base_velocity == 0.3
    with pytest.raises(ValueError, match='`mu_kinetic`'):
        p.replace(mu_kinetic=2.0)
