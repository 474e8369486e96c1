"""Controller tests as a product: scenarios, realism, assessments, verdicts (no DDS)."""
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

from conftest import browser_dom, needs_chromium, REPO
import numpy as np
import pytest
import yaml

from friction_osc_ros.dynamics import closed_form
from friction_osc_ros.realism import Actuator, ActuatorSpec, NoiseSpec, Sensor, SensorSpec
from friction_osc_ros.scenario import Segment
from friction_osc_ros.testing import (
    controllers,
    junit_xml,
    Profile,
    run_scenario,
    Scenario,
    ScenarioError,
)

SCENARIOS = os.path.join(REPO, 'config', 'scenarios')


def scenario(tmp_path, **data):
    base = {'plant': {'preset': 'moving_base_coulomb'}, 'duration': 5.0,
            'assessments': [{'kind': 'max_abs', 'signal': 'x', 'limit': 100.0}]}
    base.update(data)
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(base))
    return Scenario.load(str(path))


# ----------------------------------------------------------------------------- scenario files
@pytest.mark.parametrize('data, key', [
    ({'plnt': {}}, 'plnt'),
    ({'plant': {'preset': 'nope'}}, 'plant.preset'),
    ({'plant': {'params': {'mass': -1.0}}}, 'plant.params'),
    ({'plant': {'params': {'rate': 5.0}}}, 'plant.params.rate'),
    ({'duration': -1.0}, 'duration'),
    ({'controller': {'period': 0.0015}}, 'controller.period'),
    ({'inputs': {'base_velocity': [{'at': 1.0, 'vlue': 2.0}]}}, 'inputs.base_velocity[0].vlue'),
    ({'inputs': {'base_velocity': [{'at': 1.0}]}}, 'inputs.base_velocity[0]'),
    ({'sensors': {'position': {'noise': {'type': 'pink'}}}}, 'sensors.position.noise.type'),
    ({'sensors': {'position': {'dropout': 1.5}}}, 'sensors.position.dropout'),
    ({'actuator': {'force': {'min': 3.0, 'max': 1.0}}}, 'actuator.force.min'),
    ({'assessments': [{'kind': 'settles', 'signal': 'x'}]}, 'assessments[0].target'),
    ({'assessments': [{'kind': 'max_abs', 'signal': 'z', 'limit': 1.0}]},
     'assessments[0].signal'),
    ({'seed': -3}, 'seed'),
])
def test_a_wrong_scenario_names_the_key_and_the_file(tmp_path, data, key):
    with pytest.raises(ScenarioError) as info:
        scenario(tmp_path, **data)
    message = str(info.value)
    assert f'`{key}`' in message and 's.yaml' in message, message
    assert '\n' not in message


def test_every_shipped_scenario_loads():
    names = sorted(os.listdir(SCENARIOS))
    assert len(names) >= 4
    for name in names:
        s = Scenario.load(os.path.join(SCENARIOS, name))
        assert s.assessments and s.duration > 0


def test_profiles_apply_values_ramps_and_sines_from_their_time():
    p = Profile((Segment(0.0, value=0.5), Segment(10.0, ramp_to=0.1, over=5.0),
                 Segment(20.0, sine=(0.3, 0.1, 0.5))), initial=0.0)
    assert p.value_at(9.999) == 0.5
    assert p.value_at(10.0) == 0.5 and p.value_at(12.5) == pytest.approx(0.3)
    assert p.value_at(15.0) == pytest.approx(0.1) and p.value_at(19.9) == pytest.approx(0.1)
    assert p.value_at(20.5) == pytest.approx(0.3 + 0.1 * math.sin(2 * math.pi * 0.5 * 0.5))
    assert p.breakpoints() == [0.0, 10.0, 15.0, 20.0]


