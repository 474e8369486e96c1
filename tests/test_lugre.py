"""LuGre friction: the engine against solve_ivp, its consistency checks, dissipativity, and the
reference experiments of Canudas de Wit et al. (1995) with Table I's parameters."""
import math
import subprocess
import warnings

import numpy as np
import pytest

from friction_osc_ros.analysis import lugre as experiments
from friction_osc_ros.dynamics import (
    dissipativity_violation,
    DissipativityWarning,
    LuGreEngine,
    make_engine,
    make_law,
    OscillatorParams,
    simulate,
)
from friction_osc_ros.dynamics.lugre import friction_for_velocity
from friction_osc_ros.dynamics.reference import lugre_solve_ivp

TABLE_I = experiments.TABLE_I
F_S, F_C, SIGMA_0 = 1.5, 1.0, 1e5
#: Table I with the largest sigma_1 that keeps it dissipative (sigma_2 F_C / (F_S - F_C)).
DISSIPATIVE = TABLE_I.replace(bristle_damping=0.8)


def quiet_simulate(params, duration, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', DissipativityWarning)
        return simulate(params, duration, **kw)


@pytest.mark.parametrize('params', [
    TABLE_I.replace(stiffness=2.0, base_velocity=0.1),                    # stick-slip
    DISSIPATIVE.replace(stiffness=2.0, base_velocity=0.1),                # light bristle damping
    DISSIPATIVE.replace(stiffness=5.0, base_velocity=0.02, drive_amplitude=0.8,
                        drive_frequency=3.0, stribeck_exponent=1.0),      # driven, exponent 1
], ids=['table-I', 'sigma1-at-bound', 'driven'])
def test_the_engine_matches_solve_ivp_radau(params):
    t = np.arange(0.0, 4.0 + 1e-9, 0.01)
    reference = lugre_solve_ivp(params, t, rtol=1e-10, atol=1e-14)
    traj = quiet_simulate(params, 4.0, sample_dt=0.01, rtol=1e-8)
    assert len(traj.t) == len(t)
    assert np.abs(traj.x - reference[0]).max() < 2e-5
    assert np.abs(traj.v - reference[1]).max() < 5e-5
    assert np.abs(traj.bristle - reference[2]).max() < 5e-8


def test_one_millisecond_calls_give_the_continuous_run():
    params = TABLE_I.replace(stiffness=2.0, base_velocity=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', DissipativityWarning)
        engine = make_engine(params)
    assert isinstance(engine, LuGreEngine)
    x = []
    for k in range(1, 5001):
        engine.advance_to(k * 1e-3)
        x.append(engine.x)
    reference = lugre_solve_ivp(params, np.arange(1, 5001) * 1e-3, rtol=1e-11, atol=1e-14)
    assert np.abs(np.array(x) - reference[0]).max() < 2e-5
    assert engine.bristle == pytest.approx(reference[2][-1], abs=1e-8)


@pytest.mark.parametrize('speed', [2e-4, 1e-3, 3e-3, 0.1, 1.0])
def test_steady_slip_gives_the_stribeck_curve(speed):
    t = np.linspace(0.0, 40 * F_S / (SIGMA_0 * speed), 11)  # 40 relaxation times
    force, z = friction_for_velocity(TABLE_I, t, lambda tau: speed)
    curve = make_law(TABLE_I).slip_magnitude(speed) * TABLE_I.stiffness
    assert force[-1] == pytest.approx(curve, rel=1e-7)
    # and the plant: a mass on a spring over a fast belt settles where the spring holds F(v0)
    p = DISSIPATIVE.replace(stiffness=10.0, base_velocity=speed, viscous_damping=2.0,
                            bristle_damping=1.0)
    if speed >= 0.1:
        traj = simulate(p, 30.0, sample_dt=0.1)
        expected = make_law(p).slip_magnitude(speed)  # over k: the spring's deflection
        assert traj.x[-1] == pytest.approx(expected, rel=1e-6)
        assert traj.friction[-1] == pytest.approx(expected * p.stiffness, rel=1e-6)


def test_the_stick_flag_is_the_band_and_events_are_band_crossings():
    params = TABLE_I.replace(stiffness=2.0, base_velocity=0.1)
    traj = quiet_simulate(params, 20.0, sample_dt=1e-3)
    v_rel = params.base_velocity - traj.v
    inside = np.abs(v_rel) <= params.stick_band
    assert np.mean(traj.stick == inside) > 0.999  # samples at a crossing may differ
    for event in traj.events:
        assert abs(abs(params.base_velocity - event.v) - params.stick_band) < 1e-9


def test_dissipativity_bound_warns_rejects_and_means_what_it_says():
    reason = dissipativity_violation(TABLE_I)
    assert reason is not None and 'bristle_damping' in reason and '0.8' in reason
    assert dissipativity_violation(DISSIPATIVE) is None
    assert dissipativity_violation(TABLE_I.replace(mu_static=1.0)) is None  # F_S = F_C: any
    assert dissipativity_violation(TABLE_I.replace(friction_law='stribeck')) is None
    with pytest.warns(DissipativityWarning, match='sigma_2 F_C'):
        make_engine(TABLE_I)

    from friction_osc_ros.analysis.lugre import passivity_margin
    assert passivity_margin(DISSIPATIVE) > -1e-9  # >= 0: dissipative
    assert passivity_margin(TABLE_I) < -1e-4  # Table I as published gives energy back


def test_validation_names_the_lugre_fields():
    with pytest.raises(ValueError, match='bristle_stiffness'):
        OscillatorParams(friction_law='lugre', bristle_stiffness=0.0)
    with pytest.raises(ValueError, match='bristle_damping'):
        OscillatorParams(friction_law='lugre', bristle_damping=-1.0)
    with pytest.raises(ValueError, match='mu_kinetic'):
        OscillatorParams(friction_law='lugre', mu_kinetic=0.0)
    with pytest.raises(ValueError, match='compiled'):
        make_engine(DISSIPATIVE, compiled=True)
    assert isinstance(make_engine(DISSIPATIVE, method='event'), LuGreEngine)


# ----------------------------------------------------------------- the paper's experiments
def test_presliding_never_slides_and_follows_the_quasi_static_curve():
    run = experiments.presliding()
    peak = int(np.argmax(run.force))
    assert run.force[peak] == pytest.approx(0.95 * F_S, rel=1e-4)
    assert np.abs(run.v).max() < 0.05 * TABLE_I.stribeck_velocity  # no sliding
    assert run.x[peak] == pytest.approx(run.quasi_static(run.force[peak]), rel=2e-3)
    rising = slice(0, peak)
    small = (run.force[rising] > 0.02 * F_S) & (run.force[rising] < 0.1 * F_S)
    stiffness = run.force[rising][small] / run.x[rising][small]
    assert np.all(np.abs(stiffness / SIGMA_0 - 1) < 0.06)  # about F / sigma_0 at small force
    assert np.allclose(run.x[rising][small], run.quasi_static(run.force[rising][small]),
                       rtol=0.02)
    # The return: dz/dx = 1 + sigma_0 z / F_S, so it gives back (F_S/sigma_0) ln(1 + 0.95).
    back = (F_S / SIGMA_0) * math.log(1 + 0.95)
    assert run.x[peak] - run.x[-1] == pytest.approx(back, rel=0.02)


def test_frictional_lag_loop_opens_with_the_frequency():
    run = experiments.frictional_lag()
    widths = run.loop_widths()
    assert widths[0] < 0.02 and widths[1] > 3 * widths[0] and widths[2] > 1.3 * widths[1]
    slow = run.friction[0]
    steady = np.array([make_law(TABLE_I).slip_magnitude(v) for v in run.velocity[0]])
    assert np.abs(slow - steady * TABLE_I.stiffness).max() < 0.05  # near the Stribeck curve


def test_breakaway_force_falls_with_the_force_rate():
    rates = (1.0, 10.0, 50.0)
    forces = [experiments.breakaway_force(rate) for rate in rates]
    assert forces[0] == pytest.approx(F_S, rel=0.03)
    assert forces[0] > forces[1] > forces[2]


def test_stick_slip_of_the_pulled_mass_is_periodic():
    traj = experiments.stick_slip(duration=40.0)
    slips = [e for e in traj.events if e.kind == 'slip' and e.t > 5.0]
    breakaway = [2.0 * e.x for e in slips if 2.0 * e.x > 1.0]  # spring force at break-away
    assert len(breakaway) >= 4
    assert np.ptp(breakaway) < 1e-4 and 0.95 * F_S < breakaway[0] < F_S
    starts = [e.t for e in slips if 2.0 * e.x > 1.0]
    assert np.ptp(np.diff(starts)) < 1e-3  # one period


def test_pid_hunting_is_a_sustained_limit_cycle():
    run = experiments.pid_hunting(duration=80.0)
    error = run.setpoint - run.x
    late, later = (run.t > 40) & (run.t <= 60), run.t > 60
    amplitude = np.abs(error[late]).max()
    assert amplitude > 0.02  # the integral action never settles
    assert np.abs(error[later]).max() == pytest.approx(amplitude, rel=0.02)
    sticks = np.flatnonzero(np.diff(run.stick[run.t > 40].astype(int)) == 1)
    assert len(sticks) >= 3


# ----------------------------------------------------------------- the node
@pytest.mark.ros
def test_the_node_runs_records_and_guards_the_lugre_law(launch, probe, tmp_path):
    from rosprobe import Plant
    from std_msgs.msg import Float64

    from friction_osc_ros.logs import load_log
    from friction_osc_ros.presets import MOVING_BASE_LUGRE
    path = tmp_path / 'lugre.mcap'
    fields = ('mass', 'stiffness', 'normal_force', 'mu_static', 'mu_kinetic', 'friction_law',
              'stribeck_velocity', 'stribeck_exponent', 'viscous_damping', 'bristle_stiffness',
              'bristle_damping', 'base_velocity')
    node = launch(time_mode='lockstep', record=True, record_path=str(path), command_timeout=0.0,
                  **{name: getattr(MOVING_BASE_LUGRE, name) for name in fields})
    plant = Plant(probe)
    plant.wait_ready()
    bristle = []
    probe.create_subscription(Float64, '/bristle_deflection', lambda m: bristle.append(m.data),
                              10)
    # Table I as published breaks the dissipativity bound: run with a warning, refused only
    # when strict.
    assert plant.set_parameter('strict', True).successful
    refused = plant.set_parameter('bristle_damping', math.sqrt(1e5))
    assert not refused.successful and 'bristle_damping' in refused.reason, refused.reason
    assert 'strict' in refused.reason
    assert plant.set_parameter('strict', False).successful
    assert plant.set_parameter('bristle_damping', math.sqrt(1e5)).successful
    loop = 'friction_oscillator: loop'
    assert plant.wait(lambda: 'sigma_2 F_C / (F_S - F_C)' in (
        plant.diagnostic(loop, 'model_warning') or ''), 10.0)
    assert 'inject' in plant.diagnostic(loop, 'model_warning')
    assert plant.set_parameter('bristle_damping', MOVING_BASE_LUGRE.bristle_damping).successful
    assert plant.wait(lambda: plant.diagnostic(loop, 'model_warning') == '', 10.0)
    assert plant.set_parameter('viscous_damping', 0.5).successful  # the bound is now 1.0
    plant.spin_for(8.0)
    assert node.stop() == 0, node.output()
    log = load_log(str(path))
    assert log.params == MOVING_BASE_LUGRE.replace(viscous_damping=log.params.viscous_damping)
    assert log.bristle is not None and len(log.bristle) == len(log.t) > 1000
    assert np.abs(log.bristle).max() <= F_S / SIGMA_0 * (1 + 1e-9)
    assert log.stick.any() and (~log.stick).any()
    assert bristle and all(math.isfinite(z) for z in bristle)
    from test_recording import _cli_argv
    picture = tmp_path / 'lugre.png'
    result = subprocess.run(_cli_argv(str(path), '-o', str(picture)), capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert picture.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_parameter_change_keeps_the_bristles_and_scenarios_take_the_law(tmp_path):
    from friction_osc_ros.dynamics import continue_engine
    from friction_osc_ros.presets import MOVING_BASE_LUGRE
    engine = make_engine(MOVING_BASE_LUGRE)
    engine.advance_to(3.0)
    changed = continue_engine(engine, MOVING_BASE_LUGRE.replace(viscous_damping=0.5))
    assert (changed.t, changed.x, changed.v, changed.bristle) == (
        engine.t, engine.x, engine.v, engine.bristle) and engine.bristle != 0.0
    import yaml

    from friction_osc_ros.testing import run_scenario, Scenario
    path = tmp_path / 'lugre.yaml'
    path.write_text(yaml.safe_dump({
        'plant': {'preset': 'moving_base_lugre'}, 'duration': 20.0,
        'inputs': {'parameters': [{'at': 10.0, 'set': {'viscous_damping': 0.5}}]},
        'assessments': [{'kind': 'stick_fraction', 'after': 5.0, 'below': 0.9}]}))
    result = run_scenario(Scenario.load(str(path)))
    stick = result.signals['stick']
    assert stick.any() and (~stick).any() and result.assessments[0].passed


def test_the_compiled_lugre_rollout_is_the_engine():
    from friction_osc_ros.dynamics import lugre_kernel
    if not lugre_kernel.available():
        pytest.skip('numba is not installed')
    p = DISSIPATIVE.replace(stiffness=2.5, mass=1.2, base_velocity=0.3, drive_amplitude=0.2,
                            drive_frequency=1.5)
    points = np.arange(1, 6001) * 1e-3
    belt = np.where(points < 3.0, 0.3, 0.1)
    force = np.where(points < 2.0, 0.2, -0.3)
    sample = np.arange(len(points)) % 3 == 0
    status, x, v, z = lugre_kernel.rollout(p, 0.0, 0.0, 0.0, 0.0, points, belt, force, sample)
    engine = make_engine(p)
    expected = []
    for target, b, f, keep in zip(points, belt, force, sample, strict=True):
        engine.advance_to(float(target), base_velocity=float(b), external_force=float(f))
        if keep:
            expected.append((engine.x, engine.v, engine.bristle))
    expected = np.array(expected)
    assert status == 'finished' and len(x) == sample.sum()
    assert np.abs(x - expected[:, 0]).max() < 1e-7
    assert np.abs(v - expected[:, 1]).max() < 1e-6
    assert np.abs(z - expected[:, 2]).max() < 1e-10
