"""The compiled switch-model kernel agrees with the pure-Python switch engine."""
import numpy as np
import pytest

from friction_osc_ros.analysis import bifurcation_diagram, orbit_period, transition_map
from friction_osc_ros.dynamics import OscillatorParams
from friction_osc_ros.dynamics.kernel import available
from friction_osc_ros.presets import FIG10

pytestmark = pytest.mark.skipif(not available(), reason='numba is not installed')


@pytest.mark.parametrize('p', [FIG10.replace(drive_frequency=1.25),
                               FIG10.replace(drive_frequency=1.48),
                               FIG10.replace(friction_law='coulomb', drive_frequency=0.7,
                                             base_velocity=0.3),
                               OscillatorParams(mu_static=1.0, mu_kinetic=0.8,
                                                base_velocity=0.5)],
                         ids=['exp-eta1.25', 'exp-eta1.48', 'coulomb-forced', 'coulomb'])
def test_kernel_matches_the_python_switch_engine(p):
    compiled = transition_map(p, x0=0.3, xdot0=0.1, n_transitions=30, transient=300.0,
                              kernel='numba')
    python = transition_map(p, x0=0.3, xdot0=0.1, n_transitions=30, transient=300.0)
    np.testing.assert_allclose(compiled.t, python.t, rtol=0, atol=1e-7)
    np.testing.assert_allclose(compiled.x, python.x, rtol=0, atol=1e-7)


def test_kernel_gives_the_same_periods():
    values = [1.25, 1.48, 1.58]
    kwargs = dict(n_transitions=60, transient=8000.0, progress=False)
    compiled = bifurcation_diagram(FIG10, 'eta', values, kernel='numba', **kwargs)
    python = bifurcation_diagram(FIG10, 'eta', values, **kwargs)
    assert compiled.j == python.j == [1, 2, 1]
    assert orbit_period(FIG10.replace(drive_frequency=1.48), transient=8000.0,
                        n_transitions=60, kernel='numba') == 2


def test_kernel_needs_the_switch_method():
    with pytest.raises(ValueError, match='switch'):
        transition_map(FIG10, kernel='numba', method='event')


def test_kernel_finds_a_guard_that_dips_and_returns_within_one_step():
    # Pure slip on a circle about (a, 0) whose top pokes 1e-7 m/s into the stick band: v_rel
    # dips below vbar for ~1e-3 of a 0.5-long step and comes back, so both step ends are in
    # slip. The engine sticks there; so must the kernel.
    from friction_osc_ros.dynamics import SwitchEngine
    from friction_osc_ros.dynamics.kernel import switch_transitions
    p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)
    a, radius = p.kinetic_deflection, 0.5 - p.stick_band + 1e-7
    engine = SwitchEngine(p, x0=a + radius, xdot0=0.0)
    step = engine.advance_to(20.0)
    sticks = [e.t for e in step.events if e.kind == 'stick']
    assert sticks, 'the engine should stick at the top of the circle'
    times, _ = switch_transitions(p, a + radius, 0.0, 0.0, 1, 20.0)
    assert len(times) == 1
    slips = [e.t for e in step.events if e.kind == 'slip']
    assert times[0] == pytest.approx(slips[0], abs=1e-7)
