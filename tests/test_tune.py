"""friction_osc_tune: the file, the optimiser against brute force, outputs, resume, exits."""
import math
import os
import shlex
import subprocess
import sys

import numpy as np
import pytest
import yaml

from friction_osc_ros.campaign.tuning import Objective, TuneError, TuneSpec
from friction_osc_ros.testing import SerialExecutor
from friction_osc_ros.testing.tune import CandidateJudge, run_tune

pytestmark = pytest.mark.slow

SCENARIO = {'name': 'step', 'plant': {'params': {'base_velocity': 0.0, 'mu_static': 1.0,
                                                 'mu_kinetic': 0.6, 'normal_force': 1.0}},
            'duration': 1.5,
            'inputs': {'reference_position': [{'at': 0.0, 'value': 0.5}]},
            'sensors': {'position': {'noise': {'type': 'gaussian', 'stddev': 1e-4}}},
            'assessments': [{'kind': 'iae', 'signal': 'x', 'after': 0.0, 'below': 0.2},
                            {'kind': 'max_abs', 'signal': 'force_command', 'limit': 60.0}]}
CAMPAIGN = {'name': 'rigs', 'scenario': SCENARIO, 'samples': 4, 'seed': 2,
            'vary': {'plant.params.mu_static': {'uniform': [0.8, 1.3]},
                     'plant.params.mass': {'uniform': [0.8, 1.2]}},
            'require': {'pass_rate': 0.75}}
TUNE = {'name': 'pid_kp_kd', 'campaign': CAMPAIGN,
        'controller': 'python:friction_osc_ros.testing.controllers:pid',
        'fixed': {'target': 0.5, 'ki': 0.0, 'period': 0.001},
        'gains': {'kp': {'range': [5.0, 80.0], 'scale': 'log'}, 'kd': {'range': [1.0, 15.0]}},
        'objective': {'minimize': 'iae.mean'}, 'tie_break': {'minimize': 'max_abs.max'},
        'candidates': 24, 'seed': 4}


def tune_file(tmp_path, **keys):
    data = yaml.safe_load(yaml.safe_dump(TUNE))
    data.update(keys)
    path = tmp_path / 'tune.yaml'
    path.write_text(yaml.safe_dump({k: v for k, v in data.items() if v is not None}))
    return str(path)


def cli(*args):
    return subprocess.run([sys.executable, '-m', 'friction_osc_ros.testing.tune_cli', *args],
                          capture_output=True, text=True, timeout=900)


def test_the_tuner_finds_the_grid_optimum_with_fewer_evaluations(tmp_path):
    """Two PID gains over 4 rigs: DE's best is within a grid spacing of a 7 x 7 grid's best."""
    spec = TuneSpec.load(tune_file(tmp_path))
    result = run_tune(spec, SerialExecutor(), out=str(tmp_path / 'tune'))
    assert result.complete, result.message
    judge = CandidateJudge(spec, SerialExecutor(), 1, 0.0)
    axis = np.linspace(0.0, 1.0, 7)
    grid = [[spec.gains_at([u, w]) for w in axis] for u in axis]
    rows = judge.rows(spec.campaign, [spec.controller(g) for line in grid for g in line])
    values = np.array([spec.objective.value(r, 0.95) for r in rows]).reshape(7, 7)
    i, j = np.unravel_index(np.argmin(values), values.shape)
    # how much the objective changes over one spacing around the grid's best
    near = [values[a, b] for a, b in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1))
            if 0 <= a < 7 and 0 <= b < 7]
    spacing = max(abs(v - values[i, j]) for v in near)
    assert len(result.candidates) < values.size
    assert result.best.objective <= values[i, j] + spacing, (result.best, values[i, j], spacing)
    # every candidate was judged on the same draws: the grid's point is the tuner's own value
    again = judge.candidate(0, result.best.gains, judge.rows(spec.campaign, [
        result.best.controller])[0], 0.0)
    assert again.objective == result.best.objective


def test_outputs_the_held_out_command_and_a_resume_that_reproduces(tmp_path):
    path = tune_file(tmp_path, candidates=10, objective={'maximize': 'pass_rate'})
    out = tmp_path / 'out'
    done = cli(path, '--out', str(out), '--workers', '2', '--report', str(tmp_path / 't.html'))
    assert done.returncode in (0, 1), done.stderr
    best = yaml.safe_load((out / 'best.yaml').read_text())
    assert set(best) >= {'gains', 'controller', 'tuned', 'held_out', 'rejudge'}
    assert best['tuned']['seed'] == 2 and best['held_out']['seed'] == 3
    import pyarrow.parquet as pq
    table = pq.read_table(out / 'candidates.parquet').to_pylist()
    assert 5 <= len(table) <= 10 and {'gain.kp', 'gain.kd', 'pass_rate', 'pass_rate_low',
                                 'objective'} <= set(table[0])
    assert done.returncode == (0 if best['tuned']['meets_requirement'] else 1)
    page = (tmp_path / 't.html').read_text()
    assert page.count('<img') == 3 and 'held-out draws' in page
    # the printed command judges the held-out draws: the same verdicts as the tuner's
    argv = shlex.split(best['rejudge'])[1:]
    rejudged = subprocess.run([sys.executable, '-m', 'friction_osc_ros.testing.campaign_cli',
                               *argv, '--quiet', '--out', str(tmp_path / 'held')],
                              capture_output=True, text=True, timeout=900)
    assert f'{best["held_out"]["passed"]} of {best["held_out"]["runs"]} runs passed' in \
        rejudged.stdout, rejudged.stdout + rejudged.stderr
    # a journal cut short resumes to the same candidates and the same best
    journal = out / 'candidates.jsonl'
    lines = journal.read_text().splitlines()
    journal.write_text('\n'.join(lines[:6]) + '\n' + lines[6][:20])  # (a torn last line)
    again = cli(path, '--out', str(out), '--resume')
    assert again.returncode == done.returncode, again.stderr
    assert yaml.safe_load((out / 'best.yaml').read_text())['gains'] == best['gains']
    resumed = pq.read_table(out / 'candidates.parquet').to_pylist()
    assert [r['objective'] for r in resumed] == [r['objective'] for r in table]
    # without --resume the folder is refused; another tuning's journal too
    assert cli(path, '--out', str(out)).returncode == 2
    other = tune_file(tmp_path, seed=5, candidates=10)
    refused = cli(other, '--out', str(out), '--resume')
    assert refused.returncode == 2 and 'another tuning' in refused.stderr