# ----------------------------------------------------------------------------- assessments
def test_open_loop_stick_fraction_and_duration_against_eq12(tmp_path):
    s = scenario(tmp_path, duration=40.0, plant={'preset': 'moving_base_coulomb',
                                                 'params': {'engine': 'event'}},
                 assessments=[{'kind': 'stick_duration', 'after': 10.0, 'tolerance': 2e-3},
                              {'kind': 'stick_fraction', 'after': 10.0, 'below': 0.05},
                              {'kind': 'no_stick_after', 't': 10.0}])
    result = run_scenario(s)
    duration, fraction, no_stick = result.assessments
    p = s.params
    exact = closed_form.steady_stick_duration(p)
    assert duration.passed and duration.expected == pytest.approx(exact)
    assert abs(duration.value - exact) <= 2e-3  # on the 1 ms grid
    assert fraction.expected == pytest.approx(exact / closed_form.steady_period(p, 0, 0))
    assert fraction.value == pytest.approx(fraction.expected, abs=2e-3)
    assert fraction.passed is False  # ~11 % sticks: above 5 %
    assert no_stick.passed is False and no_stick.value > 1.0
    assert result.exit_code == 1


def test_max_abs_rms_amplitude_and_settles_on_a_known_motion(tmp_path):
    # A fixed-base mass stuck at rest (applied force below the static limit): x = 0 exactly.
    s = scenario(tmp_path, plant={'params': {'base_velocity': 0.0}}, assessments=[
        {'kind': 'max_abs', 'signal': 'x', 'limit': 1e-12},
        {'kind': 'rms_error', 'signal': 'x', 'reference': 0.25, 'after': 1.0, 'below': 0.26},
        {'kind': 'rms_error', 'signal': 'x', 'reference': 0.25, 'after': 1.0, 'below': 0.2},
        {'kind': 'limit_cycle_amplitude', 'signal': 'x', 'after': 0.0, 'below': 1e-9},
        {'kind': 'settles', 'signal': 'x', 'target': 0.0, 'tolerance': 1e-9, 'by': 0.0,
         'hold': 4.0},
        {'kind': 'settles', 'signal': 'x', 'target': 1.0, 'tolerance': 0.1, 'by': 2.0,
         'hold': 1.0},
        {'kind': 'max_abs', 'signal': 'force_command', 'limit': 0.0}])
    r = run_scenario(s).assessments
    assert [a.passed for a in r] == [True, True, False, True, True, False, True]
    assert r[1].value == pytest.approx(0.25) and r[1].margin == pytest.approx(0.01)
    assert r[4].value == 0.0 and r[5].value == math.inf


def test_the_hunting_pid_fails_and_damping_passes():
    hunting = run_scenario(Scenario.load(os.path.join(SCENARIOS, 'pid_hunting.yaml')),
                           controller=controllers.pid(0.8, 3.0, 4.0, 6.0, 0.001))
    assert hunting.exit_code == 1
    amplitude = next(a for a in hunting.assessments if a.kind == 'limit_cycle_amplitude')
    assert amplitude.passed is False and amplitude.value > 0.01  # the hunting limit cycle
    damped = run_scenario(Scenario.load(os.path.join(SCENARIOS, 'belt_speed_steps.yaml')),
                          controller=controllers.damping(0.8))
    assert damped.passed, [(a.name, a.value) for a in damped.assessments]


def test_two_runs_are_identical_and_the_seed_matters():
    s = Scenario.load(os.path.join(SCENARIOS, 'disturbance_rejection.yaml'))
    control = lambda: controllers.pid(0.5, 20.0, 0.0, 6.0, 0.002)  # noqa: E731
    a, b = run_scenario(s, control()), run_scenario(s, control())
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name])
    c = run_scenario(s, control(), seed=2)
    assert not np.array_equal(a.signals['x_measured'], c.signals['x_measured'])


# ----------------------------------------------------------------------------- realism
def test_gaussian_noise_statistics_and_quantization():
    spec = SensorSpec(noise=NoiseSpec(type='gaussian_quantized', mean=0.01, stddev=0.002,
                                      precision=1e-4))
    sensor = Sensor(spec, seed=3, name='position')
    out = np.array([sensor.measure(k * 1e-3, 0.5) for k in range(20000)])
    n = len(out)
    assert abs(out.mean() - 0.51) < 4 * 0.002 / math.sqrt(n)
    assert out.std() == pytest.approx(0.002, rel=0.03)
    np.testing.assert_allclose(out / 1e-4, np.round(out / 1e-4), atol=1e-6)


