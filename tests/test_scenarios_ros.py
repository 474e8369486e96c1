"""Scenarios against ROS 2 controllers over real DDS: the runner, its exit codes, the fixture."""
import os
import sys
import xml.etree.ElementTree as ET

from conftest import REPO
import numpy as np
import pytest
import yaml

from friction_osc_ros.testing import controllers, junit_xml, run_scenario, Scenario
from friction_osc_ros.testing.ros_run import run_ros_scenario

SHORT = {'name': 'short_belt', 'plant': {'preset': 'moving_base_coulomb'}, 'duration': 2.0,
         'inputs': {'base_velocity': [{'at': 0.0, 'value': 0.5}, {'at': 1.0, 'value': 0.4}]},
         'sensors': {'position': {'noise': {'type': 'gaussian', 'stddev': 1e-4}, 'delay': 0.002}},
         'actuator': {'force': {'min': -0.2, 'max': 0.2, 'rate_limit': 50.0}}, 'seed': 4,
         'assessments': [{'kind': 'max_abs', 'signal': 'force_applied', 'limit': 0.2},
                         {'kind': 'max_abs', 'signal': 'x', 'limit': 5.0}]}

pytestmark = pytest.mark.ros
SILENT = ('import rclpy, time; from std_msgs.msg import Float64; '
          'from sensor_msgs.msg import JointState; rclpy.init(); '
          "n = rclpy.create_node('silent'); n.create_publisher(Float64, 'force_command', 10); "
          "n.create_subscription(JointState, 'joint_states', lambda m: None, 10); "
          'rclpy.spin(n)')


@pytest.fixture
def short(tmp_path):
    path = tmp_path / 'short.yaml'
    path.write_text(yaml.safe_dump(SHORT))
    return Scenario.load(str(path))


def _log_layout(path: str) -> tuple[dict, dict, dict]:
    """(schema and message count by channel, metadata, the parameters) of a log."""
    import json

    from mcap.reader import make_reader

    from friction_osc_ros.logs import read_metadata
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    counts = summary.statistics.channel_message_counts
    channels = {c.topic: (summary.schemas[c.schema_id].name, counts.get(cid, 0))
                for cid, c in summary.channels.items()}
    metadata = read_metadata(path)
    parameters = json.loads(metadata.pop('parameters'))
    parameters.pop('record_path')
    return channels, metadata, parameters


def test_a_ros_controller_gives_the_same_run_and_log_as_the_same_law_in_process(short,
                                                                               tmp_path):
    ros_log, local_log = str(tmp_path / 'ros' / 'run.mcap'), str(tmp_path / 'local.mcap')
    ros = run_ros_scenario(short, 'demo_controller --ros-args -p damping:=0.8',
                           log_path=ros_log, verbose=False)
    assert ros.exit_code == 0, ros.message
    local = run_scenario(short, controller=controllers.damping(0.8), log_path=local_log)
    assert len(ros.signals['t']) == len(local.signals['t']) == short.steps + 1
    assert set(ros.signals) == set(local.signals)
    for name in ('x', 'v', 'friction', 'stick', 'force_applied', 'x_measured',
                 'base_velocity'):
        np.testing.assert_array_equal(ros.signals[name], local.signals[name], err_msg=name)
    assert [a.value for a in ros.assessments] == [a.value for a in local.assessments]
    # One topic table: the same channels (with the same message counts), joint name, units
    # and metadata, but for the node that wrote each (/diagnostics is the node's health).
    ros_channels, ros_meta, ros_params = _log_layout(ros_log)
    local_channels, local_meta, local_params = _log_layout(local_log)
    assert ros_channels.pop('/diagnostics')[1] >= 1
    assert ros_channels == local_channels
    assert {'/joint_states', '/ground_truth/joint_states', '/force_command', '/actuator/command',
            '/actuator/force', '/base_velocity/state', '/clock', '/events'} <= set(ros_channels)
    assert ros_meta.pop('node') == '/friction_oscillator'
    assert local_meta.pop('node') == '(in-process)'
    # and for what controlled it (compare names both)
    assert ros_meta.pop('controller') == ros_params.pop('controller_name') == \
        'demo_controller --ros-args -p damping:=0.8 (ROS 2)'
    assert local_meta.pop('controller') == local_params.pop('controller_name') == \
        local.controller
    assert ros_meta == local_meta and ros_meta['joint_name'] == 'mass'
    assert ros_params == local_params
    from friction_osc_ros.logs import load_log
    for path in (ros_log, local_log):
        log = load_log(path, ground_truth=True)
        np.testing.assert_array_equal(log.belt_speed(), local.signals['base_velocity'])