def test_no_candidate_meeting_the_requirement_is_exit_1(tmp_path):
    campaign = dict(CAMPAIGN, require={'pass_rate': 1.0}, scenario=dict(
        SCENARIO, assessments=[{'kind': 'iae', 'signal': 'x', 'after': 0.0, 'below': 1e-6}]))
    path = tune_file(tmp_path, campaign=campaign, candidates=6, tie_break=None)
    done = cli(path, '--out', str(tmp_path / 'out'), '--executor', 'serial')
    assert done.returncode == 1, done.stdout + done.stderr
    assert 'does NOT meet' in done.stdout


@pytest.mark.parametrize(('keys', 'message'), [
    ({'gains': {}}, 'gains'),
    ({'gains': {'kp': {'range': [5.0, 1.0]}}}, 'gains.kp.range'),
    ({'gains': {'kp': {'range': [0.0, 1.0], 'scale': 'log'}}}, 'gains.kp.range'),
    ({'gains': {'kp': {'range': [1.0, float('nan')]}}}, 'gains.kp.range'),
    ({'gains': {'target': {'range': [0.0, 1.0]}}}, 'gains.target'),
    ({'objective': {'maximize': 'iae.p42'}}, 'objective.maximize'),
    ({'objective': {'minimize': 'pass_rate'}}, 'objective.minimize'),
    ({'objective': {'minimize': 'nothing.mean'}}, 'objective.minimize'),
    ({'objective': {'minimize': 'iae.mean', 'maximize': 'pass_rate'}}, 'objective'),
    ({'candidates': 1}, 'candidates'),
    ({'candidates': 10 ** 9}, 'candidates'),
    ({'optimizer': 'cma'}, 'optimizer'),
    ({'controller': 'python:friction_osc_ros.testing.controllers:pid(1, 2)'}, 'controller'),
    ({'controller': 'ros2 run pkg node'}, 'controller'),
    ({'campaign': {'scenario': SCENARIO}}, 'campaign'),
    ({'seed': -1}, 'seed'),
    ({'bogus': 1}, 'bogus'),
])
def test_a_bad_tuning_file_is_one_line_naming_the_key(tmp_path, keys, message):
    path = tune_file(tmp_path, **keys)
    with pytest.raises(TuneError) as caught:
        TuneSpec.load(path)
    assert caught.value.key.startswith(message) or message in str(caught.value)
    assert len(str(caught.value).splitlines()) == 1 and 'tune.yaml' in str(caught.value)


def test_the_command_line_says_a_bad_file_in_one_line_and_exits_2(tmp_path, capsys):
    from friction_osc_ros.testing.tune_cli import main
    for keys, message in (({'gains': {'kp': {'range': [0.0, 1.0], 'scale': 'log'}}},
                           'gains.kp.range'),
                          ({'objective': {'minimize': 'nothing.mean'}}, 'objective.minimize'),
                          ({'campaign': {'scenario': SCENARIO}}, 'campaign')):
        assert main([tune_file(tmp_path, **keys), '--out', str(tmp_path / 'out')]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and message in err, err


def test_a_factory_that_refuses_its_arguments_is_exit_2(tmp_path, capsys):
    from friction_osc_ros.testing.tune_cli import main
    path = tune_file(tmp_path, fixed={'target': 0.5, 'period': 0.001, 'nonsense': 1})
    assert main([path, '--out', str(tmp_path / 'out')]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_objectives_count_a_crashed_run_as_the_worst():
    rows = [{'exit_code': 0, 'x.value': 1.0}, {'exit_code': 1, 'x.value': 3.0},
            {'exit_code': 3, 'x.value': math.nan}, {'exit_code': 2, 'x.value': math.nan}]
    assert Objective('minimize', 'x.mean', 'x', 'mean').value(rows, 0.95) == math.inf
    assert Objective('maximize', 'x.max', 'x', 'max').value(rows[:2], 0.95) == 3.0
    assert Objective('maximize', 'pass_rate').value(rows, 0.95) == pytest.approx(1 / 3)
    assert Objective('maximize', 'pass_rate_lower').value(rows, 0.95) < 1 / 3
    assert Objective('minimize', 'x.p95', 'x', 'p95').value(rows[:2], 0.95) == 3.0


def test_the_shipped_tuning_files_load_and_build_their_controller():
    import glob

    from friction_osc_ros.testing.specs import python_controller
    root = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')
    files = glob.glob(os.path.join(root, 'tuning', '*.yaml'))
    assert files
    for path in files:
        spec = TuneSpec.load(path)
        controller = python_controller(spec.controller(spec.gains_at([0.5] * len(spec.gains))))
        assert getattr(controller, 'vectorized', False) is True  # its campaigns batch
