"""The paper's analyses: transition map, periodic orbits, sweeps, critical velocities."""
from concurrent.futures import Executor, Future
import math

import numpy as np
import pytest

from friction_osc_ros.analysis import (
    bifurcation_diagram,
    critical_base_velocity_numeric,
    orbit_period,
    transition_map,
)
from friction_osc_ros.dynamics import closed_form, OscillatorParams
from friction_osc_ros.presets import FIG10

RTOL = 1e-6
# Located with a sweep of eta in [1, 1.6] (step 0.01, 8000 s transient): j = 2 on
# 1.45 <= eta <= 1.52 (README, Fig. 10); no period <= 16 at 1.42-1.44 and 1.54.
PERIOD2_ETA = 1.48
APERIODIC_ETA = 1.43
TRANSIENT = 8000.0


class SerialExecutor(Executor):
    """Runs each job at once in this process (the serial reference)."""

    def submit(self, fn, *args, **kwargs):
        future = Future()
        future.set_result(fn(*args, **kwargs))
        return future


@pytest.mark.parametrize('seed', range(4))
def test_numeric_critical_velocity_matches_eq14(seed):
    rng = np.random.default_rng(seed)
    p = OscillatorParams(mass=rng.uniform(0.5, 2), stiffness=rng.uniform(0.5, 4),
                         mu_static=1.0, mu_kinetic=0.7)
    x0, xdot0 = rng.uniform(-2, 2), rng.uniform(-1, 1)
    expected = closed_form.critical_base_velocity(p, x0, xdot0)
    found = critical_base_velocity_numeric(p, x0, xdot0, window=4 * math.pi / p.omega,
                                           rtol=RTOL)
    assert found == pytest.approx(expected, rel=2 * RTOL)
    assert found >= expected * (1 - 1e-12)  # the bisection returns a no-stick speed


@pytest.mark.parametrize('eta', [0.4, 0.8, 1.6, 2.5])
def test_numeric_critical_velocity_matches_eq30(eta):
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, drive_amplitude=1.0,
                         drive_frequency=eta)
    x0, xdot0 = closed_form.forced_initial_condition(p)
    found = critical_base_velocity_numeric(p, x0, xdot0, window=3 * 2 * math.pi / eta,
                                           rtol=RTOL)
    assert found == pytest.approx(closed_form.forced_critical_base_velocity(p), rel=2 * RTOL)


@pytest.mark.slow
def test_exponential_critical_velocity_grows_with_the_window():
    p = OscillatorParams(friction_law='exponential', decay=1.0)
    short = critical_base_velocity_numeric(p, 1.5, 0.0, window=20.0, rtol=1e-3)
    long = critical_base_velocity_numeric(p, 1.5, 0.0, window=80.0, rtol=1e-3)
    assert long > short


@pytest.mark.parametrize('method', ['event', 'switch'])
def test_limit_cycle_is_a_one_transition_orbit(method):
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)
    j, evidence = orbit_period(p, n_transitions=40, transient=100.0, method=method,
                               return_evidence=True)
    assert j == 1 and len(evidence.distinct) == 1
    assert evidence.transitions.intervals[-1] == pytest.approx(
        closed_form.steady_period(p, 0.0, 0.0), rel=1e-9 if method == 'event' else 3e-2)


@pytest.mark.parametrize('method', ['switch', 'event'])
def test_period_two_window_of_fig10(method):
    p = FIG10.replace(drive_frequency=PERIOD2_ETA)
    j, evidence = orbit_period(p, n_transitions=60, transient=TRANSIENT, method=method,
                               return_evidence=True)
    assert j == 2
    assert len(evidence.distinct) == 2
    assert evidence.mismatch[1] > 1e-3  # really two distinct transitions, not one


def test_no_period_is_reported_with_its_evidence():
    p = FIG10.replace(drive_frequency=APERIODIC_ETA)
    j, evidence = orbit_period(p, n_transitions=100, transient=TRANSIENT, max_period=16,
                               return_evidence=True)
    assert j is None
    assert len(evidence.distinct) > 16
    assert set(evidence.mismatch) == set(range(1, 17))
    assert min(evidence.mismatch.values()) > 1e-6


def test_transition_map_phases_and_displacements():
    p = FIG10.replace(drive_frequency=1.25)
    tm = transition_map(p, n_transitions=50, transient=500.0)
    assert len(tm.t) == len(tm.phase) == len(tm.x) == 50
    assert np.all(tm.t >= 500.0) and np.all(np.diff(tm.t) > 0)
    assert np.all((tm.phase >= 0) & (tm.phase < 2 * math.pi))
    # At a breakaway x = b + u_s cos(phi) (section 4.1, no force command).
    np.testing.assert_allclose(tm.x, p.static_deflection + p.u_s * np.cos(tm.phase),
                               atol=2e-3)


def test_sweep_reproducible_and_independent_of_the_executor(tmp_path):
    values = [1.3, PERIOD2_ETA, 1.58]
    kwargs = dict(n_transitions=40, transient=2000.0, progress=False)
    parallel = bifurcation_diagram(FIG10, 'eta', values, **kwargs)
    again = bifurcation_diagram(FIG10, 'eta', values, **kwargs)
    serial = bifurcation_diagram(FIG10, 'eta', values, executor=SerialExecutor(), **kwargs)
    for other in (again, serial):
        assert other.j == parallel.j
        for a, b in zip(parallel.x, other.x, strict=True):
            np.testing.assert_array_equal(a, b)
    parallel.save(str(tmp_path / 'sweep.npz'))
    parallel.save(str(tmp_path / 'sweep.csv'))
    loaded = np.load(tmp_path / 'sweep.npz')
    np.testing.assert_array_equal(loaded['values'], values)
    assert (tmp_path / 'sweep.csv').read_text().count('\n') == 1 + sum(map(len, parallel.x))


def test_sweep_rejects_unknown_parameters():
    with pytest.raises(ValueError, match='parameter'):
        bifurcation_diagram(FIG10, 'colour', [1.0], progress=False)