def test_a_crashing_or_silent_controller_ends_as_3_with_true_junit_counts(short, tmp_path):
    crashed = run_ros_scenario(short, f'{sys.executable} -c "import sys; sys.exit(7)"',
                               log_path=str(tmp_path / 'a' / 'run.mcap'), verbose=False)
    assert crashed.exit_code == 3 and 'exited with code 7' in crashed.message
    silent = run_ros_scenario(short, f'{sys.executable} -c "{SILENT}"',
                              log_path=str(tmp_path / 'b' / 'run.mcap'), verbose=False)
    assert silent.exit_code == 3 and 'did not answer' in silent.message, silent.message
    suite = ET.fromstring(junit_xml(silent)).find('testsuite')
    assert (suite.get('tests'), suite.get('errors'), suite.get('failures')) == ('2', '2', '0')
    assert os.path.exists(tmp_path / 'b' / 'run.mcap')  # the partial log is kept


def test_the_wall_clock_guard_ends_a_stuck_run(short, tmp_path):
    result = run_ros_scenario(short, f'{sys.executable} -c "import time; time.sleep(60)"',
                              log_path=str(tmp_path / 'run.mcap'), guard=3.0, verbose=False)
    assert result.exit_code == 3 and 'guard' in result.message


def test_the_friction_plant_fixture_in_a_users_test(pytester):
    pytester.makepyfile(test_user="""
from friction_osc_ros.testing import controllers

def test_damping_passes(friction_plant):
    result = friction_plant.run(%r, controller=controllers.damping(0.8))
    assert result.passed, friction_plant.summary(result)
""" % os.path.join(REPO, 'config', 'scenarios', 'belt_speed_steps.yaml'))
    outcome = pytester.runpytest_subprocess('-q', '-p', 'no:cacheprovider')
    outcome.assert_outcomes(passed=1)


def test_plain_sim_node_with_a_realism_file(launch, probe, tmp_path):
    from rosprobe import Plant
    from std_msgs.msg import Float64

    from friction_osc_ros.logs import load_log, read_series
    realism = tmp_path / 'rig.yaml'
    realism.write_text(yaml.safe_dump({'sensors': {'position': {'delay': 0.003}},
                                       'actuator': {'force': {'max': 0.3}}, 'seed': 2}))
    path = tmp_path / 'run.mcap'
    node = launch(time_mode='lockstep', realism=str(realism), record=True,
                  record_path=str(path), command_timeout=0.0)
    plant = Plant(probe)
    plant.wait_ready()
    plant.force.publish(Float64(data=1.0))
    plant.spin_for(1.0)
    assert node.stop() == 0, node.output()
    measured, truth = load_log(str(path)), load_log(str(path), ground_truth=True)
    index = {round(t * 1e9): i for i, t in enumerate(truth.t)}
    delayed = [(x, truth.x[index[round((t - 0.003) * 1e9)]]) for t, x in zip(
        measured.t, measured.x, strict=True) if round((t - 0.003) * 1e9) in index]
    assert len(delayed) > 500
    assert all(a == b for a, b in delayed)  # exactly the true position 3 steps earlier
    _, applied = read_series(str(path), '/actuator/force')
    _, command = read_series(str(path), '/actuator/command')
    assert command.max() == 1.0 and applied.max() == 0.3  # saturated


def test_run_scenario_takes_a_command_list_and_the_log_keeps_the_seed(short, tmp_path):
    from friction_osc_ros.logs import read_metadata
    path = tmp_path / 'run.mcap'
    result = run_scenario(short, controller=['demo_controller', '--ros-args', '-p',
                                             'damping:=0.8'], seed=9, log_path=str(path))
    assert result.exit_code == 0 and result.seed == 9, result.message
    assert read_metadata(str(path))['seed'] == '9'


