"""The spine of a scenario run: the stepper, the controller spec at every door, kinds as rows."""
import json
import math
import os

import numpy as np
import pytest
import yaml

from friction_osc_ros.scenario import (
    AssessmentKind,
    ASSESSMENTS,
    ControllerError,
    Drawing,
    register,
    Scenario,
    ScenarioPlant,
    ScenarioStepper,
)
from friction_osc_ros.scenario.kinds import below
from friction_osc_ros.scenario.schema import json_schema, reference_markdown
from friction_osc_ros.scenario.stepper import Trace
from friction_osc_ros.testing import (
    campaign_cli,
    cli,
    controllers,
    ros_run,
    run_campaign,
    run_scenario,
    SerialExecutor,
)
from friction_osc_ros.testing.report import assessment_panel
from friction_osc_ros.testing.specs import ControlKind, parse_controller, UsageError

PID = 'python:friction_osc_ros.testing.controllers:pid(0.3, 3.0, 2.0, 4.0, 0.001)'


def scenario_dict(**keys):
    data = {'name': 'spine', 'plant': {'preset': 'moving_base_coulomb'}, 'duration': 1.0,
            'sensors': {'position': {'noise': {'type': 'gaussian', 'stddev': 1e-4}}},
            'seed': 3,
            'assessments': [{'kind': 'max_abs', 'signal': 'x', 'limit': 10.0},
                            {'kind': 'control_effort', 'after': 0.0, 'below': 1e9}]}
    data.update(keys)
    return data


def scenario_file(tmp_path, **keys):
    path = tmp_path / 'spine.yaml'
    path.write_text(yaml.safe_dump(scenario_dict(**keys), sort_keys=False))
    return str(path)


def values(result):
    return [(a.name, a.value) for a in result.assessments]


# ----------------------------------------------------------------------------- the stepper
def test_the_stepper_asks_at_the_controller_period_and_holds_between():
    s = Scenario.from_dict(scenario_dict(controller={'period': 0.005}))
    asked = []

    def port(view):
        asked.append((view.k, view.asked, view.sampled is not None))
        return float(view.k) if view.asked else None

    stepper = ScenarioStepper(ScenarioPlant(s, s.seed), port)
    records = []
    while not stepper.done:
        records.append(stepper.step())
    assert len(records) == s.steps + 1 and stepper.k == s.steps + 1
    assert [k for k, a, _ in asked if a] == list(range(0, s.steps, 5))  # the last state: none
    assert records[-1].view.final and not records[-1].view.asked
    # the command of step k is the answer at the last period start, held in between
    assert [r.command for r in records[:11]] == [0.0] * 5 + [5.0] * 5 + [10.0]


def test_a_port_that_fails_stops_the_run_at_that_step_with_its_reason():
    s = Scenario.from_dict(scenario_dict())

    def port(view):
        if view.k == 7:
            raise ControllerError('went silent')
        return None

    stepper = ScenarioStepper(ScenarioPlant(s, s.seed), port)
    trace = Trace(s)
    while not stepper.done:
        record = stepper.step()
        if record.failure is None:
            trace.add(record)
    assert stepper.failure == 'went silent' and stepper.k == 8
    assert len(trace.signals()['t']) == 7  # the failing step is not part of the run


@pytest.mark.parametrize('answer', [True, '1.0', None, [1.0], math.nan, math.inf])
def test_only_a_finite_real_number_is_a_force(answer):
    s = Scenario.from_dict(scenario_dict())
    result = run_scenario(s, controller=lambda t, x, v: answer)
    assert result.exit_code == 3 and not result.passed
    assert 'controller returned' in result.message
    assert all(a.passed is None for a in result.assessments)


@pytest.mark.parametrize('answer', [1, np.float32(0.5), np.int64(2), 0.25])
def test_ints_and_numpy_scalars_are_forces(answer):
    s = Scenario.from_dict(scenario_dict())
    assert run_scenario(s, controller=lambda t, x, v: answer).exit_code == 0


# ----------------------------------------------------------------------------- controller spec
class Damper:
    """A controller object (picklable, copied per campaign run)."""

    def __init__(self, gain=0.8):
        self.gain = gain

    def __call__(self, t, x, v):
        return -self.gain * v


