"""The Stribeck law with viscous damping: its limits, its closed form in pure slip, the node."""
import math

import numpy as np
import pytest

from friction_osc_ros.dynamics import make_engine, OscillatorParams, simulate, SwitchEngine
from friction_osc_ros.presets import MOVING_BASE_STRIBECK

BASE = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)


def _stick_durations(p, method, duration=40.0):
    ev = simulate(p, duration, method=method, sample_dt=None).events
    return [b.t - a.t for a, b in zip(ev, ev[1:], strict=False)
            if a.kind == 'stick' and b.kind == 'slip']


@pytest.mark.parametrize('method', ['event', 'switch'])
@pytest.mark.parametrize('decay', [0.5, 1.0, 3.0])
def test_exponent_one_without_damping_is_the_exponential_law(method, decay):
    exponential = BASE.replace(friction_law='exponential', decay=decay)
    stribeck = BASE.replace(friction_law='stribeck', stribeck_velocity=1.0 / decay,
                            stribeck_exponent=1.0, viscous_damping=0.0)
    a, b = _stick_durations(exponential, method), _stick_durations(stribeck, method)
    assert len(a) == len(b) >= 3
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_a_very_large_stribeck_velocity_is_coulomb_at_the_static_level():
    coulomb = BASE.replace(mu_kinetic=BASE.mu_static, base_velocity=0.3,
                           drive_amplitude=0.4, drive_frequency=0.7)
    stribeck = coulomb.replace(friction_law='stribeck', mu_kinetic=0.2,
                               stribeck_velocity=1e7, viscous_damping=0.0)
    a, b = (simulate(p, 40.0, method='switch', sample_dt=0.01) for p in (coulomb, stribeck))
    assert a.stick.any() and (~a.stick).any()  # it sticks and slips
    np.testing.assert_array_equal(a.stick, b.stick)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-8)
    np.testing.assert_allclose(b.friction, a.friction, rtol=0, atol=1e-7)


@pytest.mark.parametrize('method, tolerance', [('event', 1e-9), ('switch', 1e-6)])
def test_viscous_damping_in_pure_slip_follows_the_damped_oscillator(method, tolerance):
    # m x'' + sigma2 x' + k x = F_C + sigma2 v0 while v_rel = v0 - x' > 0 (the belt outruns the
    # mass throughout); v_s is so small that the Stribeck term has died out at these speeds.
    m, k, fn, mu_k, sigma2, v0 = 1.5, 2.0, 1.0, 0.8, 0.6, 5.0
    p = OscillatorParams(mass=m, stiffness=k, normal_force=fn, mu_static=1.0, mu_kinetic=mu_k,
                         friction_law='stribeck', stribeck_velocity=1e-6,
                         viscous_damping=sigma2, base_velocity=v0)
    traj = simulate(p, 20.0, method=method, sample_dt=0.01)
    assert not traj.stick.any() and np.all(v0 - traj.v > 0)
    omega = math.sqrt(k / m)
    zeta = sigma2 / (2.0 * math.sqrt(k * m))
    omega_d = omega * math.sqrt(1.0 - zeta ** 2)
    x_eq = (mu_k * fn + sigma2 * v0) / k
    a = -x_eq
    b = zeta * omega * a / omega_d  # x(0) = 0, x'(0) = 0
    t = traj.t
    x = x_eq + np.exp(-zeta * omega * t) * (a * np.cos(omega_d * t) + b * np.sin(omega_d * t))
    np.testing.assert_allclose(traj.x, x, rtol=0, atol=tolerance)
    friction = mu_k * fn + sigma2 * (v0 - traj.v)
    np.testing.assert_allclose(traj.friction, friction, rtol=0, atol=10 * tolerance)


def test_the_preset_sticks_and_slips_on_both_engines():
    for method in ('event', 'switch'):
        durations = _stick_durations(MOVING_BASE_STRIBECK, method, duration=60.0)
        assert len(durations) >= 3
    event = _stick_durations(MOVING_BASE_STRIBECK, 'event', 60.0)
    switch = _stick_durations(MOVING_BASE_STRIBECK.replace(stick_band=1e-6), 'switch', 60.0)
    assert switch[-1] == pytest.approx(event[-1], rel=1e-2)  # the band's error, small here


def test_validation_names_each_field_and_the_engines_it_runs_on():
    for field, value in (('stribeck_velocity', 0.0), ('stribeck_exponent', 0.0),
                         ('stribeck_exponent', 11.0), ('viscous_damping', -1.0)):
        with pytest.raises(ValueError, match=f'`{field}`'):
            BASE.replace(friction_law='stribeck', **{field: value})
    p = BASE.replace(friction_law='stribeck')
    assert type(make_engine(p, compiled=False)) is SwitchEngine
    from friction_osc_ros.dynamics import kernel
    if kernel.available():  # the compiled kernel has the law (tests/test_kernel.py)
        assert type(make_engine(p)) is kernel.CompiledSwitchEngine


@pytest.mark.ros
def test_the_node_runs_and_records_the_stribeck_law(launch, probe, tmp_path):
    from test_recording import record_lockstep

    from friction_osc_ros.logs import load_log
    path = tmp_path / 'stribeck.mcap'
    fields = ('mass', 'stiffness', 'normal_force', 'mu_static', 'mu_kinetic', 'friction_law',
              'stribeck_velocity', 'stribeck_exponent', 'viscous_damping')
    params = {name: getattr(MOVING_BASE_STRIBECK, name) for name in fields}
    record_lockstep(launch, probe, path, seconds=3.0, command_timeout=0.0, **params)
    log = load_log(str(path))
    assert log.params == MOVING_BASE_STRIBECK.replace(base_velocity=log.params.base_velocity)
    assert len(log.t) > 1000 and log.stick.any() and (~log.stick).any()