def test_bias_is_drawn_once_and_dynamic_bias_is_gauss_markov():
    spec = SensorSpec(noise=NoiseSpec(type='gaussian', bias_mean=0.1, bias_stddev=0.0))
    assert {Sensor(spec, seed, 'p').measure(0.0, 0.0) for seed in range(5)} == {0.1}
    tau, sigma = 0.5, 0.2
    spec = SensorSpec(noise=NoiseSpec(type='gaussian', dynamic_bias_stddev=sigma,
                                      dynamic_bias_correlation_time=tau))
    sensor = Sensor(spec, seed=1, name='v')
    out = np.array([sensor.measure(k * 1e-2, 0.0) for k in range(100_000)])
    # Stationary std of Gazebo's discretisation: sigma sqrt(tau / 2); lag-1 correlation e^-dt/tau.
    assert out.std() == pytest.approx(sigma * math.sqrt(tau / 2), rel=0.1)
    lag1 = np.corrcoef(out[:-1], out[1:])[0, 1]
    assert lag1 == pytest.approx(math.exp(-1e-2 / tau), abs=0.01)


def test_delay_is_exact_in_steps_and_never_early_and_dropouts_are_counted():
    sensor = Sensor(SensorSpec(delay=0.003), seed=0, name='p')
    delivered = [sensor.measure(k * 1e-3, float(k)) for k in range(10)]
    assert delivered[:3] == [None, None, None] and delivered[3:] == [0.0, 1.0, 2.0, 3.0, 4.0,
                                                                      5.0, 6.0]
    sensor = Sensor(SensorSpec(dropout=0.2), seed=0, name='p')
    got = [sensor.measure(k * 1e-3, 1.0) for k in range(20000)]
    assert sum(g is None for g in got) / 20000 == pytest.approx(0.2, abs=0.01)


def test_actuator_saturation_rate_limit_lag_deadband_and_delay():
    sat = Actuator(ActuatorSpec(min=-1.0, max=2.0))
    assert [sat.apply(0.0, 1e-3, u) for u in (5.0, -5.0, 0.5)] == [2.0, -1.0, 0.5]
    rate = Actuator(ActuatorSpec(rate_limit=100.0))
    assert [rate.apply(k * 1e-3, 1e-3, 1.0) for k in range(3)] == pytest.approx([0.1, 0.2, 0.3])
    lag = Actuator(ActuatorSpec(time_constant=0.01))
    out = [lag.apply(k * 1e-3, 1e-3, 1.0) for k in range(10)]
    assert out[-1] == pytest.approx(1 - math.exp(-10 * 1e-3 / 0.01))
    dead = Actuator(ActuatorSpec(deadband=0.1))
    assert [dead.apply(0.0, 1e-3, u) for u in (0.05, -0.09, 0.2)] == [0.0, 0.0, 0.2]
    delayed = Actuator(ActuatorSpec(delay=0.002))
    assert [delayed.apply(k * 1e-3, 1e-3, float(k + 1)) for k in range(4)] == [0.0, 0.0, 1.0,
                                                                                2.0]


def test_measured_is_truth_delayed_exactly_in_a_run(tmp_path):
    s = scenario(tmp_path, sensors={'position': {'delay': 0.004}})
    r = run_scenario(s).signals
    np.testing.assert_array_equal(r['x_measured'][4:], r['x'][:-4])


# ----------------------------------------------------------------------------- failures, CLI
def test_a_crashing_controller_is_exit_3_with_every_assessment_an_error(tmp_path):
    def crash(t, x, v):
        if t > 1.0:
            raise RuntimeError('boom')
        return 0.0

    s = scenario(tmp_path)
    result = run_scenario(s, controller=crash)
    assert result.exit_code == 3 and 'boom' in result.message
    assert all(a.passed is None for a in result.assessments)
    assert 1.0 <= result.signals['t'][-1] < 1.01  # what ran before the crash is kept
    suite = ET.fromstring(junit_xml(result)).find('testsuite')
    assert suite.get('tests') == '1' and suite.get('errors') == '1'
    nan = run_scenario(s, controller=lambda t, x, v: math.nan)
    assert nan.exit_code == 3 and 'non-finite' in nan.message