def _answering(values: str) -> str:
    """A controller that answers each state with the Python expression `values` (a list)."""
    return ('import math, rclpy; from std_msgs.msg import Float64; '
            'from sensor_msgs.msg import JointState; rclpy.init(); '
            "n = rclpy.create_node('hostile'); p = n.create_publisher(Float64, 'force_command', "
            '10); '
            "n.create_subscription(JointState, 'joint_states', lambda m: [p.publish(Float64("
            f'data=v)) for v in {values}], 10); '
            'rclpy.spin(n)')


@pytest.mark.parametrize(('values', 'expected'), [
    ('[math.nan]', 'rejected (non-finite)'), ('[1e9]', 'rejected (out of range)'),
    ('[0.0, 0.0]', 'more than once')])
def test_a_controller_that_answers_nan_too_much_or_twice_never_passes(short, tmp_path, values,
                                                                     expected):
    """The plant would hold the last force and the verdicts would judge an open loop."""
    result = run_ros_scenario(short, f'{sys.executable} -c "{_answering(values)}"',
                              log_path=str(tmp_path / 'run.mcap'), verbose=False)
    assert result.exit_code == 3 and expected in result.message, result.message
    assert all(a.passed is None for a in result.assessments)


def test_the_reference_reaches_a_ros_controller_and_both_logs(tmp_path):
    """`reference` (JointState: position, velocity) every step before the state, recorded by
    sim_node and by the in-process log alike."""
    from friction_osc_ros.logs import read_series
    data = dict(SHORT, inputs=dict(SHORT['inputs'], reference_position=[
        {'at': 0.0, 'value': 0.0}, {'at': 1.0, 'value': 0.25}]))
    path = tmp_path / 'ref.yaml'
    path.write_text(yaml.safe_dump(data))
    scenario = Scenario.load(str(path))
    ros_log, local_log = str(tmp_path / 'ros' / 'run.mcap'), str(tmp_path / 'local.mcap')
    ros = run_ros_scenario(scenario, 'demo_controller --ros-args -p damping:=0.8',
                           log_path=ros_log, verbose=False)
    local = run_scenario(scenario, controller=controllers.damping(0.8), log_path=local_log)
    assert ros.exit_code == local.exit_code == 0, ros.message
    ros_channels, _, _ = _log_layout(ros_log)
    local_channels, _, _ = _log_layout(local_log)
    ros_channels.pop('/diagnostics')
    assert ros_channels == local_channels and '/reference' in ros_channels
    for path_ in (ros_log, local_log):
        _, values = read_series(path_, '/reference')
        np.testing.assert_array_equal(values, local.signals['reference'])
    np.testing.assert_array_equal(ros.signals['error'], local.signals['error'])


def test_a_crash_says_when_how_and_where_its_output_is(short, tmp_path):
    crashing = ('import rclpy; from sensor_msgs.msg import JointState; '
                'from std_msgs.msg import Float64; rclpy.init(); '
                "n = rclpy.create_node('crashing'); p = n.create_publisher(Float64, "
                "'force_command', 10); k = [0]\n"
                'def answer(m):\n'
                '    k[0] += 1\n'
                '    if k[0] > 300: raise RuntimeError(\\"boom at the 300th state\\")\n'
                '    p.publish(Float64(data=0.0))\n'
                "n.create_subscription(JointState, 'joint_states', answer, 10); rclpy.spin(n)")
    script = tmp_path / 'crashing.py'
    script.write_text(crashing.replace('\\"', '"'))
    result = run_ros_scenario(short, f'{sys.executable} {script}',
                              log_path=str(tmp_path / 'run' / 'run.mcap'), verbose=False)
    assert result.exit_code == 3, result.message
    assert 'exited with code 1 at t = 0.3' in result.message, result.message
    assert 'RuntimeError: boom at the 300th state' in result.message
    assert str(tmp_path / 'run' / 'run.controller.log') in result.message
    assert 'exit 3' in repr(result) and 'signals' not in repr(result)  # the summary, no arrays
    # the traceback once, in the run's message: each assessment says the first line only
    assert all('\n' not in a.message for a in result.assessments)
    assert repr(result).count('RuntimeError: boom at the 300th state') == 1
    from friction_osc_ros.testing import junit_xml
    assert 'time="' in junit_xml(result).split('<testsuite ')[1].split('>')[0]


