"""Identification: logs of the plant with known parameters, sensor noise and an input delay are
identified back; foreign bags; clear errors; identifiability warnings; the fitted plant runs."""
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from friction_osc_ros.dynamics import OscillatorParams
from friction_osc_ros.identification import IdentificationError, identify, read_recording
from friction_osc_ros.testing.rigs import excitation, simulate_rig, write_bag

RIG = OscillatorParams(mass=1.2, stiffness=2.5, normal_force=1.0, mu_static=0.9, mu_kinetic=0.6,
                       base_velocity=0.5)

pytestmark = pytest.mark.slow

DELAY = 0.012
#: The default sensor noise of these tests: 1 mm on the position, 1 cm/s on the velocity.
NOISE = (1e-3, 1e-2)


def rig_bag(path, params=RIG, duration=30.0, delay=DELAY, noise=NOISE, seed=1, **bag):
    forces, belts = excitation(duration, seed, **bag.pop('excite', {}))
    t, x, v = simulate_rig(params, duration, delay, forces, belts)
    write_bag(str(path), t, x, v, forces, belts, noise=noise, seed=seed, **bag)
    return str(path)


def relative(fit, params, name):
    return abs(getattr(fit.params, name) / getattr(params, name) - 1)


def test_coulomb_is_identified_back_within_two_percent(tmp_path):
    fit = identify(rig_bag(tmp_path / 'rig.mcap'), law='coulomb')
    for name in ('mu_static', 'mu_kinetic', 'mass', 'stiffness'):
        assert relative(fit, RIG, name) < 0.02, (name, getattr(fit.params, name))
    assert fit.delay == pytest.approx(DELAY, abs=1e-3)
    assert set(fit.free) == {'mass', 'stiffness', 'mu_kinetic', 'mu_static', 'delay'}
    for name in fit.free:  # the standard errors cover the error (4 sigma)
        value = fit.delay if name == 'delay' else getattr(fit.params, name)
        truth = DELAY if name == 'delay' else getattr(RIG, name)
        assert 0 < fit.standard_errors[name] and abs(value - truth) < 4 * fit.standard_errors[
            name] + 1e-3 * abs(truth), name
    assert fit.correlation.shape == (5, 5) and np.allclose(np.diag(fit.correlation), 1.0)
    assert fit.nrmse_fit < 0.02 and fit.nrmse_validation < 0.05
    assert not [w for w in fit.warnings if 'cannot' in w]


@pytest.mark.parametrize('law, extra, tolerance', [
    ('exponential', {'decay': 2.0}, 0.03),
    ('stribeck', {'stribeck_velocity': 0.2, 'viscous_damping': 0.3}, 0.05),
])
def test_the_other_laws_are_identified_back(tmp_path, law, extra, tolerance):
    truth = RIG.replace(friction_law=law, **extra)
    bag = rig_bag(tmp_path / f'{law}.mcap', truth, duration=20.0, excite={'force': 0.3})
    fit = identify(bag, law=law)
    for name in ('mu_static', 'mu_kinetic', 'mass', 'stiffness', *extra):
        assert relative(fit, truth, name) < tolerance, (name, getattr(fit.params, name))
    assert fit.delay == pytest.approx(DELAY, abs=2e-3)


def test_lugre_is_identified_back_with_the_bristles_held(tmp_path):
    truth = RIG.replace(friction_law='lugre', stribeck_velocity=0.2, viscous_damping=0.3,
                        bristle_stiffness=1e4, bristle_damping=0.5)
    path = rig_bag(tmp_path / 'lugre.mcap', truth, duration=20.0, excite={'force': 0.3})
    fit = identify(path, law='lugre', fix={'bristle_stiffness': 1e4, 'bristle_damping': 0.5})
    for name in ('mu_static', 'mu_kinetic', 'mass', 'stiffness', 'stribeck_velocity',
                 'viscous_damping'):
        assert relative(fit, truth, name) < 0.03, (name, getattr(fit.params, name))
    assert fit.delay == pytest.approx(DELAY, abs=2e-3)
    # Left free, the bristles are held: 1 mm of noise hides the 90 um of presliding.
    held = identify(path, law='lugre', max_iterations=1, initial=truth)
    assert any('presliding' in w and 'bristle_stiffness' in w for w in held.warnings)
    assert 'bristle_stiffness' not in held.free and 'stribeck_velocity' in held.free