@pytest.mark.slow
def test_cli_exit_codes_and_junit_counts(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, '-m', 'friction_osc_ros.testing.cli', *args],
                              capture_output=True, text=True, timeout=300, cwd=REPO)

    pid = 'python:friction_osc_ros.testing.controllers:pid(0.8, 3.0, 4.0, 6.0, 0.001)'
    junit = tmp_path / 'j.xml'
    failed = cli(os.path.join(SCENARIOS, 'pid_hunting.yaml'), '--controller', pid,
                 '--junit', str(junit))
    assert failed.returncode == 1, failed.stderr
    assert failed.stdout.count('FAIL ') == 2 and failed.stdout.count('PASS ') == 1
    suite = ET.parse(junit).getroot().find('testsuite')
    assert (suite.get('tests'), suite.get('failures'), suite.get('errors')) == ('3', '2', '0')
    passed = cli(os.path.join(SCENARIOS, 'belt_speed_steps.yaml'), '--controller',
                 'python:friction_osc_ros.testing.controllers:damping(0.8)')
    assert passed.returncode == 0, passed.stdout + passed.stderr
    bad = tmp_path / 'bad.yaml'
    bad.write_text('plant: {preset: moving_base_coulomb}\nduration: 1\nassesments: []\n')
    wrong = cli(str(bad))
    assert wrong.returncode == 2 and '`assesments`' in wrong.stderr and 'bad.yaml' in wrong.stderr
    assert len(wrong.stderr.strip().splitlines()) == 1
    assert cli(str(bad), '--controller', 'python:no.such:thing').returncode == 2
    # an existing log is refused before the run (it had run the whole scenario, then crashed)
    existing = tmp_path / 'run.mcap'
    existing.write_bytes(b'kept')
    again = cli(os.path.join(SCENARIOS, 'pid_hunting.yaml'), '--log', str(existing))
    assert again.returncode == 2 and 'exists' in again.stderr, again.stderr
    assert len(again.stderr.strip().splitlines()) == 1 and existing.read_bytes() == b'kept'
    with pytest.raises(FileExistsError):
        run_scenario(Scenario.load(os.path.join(SCENARIOS, 'pid_hunting.yaml')),
                     log_path=str(existing))



@needs_chromium
def test_the_report_opens_in_a_headless_browser_with_its_figures(tmp_path):
    from friction_osc_ros.testing.report import write_report
    s = Scenario.load(os.path.join(SCENARIOS, 'disturbance_rejection.yaml'))
    result = run_scenario(s, controller=controllers.pid(0.5, 20.0, 0.0, 6.0, 0.002))
    path = tmp_path / 'report.html'
    write_report(result, str(path))
    text = path.read_text()
    assert 'http' not in text.split('<body>')[1].split('<pre>')[0]  # self-contained
    dom = browser_dom(path)
    figures = text.count('<img ')
    assert figures >= 2 + len(result.assessments)  # a zoomed panel per assessment, and more
    assert f'data-figures="{figures}"' in dom.stdout, dom.stderr[-2000:]
    assert 'disturbance_rejection: PASSED' in dom.stdout
    assert dom.stdout.count('<tr class="pass">') == 3
    assert ('friction_osc_ros.testing.controllers.pid(target=0.5, kp=20.0, ki=0.0, kd=6.0, '
            'period=0.002) (in-process)') in dom.stdout  # the controller named, gains too
    assert 'x real time' in dom.stdout and 'exit code 0' in dom.stdout


def test_parameter_changes_apply_at_their_time(tmp_path):
    # The belt stops sticking when mu_static drops to mu_kinetic at t = 10 s (no stick-slip).
    s = scenario(tmp_path, duration=30.0, plant={'preset': 'moving_base_coulomb',
                                                 'params': {'engine': 'event'}},
                 inputs={'parameters': [{'at': 10.0, 'set': {'mu_static': 0.8}}]})
    r = run_scenario(s)
    t, stick = r.signals['t'], r.signals['stick']
    assert stick[t < 10.0].any()
    late = t > 20.0
    assert stick[late].all() or not stick[late].any()  # no more stick-slip cycles


