"""Hostile scenario files and command lines: one line, exit 2, before anything runs; nothing
hangs, nothing allocates without bound, no verdict on a run that did not happen."""
import math
import os

from conftest import REPO
import pytest
import yaml

from friction_osc_ros.scenario import Scenario, ScenarioError
from friction_osc_ros.testing import cli, run_scenario
from friction_osc_ros.testing.specs import parse_controller

SCENARIO = os.path.join(REPO, 'config', 'scenarios', 'belt_speed_steps.yaml')
BASE = {'plant': {'preset': 'moving_base_coulomb'}, 'duration': 1.0,
        'assessments': [{'kind': 'max_abs', 'signal': 'x', 'limit': 5.0}]}


def _write(tmp_path, data, name='s.yaml'):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return str(path)


def _main(capsys, *argv):
    code = cli.main(list(argv))
    return code, capsys.readouterr().err.strip()


@pytest.mark.parametrize('spec', ['python:math:nan', 'python:math:sqrt(2.0)',
                                  'python:math:pi()', 'python:os:getcwd(1, 2, 3)'])
def test_a_python_controller_that_is_no_callable_is_a_bad_command_line(capsys, spec):
    code, err = _main(capsys, SCENARIO, '--controller', spec)
    assert code == 2 and err.count('\n') == 0 and spec in err, err


@pytest.mark.parametrize('value', ['-5', '0', 'nan', 'inf', '-inf'])
def test_the_wall_timeout_must_be_a_positive_number(capsys, value):
    code, err = _main(capsys, SCENARIO, f'--wall-timeout={value}')
    assert code == 2 and '--wall-timeout' in err and err.count('\n') == 0


def test_outputs_that_cannot_be_written_are_refused_before_the_run(capsys, tmp_path):
    for flag, path in (('--junit', tmp_path / 'missing' / 'r.xml'), ('--report', tmp_path),
                       ('--log', tmp_path / 'no' / 'run.mcap')):
        code, err = _main(capsys, SCENARIO, flag, str(path))
        assert code == 2 and flag in err, err
    locked = tmp_path / 'locked'
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if not os.access(str(locked), os.W_OK):  # (root writes anywhere)
            code, err = _main(capsys, SCENARIO, '--junit', str(locked / 'r.xml'))
            assert code == 2 and 'not writable' in err
    finally:
        locked.chmod(0o700)


@pytest.mark.timeout(20)
@pytest.mark.parametrize('where', ['description', 'duration', 'name'])
def test_an_alias_bomb_is_refused_at_once(tmp_path, where):
    lines = ['a0: &a0 [x, x, x, x, x, x, x, x, x]']
    lines += [f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 9)]
    body = yaml.safe_dump({k: v for k, v in BASE.items() if k != where})
    text = '\n'.join(f'x{line}' for line in lines) + '\n' + body + f'{where}: *a8\n'
    with pytest.raises(ScenarioError, match='aliases'):
        Scenario.load(_write(tmp_path, text))


@pytest.mark.timeout(20)
@pytest.mark.parametrize(('content', 'message'), [
    (b'name: \xff\xfe\n', 'UTF-8'),
    (b'description: ' + b'[' * 50_000 + b']' * 50_000 + b'\n', 'nest'),
    (b'1: 2\nfoo: 3\n', 'not a name'),
    (b'description: "' + b'x' * (2 << 20) + b'"\n', 'MiB'),
])
def test_malformed_files_give_one_line(tmp_path, content, message):
    path = tmp_path / 's.yaml'
    path.write_bytes(content)
    with pytest.raises(ScenarioError, match=message) as error:
        Scenario.load(str(path))
    assert '\n' not in str(error.value) and len(str(error.value)) < 400


@pytest.mark.timeout(20)
def test_a_fifo_is_no_scenario_and_no_log(tmp_path):
    fifo = tmp_path / 'pipe'
    os.mkfifo(fifo)
    with pytest.raises(ScenarioError, match='regular file'):
        Scenario.load(str(fifo))
    data = dict(BASE, inputs={'from_log': {'path': 'pipe'}})
    with pytest.raises(ScenarioError, match='from_log.path.*regular file'):
        Scenario.load(_write(tmp_path, data))


def test_a_run_too_long_to_hold_is_refused_with_its_size(tmp_path):
    with pytest.raises(ScenarioError, match=r'duration.*GiB'):
        Scenario.load(_write(tmp_path, dict(BASE, duration=1.0e6)))
    with pytest.raises(ScenarioError, match=r'GiB'):
        Scenario.load(_write(tmp_path, dict(BASE, duration=1.0e4, step_size=1e-6)))
    assert Scenario.load(_write(tmp_path, dict(BASE, duration=1.0e4))).steps == 10_000_000


def test_a_plant_the_steps_cannot_resolve_is_refused_as_sim_node_refuses_it(tmp_path):
    stiff = dict(BASE, plant={'preset': 'moving_base_coulomb',
                              'params': {'stiffness': 1e9, 'mass': 1e-6}})
    with pytest.raises(ScenarioError, match=r'plant.params.*natural frequency'):
        Scenario.load(_write(tmp_path, stiff))
    later = dict(BASE, inputs={'parameters': [{'at': 0.5, 'set': {'stiffness': 1e9}}]})
    with pytest.raises(ScenarioError, match=r'inputs.parameters \(at 0.5 s\)'):
        Scenario.load(_write(tmp_path, later))