def test_every_form_is_one_of_three_kinds(tmp_path):
    module = tmp_path / 'mine.py'
    module.write_text('def make(gain):\n    return lambda t, x, v: -gain * v\n')
    kinds = [
        (None, ControlKind.NONE), ('none', ControlKind.NONE),
        (controllers.damping(0.5), ControlKind.IN_PROCESS), (Damper(), ControlKind.IN_PROCESS),
        (PID, ControlKind.IN_PROCESS), (f'python:{module}:make(0.5)', ControlKind.IN_PROCESS),
        ('ros2 run my_pkg my_node --ros-args -p a:=1', ControlKind.ROS_COMMAND),
        (('demo_controller', '--ros-args', '-p', 'gain:=0.5'), ControlKind.ROS_COMMAND),
        (['demo_controller'], ControlKind.ROS_COMMAND),
    ]
    for form, kind in kinds:
        assert parse_controller(form).kind is kind, form
    spec = parse_controller(PID)
    assert spec.named and spec.text == PID and parse_controller(spec) is spec
    for bad in ('', '   ', [], ['', 'x'], 42, 'python:', 'python:m:f(open)'):
        with pytest.raises(UsageError):
            parse_controller(bad)


@pytest.fixture
def ros_calls(monkeypatch):
    """Every door's ROS command reaches the ROS runner: record it instead of starting DDS."""
    calls = []

    def fake(scenario, line, **kw):
        calls.append(line)
        return run_scenario(scenario, None, seed=kw.get('seed'))

    monkeypatch.setattr(ros_run, 'run_ros_scenario', fake)
    import friction_osc_ros.testing.run as run_module
    monkeypatch.setattr(run_module, 'run_ros_scenario', fake)
    return calls


def test_each_form_through_each_door_gives_the_same_run(tmp_path, pytester_free_plant,
                                                         ros_calls, capsys):
    """CLI, run_scenario, the fixture's run and campaign, run_campaign, the campaign CLI."""
    module = tmp_path / 'mine.py'
    module.write_text('def make(gain):\n    return lambda t, x, v: -gain * v\n')
    path = scenario_file(tmp_path)
    s = Scenario.load(path)
    forms = {'callable': controllers.damping(0.5), 'object': Damper(0.5),
             'module spec': 'python:friction_osc_ros.testing.controllers:damping(0.5)',
             'file spec': f'python:{module}:make(0.5)'}
    expected = values(run_scenario(s, controllers.damping(0.5)))
    campaign = {'scenario': path, 'vary': {'plant.params.mass': {'grid': [1.0]}},
                'require': {'pass_rate': 1.0}}
    for name, form in forms.items():
        assert values(run_scenario(s, form)) == expected, name
        assert values(pytester_free_plant.run(path, form, report=False)) == expected, name
        result = run_campaign(campaign, form, SerialExecutor(), out=str(tmp_path / name))
        row = result.rows[0]
        assert [(a, row[f'{a}.value']) for a, _ in expected] == expected, name
        result = pytester_free_plant.campaign(campaign, form, SerialExecutor())
        assert result.rows[0]['max_abs signal=x.value'] == expected[0][1], name
        if isinstance(form, str):  # the command-line doors take text
            assert cli.main([path, '--controller', form]) == 0
            out = str(tmp_path / f'{name}-cli')
            assert campaign_cli.main([_campaign_file(tmp_path, campaign), '--controller', form,
                                      '--executor', 'serial', '--out', out, '--quiet']) == 0
            with open(os.path.join(out, 'runs.jsonl')) as f:
                rows = [json.loads(line) for line in f][1:]
            assert rows[0]['max_abs signal=x.value'] == expected[0][1], name
    # a ROS command, at every door, goes to the ROS runner (as one line)
    command = ['demo_controller', '--ros-args', '-p', 'gain:=0.5']
    run_scenario(s, command)
    run_scenario(s, 'demo_controller')
    pytester_free_plant.run(path, 'demo_controller', report=False)
    assert cli.main([path, '--controller', 'demo_controller']) == 0
    assert ros_calls == ['demo_controller --ros-args -p gain:=0.5'] + ['demo_controller'] * 3
    capsys.readouterr()


def _campaign_file(tmp_path, campaign):
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump(campaign, sort_keys=False))
    return str(path)


@pytest.fixture
def pytester_free_plant(tmp_path):
    """The `friction_plant` fixture's object, built as the plugin builds it."""
    from friction_osc_ros.testing.pytest_plugin import FrictionPlant
    return FrictionPlant(str(tmp_path / 'plant'))


# ----------------------------------------------------------------------------- kinds as rows
@pytest.fixture
def peak_speed_kind():
    """A kind registered from this test module: max |v| after `after`, below `below`."""
    def evaluate(a, sig, log, sc):
        m = sig['t'] >= a.options['after']
        peak = float(np.max(np.abs(sig['v'][m]))) if m.any() else math.nan
        return below(a, peak, f'peak |v| {peak:.6g} m/s', (a.options['after'], sig['t'][-1]))

    kind = register(AssessmentKind(
        'peak_speed', ('after', 'below'), 'max |v| from `after` on [m/s]',
        'passes when the value is below `below`', evaluate,
        drawing=Drawing(signal='v')))
    yield kind
    del ASSESSMENTS['peak_speed']


