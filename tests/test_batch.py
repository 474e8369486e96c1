"""The batched stepper: N variants in one compiled call a step give each variant's single run.

Held bit for bit against `run_scenario` (every signal, every assessment value), through the
realism models, the controller forms, failures of one plant, the fallback engines, and the
campaign's table with and without `--batch`.
"""
import copy
import glob
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from friction_osc_ros.campaign import Campaign
from friction_osc_ros.dynamics import make_engine, OscillatorParams
from friction_osc_ros.dynamics.batch_kernel import PlantBatch
from friction_osc_ros.scenario import Scenario
from friction_osc_ros.testing import controllers, run_campaign, run_scenario, SerialExecutor
from friction_osc_ros.testing.batch_run import run_batch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PID = 'python:friction_osc_ros.testing.controllers:pid(0.5, 20.0, 10.0, 5.0, 0.001)'
BASE = {'name': 'batch', 'plant': {'params': {'base_velocity': 0.0, 'mu_static': 1.0,
                                              'mu_kinetic': 0.6, 'normal_force': 1.0}},
        'duration': 2.0,
        'assessments': [{'kind': 'settles', 'signal': 'x', 'target': 0.5, 'tolerance': 0.02,
                         'by': 1.5, 'hold': 0.3},
                        {'kind': 'max_abs', 'signal': 'force_command', 'limit': 12.0},
                        {'kind': 'stick_fraction', 'after': 0.5, 'below': 0.9}]}


def scenario(**keys) -> Scenario:
    data = yaml.safe_load(yaml.safe_dump(BASE))
    for path, value in keys.items():
        node = data
        *parents, last = path.split('.')
        for name in parents:
            node = node.setdefault(name, {})
        node[last] = value
    return Scenario.from_dict(data)


def assert_same(batched, single):
    """Every signal bit for bit, the exit code, message and every assessment value."""
    assert batched.exit_code == single.exit_code
    assert batched.message == single.message
    assert set(batched.signals) == set(single.signals)
    for name, values in single.signals.items():
        np.testing.assert_array_equal(batched.signals[name], values, err_msg=name)
    for a, b in zip(batched.assessments, single.assessments, strict=True):
        assert (a.value == b.value or (math.isnan(a.value) and math.isnan(b.value))), a.name
        assert a.passed == b.passed and a.message == b.message


def both_ways(scenarios, controller, seeds=None, **options):
    seeds = list(range(1, len(scenarios) + 1)) if seeds is None else seeds
    batched = run_batch(scenarios, controller, seeds, **options)
    for result, s, seed in zip(batched, scenarios, seeds, strict=True):
        single = controller if isinstance(controller, str) else copy.deepcopy(controller)
        assert_same(result, run_scenario(s, single, seed=seed))  # (a fresh object each run)
    return batched


#: Sensor and actuator realism, one variant each (a dynamic bias runs the scalar sensor).
REALISM = [
    {},
    {'sensors.position': {'noise': {'type': 'gaussian', 'stddev': 2e-4, 'bias_mean': 1e-3,
                                    'bias_stddev': 5e-4}}},
    {'sensors.position': {'noise': {'type': 'gaussian_quantized', 'stddev': 1e-4,
                                    'precision': 1e-3}},
     'sensors.velocity': {'noise': {'type': 'gaussian', 'stddev': 1e-3}}},
    {'sensors.position': {'dropout': 0.2}, 'sensors.velocity': {'dropout': 0.1}},
    {'sensors.position': {'delay': 0.003, 'dropout': 0.1}, 'sensors.velocity': {'delay': 0.0025}},
    {'sensors.position': {'noise': {'type': 'gaussian', 'stddev': 1e-4,
                                    'dynamic_bias_stddev': 1e-3,
                                    'dynamic_bias_correlation_time': 0.2}}},
    {'actuator.force': {'delay': 0.004, 'deadband': 0.05, 'min': -6.0, 'max': 6.0,
                        'rate_limit': 400.0, 'time_constant': 0.01}},
    {'actuator.force': {'max': 4.0, 'time_constant': 0.02}, 'controller.period': 0.002},
]


@pytest.mark.parametrize('controller', [PID, controllers.damping(0.5), 'none'],
                         ids=['pid-spec', 'damping-object', 'none'])
def test_each_variant_is_its_single_run_through_every_realism_model(controller):
    grid = [scenario(**keys) for keys in REALISM if 'controller.period' not in keys]
    both_ways(grid, controller)


def test_a_batch_of_another_controller_period_and_the_stateful_pid_per_plant():
    # dropout asks a different subset of plants each period: each keeps its own integral
    runs = [scenario(**{'controller.period': 0.002, 'sensors.position': {'dropout': p}})
            for p in (0.0, 0.3, 0.6)] + [scenario(**REALISM[-1])]
    both_ways(runs, 'python:friction_osc_ros.testing.controllers:pid(0.5, 20.0, 10.0, 5.0, '
                    '0.002)')