def test_recorded_belt_speed_is_replayed_from_a_log(tmp_path):
    import io

    from mcap.writer import Writer
    out = io.BytesIO()
    writer = Writer(out)
    writer.start(profile='ros2', library='tests')
    schema = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data\n')
    channel = writer.register_channel('/base_velocity', 'cdr', schema)
    import struct
    for at, value in ((0.0, 0.2), (2.0, 0.6)):
        ns = round(at * 1e9)
        writer.add_message(channel, ns, b'\x00\x01\x00\x00' + struct.pack('<d', value), ns)
    writer.finish()
    (tmp_path / 'rec.mcap').write_bytes(out.getvalue())
    s = scenario(tmp_path, inputs={'from_log': {'path': 'rec.mcap',
                                                'topics': ['base_velocity']}})
    assert s.base_velocity.value_at(1.0) == 0.2 and s.base_velocity.value_at(2.0) == 0.6
    with pytest.raises(ScenarioError, match='inputs.from_log.path'):
        scenario(tmp_path, inputs={'from_log': {'path': 'missing.mcap'}})


@needs_chromium
def test_the_report_zooms_each_panel_on_its_window_and_compare_overlays_two_runs(tmp_path):
    import re

    from friction_osc_ros.testing import cli
    from friction_osc_ros.testing.report import write_report
    data = {'name': 'steps', 'plant': {'preset': 'moving_base_coulomb',
                                       'params': {'base_velocity': 0.0}}, 'duration': 4.0,
            'inputs': {'reference_position': [{'at': 0.0, 'value': 0.0},
                                              {'at': 1.0, 'value': 0.2}]},
            'assessments': [
                {'kind': 'settling_time', 'signal': 'x', 'tolerance': 0.02, 'below': 2.0},
                {'kind': 'steady_state_error', 'signal': 'x', 'after': 3.0, 'below': 0.01},
                {'kind': 'max_abs', 'signal': 'x', 'limit': 1.0}]}
    (tmp_path / 's.yaml').write_text(yaml.safe_dump(data))
    s = Scenario.load(str(tmp_path / 's.yaml'))

    state = {'i': 0.0}

    def pi(t, x, v, obs):
        state['i'] += (obs.reference_position - x) * 0.001
        return 80.0 * (obs.reference_position - x) + 150.0 * state['i'] - 20.0 * v

    good = run_scenario(s, controller=pi, log_path=str(tmp_path / 'good' / 'run.mcap'))
    bad = run_scenario(s, controller=lambda t, x, v: 0.0,
                       log_path=str(tmp_path / 'bad' / 'run.mcap'))
    assert good.exit_code == 0 and bad.exit_code == 1
    path = tmp_path / 'bad.html'
    write_report(bad, str(path))
    text = path.read_text()
    windows = re.findall(r'data-xlim="([\d.e+-]+) ([\d.e+-]+)" data-window="([\d.e+-]+) '
                         r'([\d.e+-]+)"', text)
    assert len(windows) == 3
    for lo, hi, start, end in windows:  # each panel's axes span its assessment's window
        assert float(lo) == pytest.approx(float(start)) and float(hi) == pytest.approx(float(end))
    assert ('1', '4') in [(f'{float(a):g}', f'{float(b):g}') for a, b, _, _ in windows]
    compared = tmp_path / 'compare.html'
    assert cli.main(['compare', str(tmp_path / 'good' / 'run.mcap'),
                     str(tmp_path / 'bad' / 'run.mcap'), '--report', str(compared)]) == 0
    dom = browser_dom(compared)
    assert 'data-figures="1"' in dom.stdout, dom.stderr[-2000:]
    assert dom.stdout.count('class="assessments"') == 2  # the verdict tables side by side
    assert dom.stdout.count('<tr class="fail">') == 2 and 'exit 1' in dom.stdout