def test_a_kind_registered_elsewhere_is_parsed_judged_drawn_and_in_the_schema(peak_speed_kind):
    data = scenario_dict(assessments=[{'kind': 'peak_speed', 'after': 0.5, 'below': 10.0},
                                      {'kind': 'peak_speed', 'after': 0.5, 'below': 1e-9}])
    s = Scenario.from_dict(data)
    result = run_scenario(s, controllers.damping(0.5))
    v, t = result.signals['v'], result.signals['t']
    peak = float(np.max(np.abs(v[t >= 0.5])))
    assert [a.value for a in result.assessments] == [peak, peak]
    assert [a.passed for a in result.assessments] == [True, False] and result.exit_code == 1
    panel = assessment_panel(result, result.assessments[0])
    assert panel is not None and 'peak_speed' in panel.caption
    schema = json.dumps(json_schema())
    assert '"const": "peak_speed"' in schema and 'max |v| from `after` on' in schema
    assert '`peak_speed`' in reference_markdown()
    with pytest.raises(Exception, match='below'):
        Scenario.from_dict(scenario_dict(assessments=[{'kind': 'peak_speed', 'after': 0.5}]))


def test_the_kinds_the_report_and_the_campaign_report_read_are_the_rows():
    closed = sorted(k for k, row in ASSESSMENTS.items() if row.closed_form is not None)
    assert closed == ['no_stick_after', 'stick_count', 'stick_fraction', 'stick_time']
    assert {k for k, row in ASSESSMENTS.items() if row.needs_reference} == {
        'overshoot', 'rise_time', 'settling_time', 'steady_state_error', 'tracking_error',
        'iae', 'ise', 'itae', 'following_error', 'move_settling_time'}


# ----------------------------------------------------------------------------- watchdog
def _sleeps_forever(t, x, v):
    import time
    time.sleep(1000)


def _spins_forever(t, x, v):
    while True:
        pass


@pytest.mark.parametrize('controller', [_sleeps_forever, _spins_forever])
def test_a_controller_call_that_never_returns_is_cut_by_the_guard(controller):
    import time
    s = Scenario.from_dict(scenario_dict())
    started = time.monotonic()
    result = run_scenario(s, controller, guard=1.0)
    assert time.monotonic() - started < 30.0
    assert result.exit_code == 3 and 'did not return within the wall-clock guard' in \
        result.message, result.message
    assert all(a.passed is None for a in result.assessments)


def test_the_guard_cuts_a_spinning_controller_in_a_worker_thread_too():
    import concurrent.futures as cf
    s = Scenario.from_dict(scenario_dict())
    with cf.ThreadPoolExecutor(1) as pool:
        result = pool.submit(run_scenario, s, _spins_forever, guard=1.0).result(timeout=60)
    assert result.exit_code == 3 and 'did not return' in result.message


def test_a_controller_that_exits_is_a_failed_run_not_a_dead_tool():
    s = Scenario.from_dict(scenario_dict())

    def exits(t, x, v):
        raise SystemExit(7)

    result = run_scenario(s, exits)
    assert result.exit_code == 3 and 'SystemExit' in result.message


