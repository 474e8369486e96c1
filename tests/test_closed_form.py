"""The event engine against the paper's closed forms, on many seeded random parameter sets."""
import math

import numpy as np
import pytest

from friction_osc_ros.dynamics import closed_form, OscillatorParams, simulate

RTOL = 1e-9
N_CASES = 40


def random_params(rng: np.random.Generator) -> OscillatorParams:
    mu_s = rng.uniform(0.2, 1.5)
    return OscillatorParams(mass=rng.uniform(0.2, 5.0), stiffness=rng.uniform(0.5, 50.0),
                            normal_force=rng.uniform(0.1, 20.0), mu_static=mu_s,
                            mu_kinetic=mu_s * rng.uniform(0.3, 0.95),
                            base_velocity=rng.uniform(0.05, 2.0))


def steady_cycle(p, x0, xdot0):
    n = closed_form.transient_slip_modes(p, x0, xdot0)
    duration = (n / 2 + 8) * (2 * math.pi / p.omega + closed_form.steady_stick_duration(p))
    traj = simulate(p, duration, x0=x0, xdot0=xdot0, method='event', sample_dt=None)
    sticks = [e for e in traj.events if e.kind == 'stick']
    slips = [e for e in traj.events if e.kind == 'slip']
    assert len(sticks) >= 3 and len(slips) >= 3
    return traj, sticks, slips


@pytest.mark.parametrize('seed', range(N_CASES))
def test_limit_cycle_matches_closed_form(seed):
    rng = np.random.default_rng(seed)
    p = random_params(rng)
    x0, xdot0 = rng.uniform(-3, 3) * p.u0, rng.uniform(-1, 0.9) * p.base_velocity
    if closed_form.in_pure_slip_region(p, x0, xdot0):
        x0 += 10 * (p.u0 + p.base_velocity / p.omega)
    traj, sticks, slips = steady_cycle(p, x0, xdot0)
    stick_duration = slips[-1].t - max(e.t for e in sticks if e.t < slips[-1].t)
    slip_duration = sticks[-1].t - max(e.t for e in slips if e.t < sticks[-1].t)
    period = sticks[-1].t - sticks[-2].t
    assert stick_duration == pytest.approx(closed_form.steady_stick_duration(p), rel=RTOL)
    assert slip_duration == pytest.approx(closed_form.steady_slip_duration(p), rel=RTOL)
    assert period == pytest.approx(closed_form.steady_period(p, x0, xdot0), rel=RTOL)
    cycle = closed_form.limit_cycle(p)
    breakaway = slips[-1]
    a = p.kinetic_deflection
    radius = math.hypot(breakaway.x - a, breakaway.v / p.omega)
    assert breakaway.x == pytest.approx(cycle.stick_end, rel=RTOL)
    assert sticks[-1].x == pytest.approx(cycle.stick_start, rel=RTOL, abs=RTOL * p.u0)
    assert radius == pytest.approx(cycle.radius, rel=RTOL)
    assert a + radius == pytest.approx(closed_form.max_displacement(p, x0, xdot0), rel=RTOL)
    # x_max from the sampled steady motion (last cycle), checked at the sampling's accuracy.
    fine = simulate(p, sticks[-1].t, x0=x0, xdot0=xdot0, method='event',
                    sample_dt=period / 20000)
    last = fine.t >= sticks[-2].t
    assert fine.x[last].max() == pytest.approx(closed_form.max_displacement(p, x0, xdot0),
                                               rel=1e-6)


def count_slip_modes(p, x0, xdot0):
    """Slip modes before the first stick: 1 + sign changes of v_rel, from dense samples."""
    traj = simulate(p, 200 * 2 * math.pi / p.omega, x0=x0, xdot0=xdot0, method='event',
                    sample_dt=1e-3 / p.omega)
    first = next(e for e in traj.events if e.kind == 'stick')
    if traj.t[0] == first.t or (abs(traj.v[0] - p.base_velocity) < 1e-15
                                 and traj.stick[0]):
        return 0
    w = p.base_velocity - traj.v[(traj.t < first.t) & ~traj.stick]
    w = w[np.abs(w) > 1e-9 * p.base_velocity]
    return 1 + int(np.count_nonzero(np.diff(np.sign(w)) != 0))


@pytest.mark.parametrize('seed', range(25))
def test_transient_slip_modes(seed):
    rng = np.random.default_rng(100 + seed)
    p = random_params(rng).replace(mu_kinetic=0.3, mu_static=0.6)
    V = p.base_velocity / p.omega
    x0 = rng.uniform(-8, 8) * p.u0
    xdot0 = p.omega * rng.choice([rng.uniform(-3, 3) * V, V])
    expected = closed_form.transient_slip_modes(p, x0, xdot0)
    if expected is None:
        assert closed_form.in_pure_slip_region(p, x0, xdot0)
        return
    assert count_slip_modes(p, x0, xdot0) == expected