def test_a_foreign_bag_with_three_joints_through_the_cli(tmp_path):
    path = rig_bag(tmp_path / 'foreign.mcap', duration=20.0, joint='slider',
                   joints=['wheel', 'slider', 'arm'], state_topic='/rig/joint_states',
                   command_topic='/rig/motor_cmd:wrench', base_topic='/conveyor/speed')
    out, report = tmp_path / 'fitted.yaml', tmp_path / 'fit.html'
    result = subprocess.run(
        [sys.executable, '-m', 'friction_osc_ros.identification.cli', path, '--law', 'coulomb',
         '--joint', 'slider', '--state-topic', '/rig/joint_states',
         '--command-topic', '/rig/motor_cmd:wrench.force.x',
         '--base-velocity-topic', '/conveyor/speed', '--fix', 'normal_force=1.0',
         '-o', str(out), '--report', str(report)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    values = yaml.safe_load(out.read_text())['/**']['ros__parameters']
    assert values['friction_law'] == 'coulomb'
    assert values['mu_static'] == pytest.approx(RIG.mu_static, rel=0.02)
    assert values['mu_kinetic'] == pytest.approx(RIG.mu_kinetic, rel=0.02)
    page = report.read_text()
    assert '<table>' in page and 'slider' in page and 'data:image/png;base64,' in page
    assert 'mu_static' in result.stdout


def test_clear_errors_for_missing_topics_joints_and_fields(tmp_path):
    path = rig_bag(tmp_path / 'three.mcap', duration=2.0, joint='slider',
                   joints=['wheel', 'slider', 'arm'])
    cases = [
        ({'state_topic': '/nope'}, 'no topic /nope'),
        ({}, 'holds 3 joints (wheel, slider, arm)'),
        ({'joint': 'elbow'}, "no joint 'elbow'"),
        ({'joint': 'slider', 'command_topic': '/force_command:data.x'}, 'no field'),
        ({'joint': 'slider', 'start': 1.999}, 'too few'),
    ]
    for kwargs, message in cases:
        with pytest.raises(IdentificationError, match=message.replace('(', r'\(')
                           .replace(')', r'\)')):
            read_recording(path, **kwargs)
    result = subprocess.run([sys.executable, '-m', 'friction_osc_ros.identification.cli',
                             str(tmp_path / 'missing.mcap'), '-o', str(tmp_path / 'f.yaml')],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    bad = subprocess.run([sys.executable, '-m', 'friction_osc_ros.identification.cli', path,
                          '--fix', 'mass=heavy'], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and 'mass' in bad.stderr
    with pytest.raises(IdentificationError, match='unknown parameter'):
        identify(path, joint='slider', fix={'weight': 1.0})


def test_no_stick_phase_or_too_short_a_log_gives_the_warning(tmp_path):
    # A fast belt and a little static excess: the mass never sticks.
    sliding = RIG.replace(mu_static=0.61, base_velocity=3.0)
    fit = identify(rig_bag(tmp_path / 'slip.mcap', sliding, duration=15.0,
                           excite={'belt': (3.0, 2.5, 3.5)}), law='coulomb')
    text = ' '.join(fit.warnings)
    assert 'no stick phase' in text and 'mu_static' in text
    assert not fit.standard_errors['mu_static'] < 0.01  # no confident answer
    short = identify(rig_bag(tmp_path / 'short.mcap', duration=1.5), law='coulomb')
    assert any('shorter than a natural period' in w for w in short.warnings)


@pytest.mark.ros
def test_the_fitted_parameters_file_runs_the_plant(launch, probe, tmp_path):
    from rosprobe import Plant
    fit = identify(rig_bag(tmp_path / 'rig.mcap', duration=20.0), law='coulomb')
    params = tmp_path / 'fitted.yaml'
    params.write_text(fit.parameters_yaml())
    launch(args=('--ros-args', '--params-file', str(params)), time_mode='lockstep')
    plant = Plant(probe)
    plant.wait_ready()
    for name in ('mass', 'stiffness', 'mu_static', 'mu_kinetic'):
        assert plant.get_parameter(name) == pytest.approx(getattr(fit.params, name), rel=1e-12)
    assert plant.get_parameter('friction_law') == 'coulomb'
    assert math.isfinite(fit.delay)
    # The same file carries the fit's covariance for a campaign's `from_fit`.
    from friction_osc_ros.identification.uncertainty import read_uncertainty
    uncertainty = read_uncertainty(str(params))
    pinned = [n for n in fit.free if math.isfinite(fit.standard_errors[n])]
    assert uncertainty.names == tuple(pinned) and 'mu_static' in pinned
    for i, name in enumerate(pinned):
        assert math.sqrt(uncertainty.covariance[i, i]) == pytest.approx(
            fit.standard_errors[name], rel=1e-9)


@pytest.mark.ros
def test_replay_feeds_the_recorded_inputs_to_the_lockstep_plant(launch, probe, tmp_path):
    from friction_osc_ros.logs import read_series
    bag = rig_bag(tmp_path / 'rig.mcap', duration=3.0)
    params = tmp_path / 'fitted.yaml'
    params.write_text(identify(bag, law='coulomb', max_iterations=3).parameters_yaml())
    log = tmp_path / 'plant.mcap'
    plant = launch(args=('--ros-args', '--params-file', str(params)), time_mode='lockstep',
                   wait_for_command=True, record=True, record_path=str(log),
                   command_timeout=0.0)
    replay = launch('friction_osc_ros.ros.replay_node', bag=bag,
                    answer_states='/joint_states')
    assert replay.proc.wait(120) == 0, replay.output()
    assert plant.stop() == 0, plant.output()
    sent_t, sent = read_series(str(log), '/force_command')
    times, values = read_series(bag, '/force_command')
    # The plant's log times are its stamps (lockstep: from 0), not from its first command:
    # states published before the replay had matched are not answered (the plant's wait
    # times out) and have no command.
    held = values[np.searchsorted(times - times[0], sent_t, side='right') - 1]
    assert len(sent) > 2500  # one command per 1 ms state over the 3 s bag
    np.testing.assert_array_equal(sent, held)


@pytest.mark.parametrize(('mangle', 'message'), [
    (lambda t, x, v: (t, np.full_like(x, 1e300), v), 'beyond'),
    (lambda t, x, v: (np.repeat(t[::2], 2)[:len(t)], x, v), 'repeat a stamp'),
    (lambda t, x, v: (t, np.zeros_like(x), np.zeros_like(v)), 'does not move'),
])
def test_records_that_cannot_be_identified_from_give_one_line_and_exit_2(tmp_path, capsys,
                                                                        mangle, message):
    from friction_osc_ros.identification import cli
    forces, belts = excitation(5.0, 1)
    t, x, v = simulate_rig(RIG, 5.0, 0.0, forces, belts)
    path = str(tmp_path / 'bad.mcap')
    write_bag(path, *mangle(t, x, v), forces, belts)
    code = cli.main([path, '-o', str(tmp_path / 'fitted.yaml')])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and err.count('\n') == 0, err


def test_the_fit_says_when_its_figures_say_it_does_not_know():
    from types import SimpleNamespace

    from friction_osc_ros.identification.fit import _quality_warnings
    stick = np.array([True, False] * 3 + [False] * 10)  # three breakaways
    feats = SimpleNamespace(stick=stick)
    notes = _quality_warnings(0.01, 0.5, feats, ('mu_static', 'mass'))
    assert any('validation error' in n and '50x' in n for n in notes)
    assert any('mu_static rests on 3 breakaway' in n for n in notes)
    assert not _quality_warnings(0.01, 0.02, SimpleNamespace(stick=np.array([False] * 9)),
                                 ('mu_static',))
    # A fit at the noise floor: its validation segments start from smoothed states (no alarm).
    assert not _quality_warnings(0.0006, 0.0032, SimpleNamespace(stick=np.array([False] * 9)),
                                 ('mu_static',))
    assert _quality_warnings(math.nan, math.nan, feats, ('mass',))


def test_our_own_scenario_logs_give_their_belt_speed(tmp_path):
    """A log without /base_velocity commands but with base_velocity/state (the belt speed in
    effect, every step): the default input takes it."""
    import os

    from conftest import REPO

    from friction_osc_ros.scenario import Scenario
    from friction_osc_ros.testing import controllers, run_scenario
    scenario = Scenario.load(os.path.join(REPO, 'config', 'scenarios', 'belt_speed_steps.yaml'))
    path = str(tmp_path / 'run.mcap')
    run_scenario(scenario, controller=controllers.damping(0.8), log_path=path)
    rec = read_recording(path)
    assert rec.topics['base_velocity'] == '/base_velocity/state'
    assert rec.base_velocity is not None and len(set(rec.base_velocity.value)) > 1


def test_a_parameter_the_data_do_not_pin_is_a_warning_or_exit_1():
    from types import SimpleNamespace

    from friction_osc_ros.identification.fit import _pinning_notes, unidentified
    free = ('mu_static', 'mass', 'delay')
    notes = _pinning_notes(free, {'mu_static': 1.0, 'mass': 2.0, 'delay': 0.0},
                           {'mu_static': 0.5, 'mass': 0.01, 'delay': 1e-4})
    assert len(notes) == 1 and 'mu_static = 1 +- 0.5 is poorly pinned' in notes[0]
    fit = SimpleNamespace(free=free, params=SimpleNamespace(mu_static=10.0, mass=2.0),
                          delay=0.0, standard_errors={'mu_static': 18.3, 'mass': 0.01,
                                                      'delay': 1e-4})
    assert unidentified(fit) == ['mu_static = 10 +- 18.3']  # a delay of 0 is no failure
    fit.standard_errors['mass'] = math.nan
    assert len(unidentified(fit)) == 2


# --- honest uncertainty ----------------------------------------------------------------------
#: The rig of the trust issue: 60 s, noise 0.1 mm / 1 mm/s, a 5 ms input delay.
HONEST_RIG = OscillatorParams(mass=1.0, stiffness=2.0, normal_force=1.0, mu_static=1.15,
                              mu_kinetic=0.8, base_velocity=0.4)


@pytest.mark.timeout(1200)  # 20 fits: 79 s on an idle 2-core machine, twice that under load
def test_the_95_percent_intervals_cover_the_truth_over_20_rigs():
    """Each rig has its own excitation and independent noise; an honest 95 % interval covers
    the truth 17-20 times of 20 (probability 0.98). Before: standard errors 27-93x too small
    (a solver that stopped on a kink, a textbook covariance), 0-3 of 20."""
    from friction_osc_ros.testing.fit_coverage import coverage
    counts, fits = coverage(HONEST_RIG, range(1, 21), 60.0, 0.005, (1e-4, 1e-3))
    table = '\n'.join(f'{f.seed}: ' + ', '.join(f'{n} {z:+.2f}' for n, z in f.z.items())
                      for f in fits)
    assert all(17 <= c <= 20 for c in counts.values()), f'{counts}\n{table}'
    assert all(abs(f.delay - 0.005) < 2e-4 for f in fits), table
    # No false alarm on a right model: white residuals, and held-out data predicted.
    assert not [w for f in fits for w in f.warnings if 'white' in w or 'validation' in w]


def test_a_model_error_widens_the_errors_and_warns_that_the_residuals_are_not_white(tmp_path):
    """A Stribeck rig fitted with Coulomb's law: correlated residuals, a warning naming them,
    and standard errors wider than the white-noise formula's (the sandwich)."""
    from friction_osc_ros.identification import covariance
    truth = HONEST_RIG.replace(friction_law='stribeck', stribeck_velocity=0.05,
                               viscous_damping=0.1)
    bag = rig_bag(tmp_path / 'stribeck.mcap', truth, duration=30.0, delay=0.005,
                  noise=(1e-4, 1e-3), excite={'force': 0.3})
    fit = identify(bag, law='coulomb')
    notes = [w for w in fit.warnings if 'far from white' in w]
    assert len(notes) == 1 and 'x the white-noise figure' in notes[0], fit.warnings
    widening = float(notes[0].split('up to ')[1].split('x')[0])
    assert widening > 3
    rho = float(notes[0].split('position error ')[1].split(')')[0])
    assert rho > covariance.NOT_WHITE


def test_the_sandwich_is_the_textbook_covariance_for_white_residuals_and_wider_for_runs():
    """Newey-West of independent scores is J^T J s^2 (to sampling error); AR(1) scores of
    rho = 0.9 widen the variance by about (1 + rho) / (1 - rho) = 19."""
    from friction_osc_ros.identification.covariance import andrews_bandwidth, newey_west
    rng = np.random.default_rng(4)
    white = rng.normal(size=(20000, 1))
    assert newey_west(white, andrews_bandwidth(white))[0, 0] / 20000 == pytest.approx(1, abs=0.05)
    ar = np.zeros((20000, 1))
    for t in range(1, 20000):
        ar[t] = 0.9 * ar[t - 1] + white[t]
    lags = andrews_bandwidth(ar)
    ratio = newey_west(ar, lags)[0, 0] / float(ar[:, 0] @ ar[:, 0])
    assert lags > 10 and 12 < ratio < 22, (lags, ratio)