def test_the_in_process_guard_holds_on_every_step(tmp_path):
    scenario = Scenario.load(_write(tmp_path, dict(BASE, duration=10.0)))
    result = run_scenario(scenario, controller=lambda t, x, v: 0.0, guard=1e-3)
    assert result.exit_code == 3 and 'guard' in result.message and 't = ' in result.message
    assert all(a.passed is None for a in result.assessments)  # no verdict on a partial run


def test_a_non_finite_command_in_process_ends_as_3_with_the_time():
    scenario = Scenario.load(SCENARIO)
    result = run_scenario(scenario, controller=lambda t, x, v: math.nan if t > 0.5 else 0.0)
    assert result.exit_code == 3 and 'non-finite' in result.message and '0.501' in result.message


def test_a_controller_from_a_file_with_keyword_arguments(tmp_path, capsys):
    path = tmp_path / 'mine.py'
    path.write_text('def make(gain, *, offset=0.0):\n'
                    '    return lambda t, x, v: -gain * v + offset\n')
    made = parse_controller(f'python:{path}:make(0.5, offset=0.25)').instance()
    assert made is not None and made(0.0, 0.0, 2.0) == -0.75
    code, err = _main(capsys, SCENARIO, '--controller', f'python:{path}:make(gain=open)')
    assert code == 2 and 'literals' in err
    code, err = _main(capsys, SCENARIO, '--controller', f'python:{tmp_path}/none.py:make()')
    assert code == 2 and 'no file' in err


def test_the_command_wait_timeout_is_checked_on_the_command_line(capsys):
    for value in ('0', '-1', 'nan', '61'):
        code, err = _main(capsys, SCENARIO, f'--command-wait-timeout={value}')
        assert code == 2 and '--command-wait-timeout' in err


def test_a_files_errors_are_reported_together_each_with_its_line(tmp_path):
    text = ('name: several\n'
            'plant:\n'
            '  preset: nonesuch\n'
            'duration: -1.0\n'
            'inputs:\n'
            '  base_velocity:\n'
            '    - {at: 0.0, value: fast}\n'
            'assessments:\n'
            '  - {kind: max_abs, signal: x, limit: 1.0}\n'
            '  - {kind: nonesuch}\n')
    with pytest.raises(ScenarioError) as error:
        Scenario.load(_write(tmp_path, text))
    lines = str(error.value).splitlines()
    assert len(lines) == 4, lines
    for needle, line in (('`plant.preset`', 3), ('`duration`', 4),
                         ('`inputs.base_velocity[0].value`', 7), ('`assessments[1].kind`', 10)):
        found = [entry for entry in lines if needle in entry]
        assert found and f's.yaml:{line}:' in found[0], (needle, lines)


# ----------------------------------------------------------------------------- round 2
def _tracking(tmp_path, reference):
    data = {'plant': {'preset': 'moving_base_coulomb'}, 'duration': 2.0,
            'inputs': {'reference_position': reference},
            'assessments': [{'kind': 'tracking_error', 'signal': 'x', 'after': 0.0,
                             'below': 1.0}]}
    path = tmp_path / 'track.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_a_csv_with_a_byte_order_mark_and_no_header_keeps_its_first_row(tmp_path):
    (tmp_path / 'ramp.csv').write_bytes('\ufeff0,0\n1,0.5\n2,1.0\n'.encode('utf-8'))
    s = Scenario.load(_tracking(tmp_path, {'file': 'ramp.csv'}))
    assert s.reference_position.value_at(0.0) == 0.0
    assert s.reference_position.value_at(1.0) == 0.5  # a ramp, not a constant
    (tmp_path / 'ramp.csv').write_bytes('\ufefft, position\n0,0\n1,0.5\n'.encode('utf-8'))
    assert Scenario.load(_tracking(tmp_path, {'file': 'ramp.csv'})).reference_position \
        .value_at(1.0) == 0.5


@pytest.mark.parametrize('text, said', [
    ('0;0\n1;0.5\n', 'neither numbers nor a header'),
    ('t,x\n0,0\n1,oops\n', 'could not convert'),
    ('', 'has no rows'),
])
def test_every_csv_error_is_one_line_naming_the_file(tmp_path, capsys, text, said):
    (tmp_path / 'bad.csv').write_text(text)
    path = _tracking(tmp_path, {'file': 'bad.csv'})
    with pytest.raises(ScenarioError) as caught:
        Scenario.load(path)
    lines = str(caught.value).splitlines()
    assert len(lines) == 1 and said in lines[0] and 'bad.csv' in lines[0], lines
    assert cli.main([path]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_typo_in_a_reference_segment_is_the_only_error(tmp_path):
    path = _tracking(tmp_path, [{'at': 0.0, 'valeu': 0.3}])
    with pytest.raises(ScenarioError) as caught:
        Scenario.load(path)
    lines = str(caught.value).splitlines()
    assert len(lines) == 1 and 'valeu' in lines[0], lines


def test_an_echoed_value_is_bounded(tmp_path, capsys):
    path = _tracking(tmp_path, [{'at': 0.0, 'value': 0.3}])
    assert cli.main([path, '--set', 'name=' + 'x' * 120_000]) == 2
    err = capsys.readouterr().err
    assert len(err) < 1000 and 'at most 200 characters' in err
    assert cli.main([path, '--set', '=' + 'y' * 50_000]) == 2
    assert len(capsys.readouterr().err) < 1000