def test_the_friction_compensating_pid_follows_a_reference_in_a_batch():
    runs = [scenario(**{'plant.params.mu_static': mu, 'inputs.reference_position': [
        {'at': 0.0, 'value': 0.0}, {'at': 0.2, 'ramp_to': 0.4, 'over': 0.8}],
        'inputs.base_velocity': [{'at': 0.0, 'value': 0.0}, {'at': 1.0, 'value': 0.05}]})
        for mu in (0.7, 1.0, 1.3)]
    both_ways(runs, controllers.pid_coulomb(20.0, 10.0, 5.0, 0.001, 0.6))


def test_other_engines_breakpoints_off_the_grid_and_parameter_changes_run_their_own_plant():
    runs = [scenario(),
            scenario(**{'plant.params.engine': 'event'}),
            scenario(**{'plant.params.friction_law': 'lugre', 'plant.params.mu_kinetic': 0.6}),
            scenario(**{'inputs.disturbance_force': [{'at': 0.0, 'value': 0.0},
                                                     {'at': 0.5005, 'value': 0.3}]}),
            scenario(**{'inputs.parameters': [{'at': 1.0, 'set': {'mu_kinetic': 0.4}}]})]
    both_ways(runs, PID)


class NanWhenBehind(controllers.PID):
    """The PID, answering NaN for a plant behind x = -0.1 (to fail that run alone)."""

    def __call__(self, t, x, v, obs=None):
        force = super().__call__(t, x, v, obs)
        return np.where(x < -0.1, math.nan, force) if isinstance(x, np.ndarray) else (
            math.nan if x < -0.1 else force)


class RaisesWhenBehind(controllers.PID):
    """The PID, raising for a plant behind x = -0.1 (a batch cannot say which: run by run)."""

    def __call__(self, t, x, v, obs=None):
        if np.any(np.asarray(x) < -0.1):
            raise RuntimeError('too far behind')
        return super().__call__(t, x, v, obs)


def far(mu, x0=0.0):
    return scenario(**{'plant.params.mu_static': mu, 'plant.params.initial_position': x0})


def test_a_non_finite_force_fails_its_run_alone_and_a_raise_is_run_by_run():
    runs = [far(0.7), far(1.0, -0.3), far(1.6)]
    results = both_ways(runs, NanWhenBehind(0.5, 20.0, 10.0, 5.0, 0.001))
    assert [r.exit_code for r in results] == [results[0].exit_code, 3, results[2].exit_code]
    assert 3 not in (results[0].exit_code, results[2].exit_code)
    assert 'non-finite force nan' in results[1].message
    raised = both_ways(runs, RaisesWhenBehind(0.5, 20.0, 10.0, 5.0, 0.001))
    assert raised[1].exit_code == 3 and 'too far behind' in raised[1].message


def scalar_pd(t, x, v):
    return 20.0 * (0.5 - x) - 5.0 * v


def test_a_scalar_callable_runs_per_plant_in_a_batch():
    both_ways([far(0.7), far(1.2), scenario(**REALISM[3])], scalar_pd)


def test_a_plant_failure_ends_its_variant_only():
    # a force far beyond what the step resolves: the kernel fails; the others go on
    class Kick(controllers.PID):
        def __call__(self, t, x, v, obs=None):
            force = super().__call__(t, x, v, obs)
            return np.where(obs.plants == 0, 1.7e308, force) if isinstance(x, np.ndarray) else (
                force)
    runs = [far(1.0), far(1.0)]
    batched = run_batch(runs, Kick(0.5, 20.0, 10.0, 5.0, 0.001), [1, 2])
    assert batched[0].exit_code == 3 and batched[1].exit_code != 3
    assert 'the plant failed at t = 0 s' in batched[0].message
    assert_same(batched[0], run_scenario(runs[0], lambda t, x, v: 1.7e308, seed=1))
    assert_same(batched[1], run_scenario(runs[1], PID, seed=2))


def test_the_plant_batch_is_each_engine_bit_for_bit():
    params = [OscillatorParams(base_velocity=0.3 * i, mu_static=1.0 + 0.1 * i, mu_kinetic=0.6,
                               friction_law=law)
              for i, law in enumerate(('coulomb', 'exponential', 'stribeck', 'coulomb'))]
    singles = [make_engine(p) for p in params]
    batch = PlantBatch([make_engine(p) for p in params])
    alive = np.ones(len(params), dtype=bool)
    for k in range(2000):
        forces = np.array([2.0 * math.sin(0.01 * k + i) for i in range(len(params))])
        belts = np.array([p.base_velocity for p in params])
        batch.step(alive, (k + 1) * 1e-3, belts, forces)
        for e, f, b in zip(singles, forces, belts, strict=True):
            e.advance_to((k + 1) * 1e-3, base_velocity=b, external_force=f, samples=False)
    assert batch.x.tolist() == [e.x for e in singles]
    assert batch.v.tolist() == [e.v for e in singles]
    assert batch.stick.tolist() == [e.stick for e in singles]