@pytest.mark.parametrize('damage', ['empty', 'truncated', 'random', 'other scenario'])
def test_compare_refuses_what_is_no_run_of_the_scenario(tmp_path, capsys, damage):
    from friction_osc_ros.testing import cli
    s = scenario(tmp_path, name='belt')
    good = str(tmp_path / 'good.mcap')
    run_scenario(s, controller=controllers.damping(0.5), log_path=good)
    other = str(tmp_path / 'other.mcap')
    if damage == 'other scenario':
        (tmp_path / 'other').mkdir()
        run_scenario(scenario(tmp_path / 'other', name='belt', duration=3.0), log_path=other)
    else:
        data = open(good, 'rb').read()
        open(other, 'wb').write({'empty': b'', 'truncated': data[:len(data) // 3],
                                 'random': os.urandom(4096)}[damage])
    code = cli.main(['compare', good, other, '--scenario', s.path,
                     '--report', str(tmp_path / 'c.html')])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and 'other.mcap' in err[0], err
    assert not (tmp_path / 'c.html').exists()


def _in_process_from_log_and_alone(tmp_path, data, controller):
    """Run `data` in-process with a log; assert the log's verdict values equal the run's; the
    ground truth and the reference read from the MCAP with mcap + mcap-ros2-support alone, by
    stamp [ns]."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from friction_osc_ros.testing.ros_run import result_from_log
    (tmp_path / 's.yaml').write_text(yaml.safe_dump(data))
    s = Scenario.load(str(tmp_path / 's.yaml'))
    log = str(tmp_path / 'run.mcap')
    here = run_scenario(s, controller=controller, log_path=log)
    logged = result_from_log(log, s, s.seed)
    assert [a.value for a in here.assessments] == [a.value for a in logged.assessments]
    truth, reference = {}, {}
    with open(log, 'rb') as f:
        for _, channel, _, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if channel.topic in ('/ground_truth/joint_states', '/reference'):
                stamp = decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
                (truth if channel.topic != '/reference' else reference)[stamp] = \
                    decoded.position[0]
    return here, truth, reference


def test_one_value_per_metric_in_process_from_the_log_and_recomputed_alone(tmp_path):
    """The window rule t >= after on every path; an independent reading of the MCAP agrees."""
    data = {'name': 'windows', 'plant': {'preset': 'moving_base_coulomb',
                                         'params': {'base_velocity': 0.0}}, 'duration': 3.0,
            'inputs': {'reference_position': [{'at': 0.0, 'value': 0.0},
                                              {'at': 0.5, 'value': 0.3}]},
            'assessments': [
                {'kind': 'steady_state_error', 'signal': 'x', 'after': 2.0, 'below': 1.0},
                {'kind': 'tracking_error', 'signal': 'x', 'after': 2.0, 'below': 1.0},
                {'kind': 'tracking_error', 'signal': 'x', 'after': 2.0, 'below': 1.0,
                 'measure': 'max', 'name': 'max error'},
                {'kind': 'iae', 'signal': 'x', 'after': 1.0, 'below': 10.0},
                {'kind': 'control_effort', 'after': 1.0, 'below': 1e6},
                {'kind': 'stick_time', 'after': 1.0, 'below': 10.0},
                {'kind': 'settling_time', 'signal': 'x', 'tolerance': 0.01, 'below': 2.0}]}
    here, truth, reference = _in_process_from_log_and_alone(
        tmp_path, data, lambda t, x, v, obs: 6.0 * (obs.reference_position - x) - 2.0 * v)
    errors = [abs(reference[k] - x) for k, x in truth.items() if k * 1e-9 >= 2.0 - 1e-9]
    assert here.assessments[0].value == pytest.approx(float(np.mean(errors)), rel=1e-12)
    assert here.assessments[2].value == pytest.approx(max(errors), rel=1e-12)
    assert len(errors) == 1001  # 2.000 ... 3.000 s: the sample at t = after is in


def test_compare_names_both_controllers_times_them_and_shows_the_differences(tmp_path, capsys):
    from friction_osc_ros.testing import cli
    s = scenario(tmp_path, name='belt')
    runs = [str(tmp_path / f'{n}.mcap') for n in ('a', 'b')]
    run_scenario(s, controller=controllers.damping(0.5), log_path=runs[0])
    run_scenario(s, controller=controllers.damping(2.0), log_path=runs[1])
    report = tmp_path / 'c.html'
    assert cli.main(['compare', *runs, '--scenario', s.path, '--report', str(report)]) == 0
    text = report.read_text()
    assert 'friction_osc_ros.testing.controllers.damping(gain=0.5)' in text
    assert 'friction_osc_ros.testing.controllers.damping(gain=2.0)' in text
    assert 'nan s of wall time' not in text and 's of wall time' in text
    assert 'id="differences"' in text and 'difference' in text
    capsys.readouterr()


def test_the_overshoot_panel_draws_the_limit_and_the_peak_and_band_panels_zoom_on_the_band():
    """The limit at `below` % of the step past its final value, the peak at the run's own
    maximum; a settling band far narrower than the signal's swing is zoomed on."""
    from friction_osc_ros.testing.report import assessment_panel
    data = {'name': 'steps', 'plant': {'preset': 'moving_base_coulomb',
                                       'params': {'base_velocity': 0.0}}, 'duration': 4.0,
            'inputs': {'reference_position': [{'at': 0.0, 'value': 0.0},
                                              {'at': 1.0, 'value': 0.2}]},
            'assessments': [{'kind': 'overshoot', 'signal': 'x', 'below': 10.0},
                            {'kind': 'settling_time', 'signal': 'x', 'tolerance': 0.002,
                             'below': 2.0}]}
    s = Scenario.from_dict(data)
    result = run_scenario(s, controller=lambda t, x, v, obs: 60.0 * (
        obs.reference_position - x) - 2.0 * v)  # an underdamped P-D: it overshoots
    sig = result.signals
    inside = (sig['t'] >= 1.0) & (sig['t'] <= 4.0)
    k = int(np.argmax(np.where(inside, sig['x'], -np.inf)))
    overshoot = assessment_panel(result, result.assessments[0])
    ax = overshoot.figure.axes[0]
    limits = [line for line in ax.get_lines() if line.get_label().startswith('limit')]
    peaks = [line for line in ax.get_lines() if line.get_label().startswith('peak')]
    assert len(limits) == 1 and limits[0].get_ydata()[0] == pytest.approx(0.2 * 1.1)
    assert len(peaks) == 1 and peaks[0].get_xdata()[0] == sig['t'][k] \
        and peaks[0].get_ydata()[0] == sig['x'][k]
    assert sig['x'][k] > 0.2 and result.assessments[0].value > 0
    settling = assessment_panel(result, result.assessments[1]).figure.axes[0]
    assert settling.get_ylim() == pytest.approx((0.2 - 0.01, 0.2 + 0.01))


def test_the_move_metrics_are_one_value_in_process_from_the_log_and_recomputed_alone(tmp_path):
    """following_error and move_settling_time: in-process, from the run's MCAP
    (result_from_log) and recomputed from the MCAP with mcap + mcap-ros2-support alone."""
    data = {'name': 'moves', 'plant': {'preset': 'moving_base_coulomb',
                                       'params': {'base_velocity': 0.0}}, 'duration': 4.0,
            'inputs': {'reference_position': [{'at': 0.0, 'value': 0.0},
                                              {'at': 0.5, 'ramp_to': 0.3, 'over': 1.0}]},
            'assessments': [
                {'kind': 'following_error', 'signal': 'x', 'below': 1.0},
                {'kind': 'move_settling_time', 'signal': 'x', 'tolerance': 0.015,
                 'below': 3.0}]}
    # a P-D: it sticks 11.5 mm short (the Coulomb dead band), inside the 15 mm band
    here, truth, reference = _in_process_from_log_and_alone(
        tmp_path, data, lambda t, x, v, obs: 40.0 * (obs.reference_position - x) - 6.0 * v)
    times = sorted(truth)
    during = [abs(reference[k] - truth[k]) for k in times if 0.5e9 <= k <= 1.5e9]
    assert here.assessments[0].value == max(during)
    outside = [k for k in times if k >= 1.5e9 and abs(truth[k] - 0.3) > 0.015]
    settled = next(k for k in times if k > (outside[-1] if outside else 1.5e9 - 1))
    assert here.assessments[1].value == pytest.approx((settled - 1.5e9) * 1e-9, abs=1e-12)
    assert 0 < here.assessments[1].value < 2.5