def test_the_scenario_sets_how_long_the_plant_waits_for_an_answer(short, tmp_path):
    import time
    data = dict(SHORT, controller={'period': 0.001, 'command_wait_timeout': 0.5})
    path = tmp_path / 'wait.yaml'
    path.write_text(yaml.safe_dump(data))
    started = time.monotonic()
    silent = run_ros_scenario(Scenario.load(str(path)), f'{sys.executable} -c "{SILENT}"',
                              log_path=str(tmp_path / 'run.mcap'), verbose=False)
    assert silent.exit_code == 3 and 'within 0.5 s' in silent.message, silent.message
    assert time.monotonic() - started < 60.0  # (not the default 1 s x retries: one wait)


def test_the_fixture_runs_a_dict_against_a_ros_controller(pytester):
    pytester.makepyfile(test_user="""
import os

def test_damping_holds(friction_plant, tmp_path):
    scenario = {'plant': {'preset': 'moving_base_coulomb'}, 'duration': 1.0,
                'assessments': [{'kind': 'max_abs', 'signal': 'x', 'limit': 5.0}]}
    result = friction_plant.run(scenario, controller='demo_controller')
    assert result.passed, friction_plant.summary(result)
    assert os.path.isfile(tmp_path / 'run1' / 'run.mcap')
    assert os.path.isfile(tmp_path / 'run1' / 'report.html')
    assert str(tmp_path / 'run1' / 'run.mcap') in result.summary()
""")
    outcome = pytester.runpytest_subprocess('-q', '-p', 'no:cacheprovider')
    outcome.assert_outcomes(passed=1)


def test_concurrent_runs_never_share_a_free_domain():
    from friction_osc_ros.testing.ros_run import DOMAINS, free_domain
    held = [free_domain() for _ in range(5)]
    try:
        domains = [d for d, _ in held]
        assert len(set(domains)) == 5 and all(d in DOMAINS for d in domains)
    finally:
        for _, lock in held:
            lock.close()


def test_a_campaign_against_a_ros_controller_matches_the_same_law_in_process(tmp_path):
    # Each concurrent run starts its own plant on a free ROS domain (even with ROS_DOMAIN_ID
    # set), and its row is the in-process row of the same law, bit for bit.
    import concurrent.futures as cf
    import multiprocessing

    from friction_osc_ros.campaign import Campaign
    from friction_osc_ros.testing import run_campaign, SerialExecutor
    campaign = Campaign.from_dict({'scenario': SHORT, 'samples': 2, 'seed': 3, 'vary': {
        'actuator.force.max': {'grid': [0.05, 0.2]},
        'plant.params.mu_static': {'uniform': [0.9, 1.1]}}, 'require': {'pass_rate': 0.5}},
        str(tmp_path / 'c.yaml'))
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context('spawn')) as pool:
        ros = run_campaign(campaign, 'demo_controller --ros-args -p damping:=0.8', pool,
                           out=str(tmp_path / 'ros'), failure_reports=0)
    local = run_campaign(campaign, 'python:friction_osc_ros.testing.controllers:damping(0.8)',
                         SerialExecutor(), out=str(tmp_path / 'local'), failure_reports=0)
    assert [r['exit_code'] for r in ros.rows] == [0, 0, 0, 0], ros.summary()
    strip = [{k: v for k, v in r.items() if k != 'wall_time'} for r in ros.rows]
    assert strip == [{k: v for k, v in r.items() if k != 'wall_time'} for r in local.rows]