def test_a_factory_that_never_returns_is_exit_2_with_one_line(tmp_path, monkeypatch, capsys):
    from friction_osc_ros.testing import specs
    monkeypatch.setattr(specs, 'BUILD_TIMEOUT', 1.0)
    module = tmp_path / 'stuck.py'
    module.write_text('import time\ndef make():\n    time.sleep(1000)\n')
    assert cli.main([scenario_file(tmp_path), '--controller', f'python:{module}:make()']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'did not return within 1 s' in err[0], err
    out = str(tmp_path / 'out')
    code = campaign_cli.main([_campaign_file(tmp_path, {
        'scenario': scenario_file(tmp_path), 'vary': {'plant.params.mass': {'grid': [1.0]}},
        'require': {'pass_rate': 1.0}}), '--controller', f'python:{module}:make()',
        '--executor', 'serial', '--out', out, '--quiet'])
    assert code == 2 and 'did not return' in capsys.readouterr().err


def test_a_campaign_journals_a_hung_run_and_goes_on(tmp_path):
    path = scenario_file(tmp_path)
    campaign = {'scenario': path,
                'vary': {'plant.params.initial_position': {'grid': [0.0, 0.5, 0.0]}},
                'require': {'pass_rate': 0.5}}
    result = run_campaign(campaign, HangsStartingAt(0.5), SerialExecutor(),
                          out=str(tmp_path / 'out'), guard=1.0, failure_reports=0)
    codes = [row['exit_code'] for row in result.rows]
    assert codes == [0, 3, 0], result.rows
    assert 'did not return' in result.rows[1]['message']
    assert result.complete and result.exit_code == 0


class HangsStartingAt:
    """A controller that never returns on the plant that starts at `x0` (picklable)."""

    def __init__(self, x0):
        self.x0 = x0

    def __call__(self, t, x, v):
        if t == 0.0 and abs(x - self.x0) < 0.01:
            _spins_forever(t, x, v)
        return 0.0


class Slow:
    """A controller that takes 5 ms a call (a 1 s run outlasts a 0.3 s guard)."""

    def __call__(self, t, x, v):
        import time
        time.sleep(0.005)
        return 0.0


def test_runs_cut_by_the_guard_are_incomplete_not_unreproducible(tmp_path):
    campaign = {'scenario': scenario_file(tmp_path),
                'vary': {'plant.params.mass': {'grid': [1.0, 2.0]}},
                'require': {'pass_rate': 0.5}}
    result = run_campaign(campaign, Slow(), SerialExecutor(), out=str(tmp_path / 'out'),
                          guard=0.3, failure_reports=2)
    assert [row['exit_code'] for row in result.rows] == [3, 3]
    assert not result.unreproducible and sorted(result.guard_cut) == [0, 1]
    assert 'incomplete (guard)' in result.summary()
    assert 'NOT REPRODUCIBLE' not in result.summary()


class ExitsStartingAt:
    """A controller that calls os._exit(7) on the plant that starts at x0 (picklable)."""

    def __init__(self, x0):
        self.x0 = x0

    def __call__(self, t, x, v):
        import os
        if t == 0.0 and abs(x - self.x0) < 0.01:
            os._exit(7)
        return 0.0


def test_os_exit_in_an_in_process_controller_fails_its_run_not_the_tool(tmp_path):
    campaign = {'scenario': scenario_file(tmp_path),
                'vary': {'plant.params.initial_position': {'grid': [0.0, 0.5, 0.0]}},
                'require': {'pass_rate': 0.5}}
    result = run_campaign(campaign, ExitsStartingAt(0.5), SerialExecutor(),
                          out=str(tmp_path / 'out'), failure_reports=0)
    assert [row['exit_code'] for row in result.rows] == [0, 3, 0]
    assert 'SystemExit' in result.rows[1]['message'] and result.complete


@pytest.mark.parametrize('body', ['os._exit(7)', 'sys.exit(7)', 'raise SystemExit(7)'])
def test_a_factory_that_ends_its_process_is_exit_3_in_one_line_at_each_door(tmp_path, body):
    """A crash of the code under test (not a bad command line, exit 2), before any run."""
    import subprocess
    import sys
    factory = tmp_path / 'crashing.py'
    factory.write_text(f'import os, sys\n\ndef make():\n    {body}\n')
    scenario = scenario_file(tmp_path)
    campaign = tmp_path / 'c.yaml'
    campaign.write_text(yaml.safe_dump({'scenario': scenario, 'samples': 2,
                                        'require': {'pass_rate': 0.5}}))
    spec = f'python:{factory}:make()'
    doors = (('friction_osc_ros.testing.cli', scenario),
             ('friction_osc_ros.testing.campaign_cli', str(campaign)))
    for module, target in doors if body == 'os._exit(7)' else doors[:1]:
        run = subprocess.run([sys.executable, '-m', module, target, '--controller', spec,
                              '--out' if 'campaign' in module else '--log',
                              str(tmp_path / ('out' if 'campaign' in module else 'run.mcap'))],
                             capture_output=True, text=True, timeout=300)
        lines = run.stderr.strip().splitlines()
        assert run.returncode == 3 and len(lines) == 1, (module, run.returncode, run.stderr)
        assert 'ended its process (exit status 7)' in lines[0] and 'crashed' in lines[0]


def test_a_files_errors_carry_the_key_and_its_line_as_fields(tmp_path):
    from friction_osc_ros.campaign import CampaignError
    from friction_osc_ros.scenario import ScenarioError
    from friction_osc_ros.yamlfile import FileError
    path = tmp_path / 'bad.yaml'
    path.write_text('plant:\n  preset: nope\nduration: -1\nassessments: []\n')
    with pytest.raises(ScenarioError) as caught:
        Scenario.load(str(path))
    error = caught.value
    assert isinstance(error, FileError) and len(error.errors) == 3
    keys = {e.key: e.line for e in error.errors}
    assert keys == {'plant.preset': 2, 'duration': 3, 'assessments': 4}
    assert all(e.path == str(path) for e in error.errors)
    assert issubclass(CampaignError, FileError)