def test_transient_slip_modes_on_the_belt_line():
    p = OscillatorParams(mu_static=0.6, mu_kinetic=0.3, base_velocity=0.5)
    b, a = p.static_deflection, p.kinetic_deflection
    assert closed_form.transient_slip_modes(p, 0.9 * b, 0.5) == 0
    for n in (1, 2, 3):
        x0 = b + (2 * n - 1) * a  # middle of the n-th segment
        assert closed_form.transient_slip_modes(p, x0, 0.5) == n
        assert closed_form.transient_slip_modes(p, -x0, 0.5) == n
        assert count_slip_modes(p, x0, 0.5) == n


@pytest.mark.parametrize('seed', range(20))
def test_pure_slip_below_and_above_critical_velocity(seed):
    rng = np.random.default_rng(200 + seed)
    p = random_params(rng)
    x0, xdot0 = rng.uniform(-2, 2) * p.u0, rng.uniform(-1, 1) * p.omega * p.u0
    v_star = closed_form.critical_base_velocity(p, x0, xdot0)
    duration = 20 * 2 * math.pi / p.omega
    above = p.replace(base_velocity=v_star * (1 + 1e-6))
    traj = simulate(above, duration, x0=x0, xdot0=xdot0, method='event', sample_dt=None)
    assert traj.events == []
    assert closed_form.in_pure_slip_region(above, x0, xdot0)
    radius = closed_form.pure_slip_radius(above, x0, xdot0)
    assert np.abs(np.hypot(traj.x - above.kinetic_deflection, traj.v / p.omega)
                  - radius).max() < 1e-12 * max(radius, p.u0)
    assert closed_form.max_displacement(above, x0, xdot0) == pytest.approx(
        above.kinetic_deflection + radius, rel=1e-12)
    below = p.replace(base_velocity=v_star * (1 - 1e-6))
    traj = simulate(below, duration, x0=x0, xdot0=xdot0, method='event', sample_dt=None)
    assert traj.events and traj.events[0].kind == 'stick'
    # At exactly v0 = v0* the circle grazes the belt line: the contact is caught as a stick.
    at = p.replace(base_velocity=v_star)
    traj = simulate(at, duration, x0=x0, xdot0=xdot0, method='event', sample_dt=None)
    assert traj.events and traj.events[0].kind == 'stick'


def test_equal_coefficients_give_circle_period():
    p = OscillatorParams(mu_static=0.5, mu_kinetic=0.5, base_velocity=0.4)
    assert closed_form.steady_stick_duration(p) == 0.0
    assert closed_form.steady_slip_duration(p) == pytest.approx(2 * math.pi / p.omega)
    assert closed_form.steady_period(p, 3.0, 0.0) == pytest.approx(2 * math.pi / p.omega)


def test_closed_forms_refuse_where_they_do_not_apply():
    with pytest.raises(ValueError, match='friction_law'):
        closed_form.steady_stick_duration(OscillatorParams(friction_law='exponential'))
    with pytest.raises(ValueError, match='drive_amplitude'):
        closed_form.limit_cycle(OscillatorParams(drive_amplitude=1.0, drive_frequency=1.0))
    with pytest.raises(ValueError, match='base_velocity'):
        closed_form.steady_slip_duration(OscillatorParams(base_velocity=0.0))


def test_steady_dissipated_energy_matches_simulation():
    p = OscillatorParams(mass=2.0, stiffness=3.0, normal_force=1.5, mu_static=0.9,
                         mu_kinetic=0.5, base_velocity=0.7)
    traj, sticks, _ = steady_cycle(p, 2.0, 0.0)
    fine = simulate(p, sticks[-1].t, x0=2.0, method='event', sample_dt=1e-5)
    last = fine.t >= sticks[-2].t
    power = fine.friction[last] * (p.base_velocity - fine.v[last])
    energy = np.trapezoid(power, fine.t[last])
    assert energy == pytest.approx(closed_form.steady_dissipated_energy(p), rel=1e-6)


@pytest.mark.parametrize('eta', [0.3, 0.7, 1.6, 2.5])
def test_forced_response_follows_eq27_above_critical_velocity(eta):
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, drive_amplitude=0.5,
                         drive_frequency=eta)
    v_star = closed_form.forced_critical_base_velocity(p)
    p = p.replace(base_velocity=1.001 * v_star)
    x0, xdot0 = closed_form.forced_initial_condition(p)
    traj = simulate(p, 60.0, x0=x0, xdot0=xdot0, method='event', sample_dt=0.01)
    assert traj.events == []
    np.testing.assert_allclose(traj.v, closed_form.forced_slip_velocity(p, traj.t),
                               atol=1e-12)
    below = p.replace(base_velocity=0.999 * v_star)
    traj = simulate(below, 60.0, x0=x0, xdot0=xdot0, method='event', sample_dt=None)
    assert traj.events


def test_forced_critical_velocity_at_resonance_is_infinite():
    p = OscillatorParams(drive_amplitude=1.0, drive_frequency=1.0)
    assert closed_form.forced_critical_base_velocity(p) == math.inf