def test_a_realtime_scenario_times_every_step_and_judges_deadline_misses(tmp_path):
    # HIL timing: the plant steps on the wall clock and holds the latest answer; every step's
    # lateness is recorded and `deadline_misses` judges it. Without step timing (lockstep, or
    # in-process) the assessment is not evaluated: never a pass.
    from friction_osc_ros.logs import step_lateness
    data = {**SHORT, 'controller': {'timing': 'realtime', 'answer_timeout': 0.5}, 'assessments': [
        *SHORT['assessments'], {'kind': 'deadline_misses', 'bound': 0.5, 'below': 0.5},
        {'kind': 'deadline_misses', 'bound': 0.0, 'below': 1e-9, 'name': 'never late'}]}
    path = tmp_path / 'rt.yaml'
    path.write_text(yaml.safe_dump(data))
    scenario = Scenario.load(str(path))
    log = str(tmp_path / 'rt' / 'run.mcap')
    result = run_ros_scenario(scenario, 'demo_controller --ros-args -p damping:=0.8',
                              log_path=log, verbose=False)
    lateness = step_lateness(log)
    assert len(lateness) == scenario.steps  # steps 1..n: each started against a deadline
    assert np.isfinite(result.signals['lateness'][1:]).all()
    loose, strict = result.assessments[2], result.assessments[3]
    assert loose.passed is True and loose.value < 0.5, loose
    assert strict.value == pytest.approx(np.mean(lateness > 0.0))
    assert strict.passed is (strict.value < 1e-9)
    assert result.wall_time >= scenario.duration  # it ran in wall time, not faster
    lockstep = run_scenario(Scenario.from_dict({**data, 'controller': {}}, str(path)),
                            controllers.damping(0.8))
    assert lockstep.assessments[2].passed is None and lockstep.exit_code == 1
    assert 'controller.timing: realtime' in lockstep.assessments[2].message


def test_scenario_mode_refuses_reset_pause_step_and_parameter_changes(launch, probe, tmp_path):
    """A scenario is judged as one run: nothing that would change it is accepted and ignored."""
    from rosprobe import answer_each_state, NODE, Plant
    from std_srvs.srv import SetBool, Trigger
    path = tmp_path / 'long.yaml'
    path.write_text(yaml.safe_dump({k: v for k, v in dict(SHORT, duration=600.0).items()
                                    if k != 'sensors'}))  # a state every step
    node = launch(scenario=str(path))
    plant = Plant(probe)
    answered, _ = answer_each_state(plant, lambda k: 0.0)
    assert plant.wait(lambda: len(answered) > 50, 60.0), 'the scenario did not start'
    for name, srv, request in (('reset', Trigger, Trigger.Request()),
                               ('pause', SetBool, SetBool.Request(data=True)),
                               ('step', Trigger, Trigger.Request())):
        response = plant.call(srv, f'{NODE}/{name}', request)
        assert not response.success and 'refused in scenario mode' in response.message, name
    result = plant.set_parameter('mu_kinetic', 0.3)
    assert not result.successful and 'plays the scenario' in result.reason
    assert 'mu_kinetic' in result.reason
    steps = len(answered)
    assert plant.wait(lambda: len(answered) > steps + 50, 60.0), 'the run stopped'
    assert node.stop() == 0, node.output()


#: A controller node in one line: `ANSWER` is the body of its state callback (`n` the node,
#: `pub` its force publisher, `count` the states seen so far, `m` the state).
CONTROLLER = ('import rclpy, time; from std_msgs.msg import Float64; '
              'from sensor_msgs.msg import JointState; rclpy.init(); '
              "n = rclpy.create_node('misbehaving'); pub = n.create_publisher(Float64, "
              "'force_command', 10); seen = [0]\n"
              'def on_state(m):\n    seen[0] += 1; count = seen[0]\n    {answer}\n'
              "n.create_subscription(JointState, 'joint_states', on_state, 10)\n"
              '{extra}\nrclpy.spin(n)')


def _controller(answer: str, extra: str = '') -> str:
    import shlex
    return f'{sys.executable} -c {shlex.quote(CONTROLLER.format(answer=answer, extra=extra))}'