#: The controller each shipped campaign is run against (its file's header names it).
SHIPPED = {'belt_stick_boundary': 'none',
           'pid_hunting_robustness': 'python:friction_osc_ros.testing.controllers:'
                                     'pid(0.8, 3.0, 4.0, 6.0, 0.001)',
           'positioning_robustness': 'python:friction_osc_ros.testing.controllers:'
                                     'pid_coulomb(20.0, 5.0, 6.0, 0.001, 0.6)'}


def read_table(out):
    import pyarrow.parquet as pq
    return pq.read_table(os.path.join(out, 'runs.parquet')).to_pylist()


def without_wall_time(rows):
    return [{k: v for k, v in row.items() if k != 'wall_time'} for row in rows]


def same_rows(a, b):
    assert len(a) == len(b)
    for x, y in zip(without_wall_time(a), without_wall_time(b), strict=True):
        assert x.keys() == y.keys()
        for key in x:
            same = x[key] == y[key] or (isinstance(x[key], float) and math.isnan(x[key])
                                        and math.isnan(y[key]))
            assert same, (x['index'], key, x[key], y[key])


@pytest.mark.slow
@pytest.mark.parametrize('path', sorted(glob.glob(os.path.join(ROOT, 'config', 'campaigns',
                                                               '*.yaml'))))
def test_every_shipped_campaign_gives_the_same_table_batched_and_run_by_run(path, tmp_path):
    campaign = Campaign.load(path)
    data = yaml.safe_load(open(path))
    data['samples'] = 2  # (the shipped draws' law, fewer of them: CI time)
    data['scenario'] = campaign.scenario.portable_source()
    small = Campaign.from_dict(data, path)
    controller = SHIPPED[campaign.name]
    one = run_campaign(small, controller, SerialExecutor(), out=str(tmp_path / 'one'), batch=1,
                       failure_reports=0)
    many = run_campaign(small, controller, SerialExecutor(), out=str(tmp_path / 'many'),
                        batch=4, failure_reports=0)
    assert one.complete and many.complete
    same_rows(one.rows, many.rows)
    assert one.exit_code == many.exit_code


@pytest.mark.slow
def test_the_command_line_batches_refuses_a_bad_batch_and_resumes_a_batched_campaign(tmp_path,
                                                                                     capsys):
    data = {'scenario': BASE, 'samples': 6, 'seed': 3, 'require': {'pass_rate': 0.1},
            'vary': {'plant.params.mu_static': {'uniform': [0.7, 1.6]},
                     'sensors.position.noise.stddev': {'grid': [1e-5, 1e-3]}}}
    path = tmp_path / 'c.yaml'
    path.write_text(yaml.safe_dump(data))

    def cli(*args):
        return subprocess.run([sys.executable, '-m', 'friction_osc_ros.testing.campaign_cli',
                               str(path), '--quiet', '--controller', PID, *args],
                              capture_output=True, text=True, timeout=600)
    from friction_osc_ros.testing.campaign_cli import main
    for argv, needle in (([PID, '--batch', '0'], '--batch'), ([PID, '--batch', '-3'], '--batch'),
                         (['ros2 run x y', '--batch', '4'], 'never batches')):
        assert main([str(path), '--quiet', '--out', str(tmp_path / 'bad'),
                     '--controller', *argv]) == 2
        assert needle in capsys.readouterr().err
    serial = cli('--batch', '1', '--executor', 'serial', '--out', str(tmp_path / 'one'))
    batched = cli('--batch', '5', '--executor', 'dask-local', '--workers', '2', '--out',
                  str(tmp_path / 'many'))  # each batch one task on any executor
    assert serial.returncode == batched.returncode, (serial.stderr, batched.stderr)
    one, many = read_table(tmp_path / 'one'), read_table(tmp_path / 'many')
    same_rows(one, many)
    # a journal cut short resumes to the same table, batched on the process pool
    journal = tmp_path / 'many' / 'runs.jsonl'
    lines = journal.read_text().splitlines()
    journal.write_text('\n'.join(lines[:5]) + '\n')
    (tmp_path / 'many' / 'runs.parquet').unlink()
    again = cli('--batch', '5', '--workers', '2', '--resume', '--out', str(tmp_path / 'many'))
    assert again.returncode == serial.returncode, again.stderr
    same_rows(one, read_table(tmp_path / 'many'))


def test_one_variant_on_the_array_stepper_and_the_threaded_kernel_are_the_single_run():
    runs = [scenario(**REALISM[4])]
    both_ways(runs, PID, scalar_below=1)  # (run_batch of one runs the scalar stepper)
    both_ways([scenario(**keys) for keys in REALISM[:4]], PID, parallel=True)