@pytest.mark.parametrize('name, answer, extra, reason', [
    ('silent', 'pass', '', 'never answered'),
    ('stops after 100 states', 'count <= 100 and pub.publish(Float64(data=0.0))', '',
     'stopped answering'),
    ('floods at 10 kHz', '[pub.publish(Float64(data=0.0)) for _ in range(10)]', '', 'floods'),
])
def test_a_realtime_run_against_a_controller_that_does_not_keep_up_never_passes(
        tmp_path, name, answer, extra, reason):
    data = {**SHORT, 'controller': {'timing': 'realtime', 'answer_timeout': 0.2}}
    path = tmp_path / 'rt.yaml'
    path.write_text(yaml.safe_dump(data))
    scenario = Scenario.load(str(path))
    log = str(tmp_path / 'run.mcap')
    result = run_ros_scenario(scenario, _controller(answer, extra), log_path=log,
                              verbose=False)
    assert result.exit_code == 3, (name, result.summary())
    assert reason in result.message, (name, result.message)
    assert all(a.passed is None for a in result.assessments)


def test_late_answers_are_deadline_misses_and_their_age_is_reported(tmp_path):
    from mcap.reader import make_reader
    data = {**SHORT, 'controller': {'timing': 'realtime', 'answer_timeout': 0.5},
            'assessments': [{'kind': 'deadline_misses', 'bound': 5e-4, 'below': 0.2}]}
    path = tmp_path / 'rt.yaml'
    path.write_text(yaml.safe_dump(data))
    log = str(tmp_path / 'run.mcap')
    late = _controller('time.sleep(0.005); pub.publish(Float64(data=0.0))')
    result = run_ros_scenario(Scenario.load(str(path)), late, log_path=log, verbose=False)
    misses = result.assessments[0]
    assert result.exit_code == 1 and misses.passed is False, result.summary()
    assert misses.value > 0.5 and 'held a command older' in misses.message
    answers = result.answers
    assert answers is not None and answers['age_p99_s'] >= 0.004, answers
    assert answers['stale_steps'] > 0.5 * answers['steps']
    assert 'answers: age p50' in result.summary()
    with open(log, 'rb') as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    recorded = records['friction_osc_ros_answers']
    assert float(recorded['age_max_s']) == pytest.approx(answers['age_max_s'])
    assert records['friction_osc_ros']['controller_timing'] == 'realtime'


def test_a_ros_run_without_a_log_leaves_no_folder_behind(short, tmp_path, monkeypatch):
    import tempfile
    monkeypatch.setenv('TMPDIR', str(tmp_path))
    monkeypatch.setattr(tempfile, 'tempdir', None)  # TMPDIR read again
    result = run_ros_scenario(short, 'demo_controller', verbose=False)
    assert result.exit_code in (0, 1) and result.log_path is None
    assert not [p for p in os.listdir(tmp_path) if p.startswith('friction_osc_test_')]
    crashed = run_ros_scenario(short, f'{sys.executable} -c "import sys; print(42); sys.exit(4)"',
                               verbose=False)
    assert crashed.exit_code == 3 and '42' in crashed.message and 'its log' not in crashed.message
    assert not [p for p in os.listdir(tmp_path) if p.startswith('friction_osc_test_')]


BELT_AWARE = """
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64

from friction_osc_ros.ros.qos import topic_qos
from friction_osc_ros.ros.stamped import StateInputs


class BeltAware(Node):
    def __init__(self):
        super().__init__('belt_aware')
        self.pub = self.create_publisher(Float64, 'force_command', topic_qos())
        StateInputs(self, self.answer, reference=True)

    def answer(self, ns, inputs):
        (x, v), (r, _), belt = inputs['state'], inputs['reference'], inputs['belt']
        self.pub.publish(Float64(data=4.0 * (r - x) + 1.5 * (belt - v)))


rclpy.init()
rclpy.spin(BeltAware())
"""


def test_a_controller_matching_by_stamp_reads_the_belt_and_reference_of_its_state(tmp_path):
    """Forces bit for bit the same law's in-process, while the belt reverses and the
    reference steps (before: 11-14 % of the states saw the previous step's belt speed)."""
    data = {'name': 'belt_aware', 'plant': {'preset': 'moving_base_coulomb'}, 'duration': 3.0,
            'inputs': {'base_velocity': [{'at': 0.0, 'value': 0.3}, {'at': 1.0, 'value': -0.3},
                                         {'at': 2.0, 'ramp_to': 0.5, 'over': 0.5}],
                       'reference_position': [{'at': 0.0, 'value': 0.0},
                                              {'at': 1.5, 'value': 0.3}]},
            'assessments': [{'kind': 'max_abs', 'signal': 'x', 'limit': 100.0}]}
    path = tmp_path / 'belt.yaml'
    path.write_text(yaml.safe_dump(data))
    scenario = Scenario.load(str(path))
    script = tmp_path / 'belt_aware.py'
    script.write_text(BELT_AWARE)
    ros = run_ros_scenario(scenario, f'{sys.executable} {script}', verbose=False)
    here = run_scenario(scenario, lambda t, x, v, obs: 4.0 * (obs.reference_position - x)
                        + 1.5 * (obs.base_velocity - v))
    assert ros.exit_code == 0, ros.summary()
    np.testing.assert_array_equal(ros.signals['force_command'], here.signals['force_command'])
    np.testing.assert_array_equal(ros.signals['x'], here.signals['x'])
    # the shipped demo_controller matches by stamp too (damping relative to the belt)
    demo = run_ros_scenario(scenario, 'demo_controller --ros-args -p relative_to_belt:=true '
                            '-p damping:=0.8', verbose=False)
    law = run_scenario(scenario, lambda t, x, v, obs: -0.8 * (v - obs.base_velocity))
    assert demo.exit_code == 0, demo.summary()
    np.testing.assert_array_equal(demo.signals['force_command'], law.signals['force_command'])


def test_two_runs_in_one_folder_keep_their_own_logs(short, tmp_path):
    for name in ('a', 'b'):
        run_ros_scenario(short, 'demo_controller', log_path=str(tmp_path / f'{name}.mcap'),
                         verbose=False)
    for name in ('a', 'b'):
        for suffix in ('.mcap', '.plant.log', '.controller.log'):
            assert (tmp_path / f'{name}{suffix}').is_file(), f'{name}{suffix}'


def test_a_python_controller_as_a_ros_node_is_its_in_process_run_in_lockstep(tmp_path):
    # the tuned law, over DDS: controller_node hosts the python: spec, reads the belt speed
    # and the reference matched by stamp; in lockstep the run is the in-process run exactly
    with open(os.path.join(REPO, 'config', 'scenarios', 'positioning.yaml')) as f:
        data = yaml.safe_load(f)
    data.update(duration=2.5, assessments=[
        {'kind': 'following_error', 'signal': 'x', 'below': 0.05},
        {'kind': 'max_abs', 'signal': 'force_command', 'limit': 8.0}])
    path = tmp_path / 'positioning.yaml'
    path.write_text(yaml.safe_dump(data))
    scenario = Scenario.load(str(path))
    spec = 'python:friction_osc_ros.testing.controllers:pid_coulomb(60.0, 10.0, 8.0, 0.001, 0.6)'
    node = ['controller_node', '--ros-args', '-p', f'controller:={spec}', '-p',
            'reference:=true']
    ros = run_scenario(scenario, controller=node)
    local = run_scenario(scenario, controller=spec)
    assert ros.exit_code == local.exit_code != 3, ros.message
    for name in ('x', 'v', 'force_command', 'force_applied', 'x_measured', 'reference'):
        np.testing.assert_array_equal(ros.signals[name], local.signals[name], err_msg=name)
    assert [a.value for a in ros.assessments] == [a.value for a in local.assessments]
    # in realtime the plant keeps the wall clock and holds the latest answer (a generous
    # answer_timeout: a Python node on a loaded machine stalls for tenths of a second)
    data['controller'] = {'period': 0.001, 'timing': 'realtime', 'answer_timeout': 5.0}
    path.write_text(yaml.safe_dump(data))
    realtime = run_scenario(Scenario.load(str(path)), controller=node)
    assert realtime.exit_code in (0, 1), realtime.message
    assert realtime.answers is not None and realtime.answers['steps'] >= 2000
    assert realtime.answers['stale_steps'] < realtime.answers['steps']  # it answered
    assert realtime.wall_time >= 2.5
