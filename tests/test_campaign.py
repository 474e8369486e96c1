"""Robustness campaigns: the file, the draws, executors, the journal, reproduction, the report."""
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time

from conftest import browser_dom, needs_chromium
import numpy as np
import pytest
from scipy import stats
import yaml

from friction_osc_ros.campaign import Campaign, CampaignError, wilson_interval
from friction_osc_ros.campaign.stats import logistic_boundary, requirement_met, sensitivity
from friction_osc_ros.dynamics import closed_form
from friction_osc_ros.identification.uncertainty import read_uncertainty, uncertainty_yaml
from friction_osc_ros.scenario import closed_form_margin, Scenario
from friction_osc_ros.scenario.overrides import (
    format_assignment,
    parse_assignment,
    with_overrides,
)
from friction_osc_ros.testing import run_campaign, SerialExecutor
from friction_osc_ros.testing.journal import assessment_columns

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PID = 'python:friction_osc_ros.testing.controllers:pid(0.5, 20.0, 10.0, 5.0, 0.001)'
#: A PID position test at a fixed base: whether it settles depends on mu_static and the mass.
SCENARIO = {'name': 'settle', 'plant': {'params': {'base_velocity': 0.0, 'mu_static': 1.0,
                                                   'mu_kinetic': 0.6, 'normal_force': 1.0}},
            'duration': 3.0,
            'sensors': {'position': {'noise': {'type': 'gaussian', 'stddev': 1e-4}}},
            'assessments': [{'kind': 'settles', 'signal': 'x', 'target': 0.5, 'tolerance': 0.02,
                             'by': 2.5, 'hold': 0.3},
                            {'kind': 'max_abs', 'signal': 'force_command', 'limit': 12.0}]}
#: The free plant on a belt: it never sticks iff v0 > v0* = omega mu_k N / k (eq. 14).
BELT = {'name': 'free_belt', 'plant': {'params': {'base_velocity': 0.5, 'mu_static': 1.0,
                                                  'mu_kinetic': 0.6, 'normal_force': 1.0}},
        'duration': 12.0,
        'assessments': [{'kind': 'no_stick_after', 't': 1.0},
                        {'kind': 'stick_fraction', 'after': 4.0, 'below': 0.2}]}

pytestmark = pytest.mark.slow


def campaign_file(tmp_path, name='c.yaml', **keys):
    data = {'scenario': SCENARIO, 'vary': {
        'plant.params.mu_static': {'uniform': [0.7, 1.6]},
        'plant.params.mass': {'normal': {'mean': 1.0, 'stddev': 0.1}, 'bounds': [0.8, 1.2]},
        'sensors.position.noise.stddev': {'grid': [1e-5, 1e-3]}},
        'samples': 8, 'seed': 5, 'require': {'pass_rate': 0.5}}
    data.update(keys)
    data = {k: v for k, v in data.items() if v is not None}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def cli(*args, timeout=600, **kw):
    return subprocess.run([sys.executable, '-m', 'friction_osc_ros.testing.campaign_cli', *args],
                          capture_output=True, text=True, timeout=timeout, **kw)


def without_wall_time(rows):
    return [{k: v for k, v in r.items() if k != 'wall_time'} for r in rows]


def read_table(out):
    import pyarrow.parquet as pq
    return pq.read_table(os.path.join(out, 'runs.parquet')).to_pylist()


# --- the file --------------------------------------------------------------------------------

def test_runs_cross_the_grid_with_the_draws_and_depend_only_on_the_index(tmp_path):
    c = Campaign.load(campaign_file(tmp_path))
    assert c.runs == 16 and c.paths == ('sensors.position.noise.stddev',
                                         'plant.params.mu_static', 'plant.params.mass')
    assert [c.values(i)['sensors.position.noise.stddev'] for i in (0, 7, 8, 15)] == [
        1e-5, 1e-5, 1e-3, 1e-3]
    assert c.values(3)['plant.params.mu_static'] == c.values(11)['plant.params.mu_static']
    again = Campaign.load(campaign_file(tmp_path))
    assert [again.values(i) for i in range(16)] == [c.values(i) for i in range(16)]
    assert [again.seed_of(i) for i in range(16)] == [c.seed_of(i) for i in range(16)]
    assert len({c.seed_of(i) for i in range(16)}) == 16
    other = Campaign.load(campaign_file(tmp_path, seed=6))
    assert other.values(0) != c.values(0) and other.fingerprint() != c.fingerprint()
    fixed = Campaign.load(campaign_file(tmp_path, seeds={'per_run': False}))
    assert {fixed.seed_of(i) for i in range(16)} == {fixed.scenario.seed}
    s = c.scenario_of(9)
    assert s.params.mu_static == c.values(9)['plant.params.mu_static']
    assert s.sensors['position'].noise.stddev == 1e-3


@pytest.mark.parametrize('sampling', ['sobol', 'lhs', 'random'])
def test_draws_follow_their_distributions(tmp_path, sampling):
    c = Campaign.load(campaign_file(tmp_path, samples=512, sampling=sampling, vary={
        'plant.params.mu_static': {'uniform': [0.8, 1.2]},
        'plant.params.mass': {'normal': {'mean': 1.0, 'stddev': 0.1}, 'bounds': [0.9, 1.3]},
        'sensors.position.noise.stddev': {'loguniform': [1e-6, 1e-2]}}))
    d = c.draws
    assert d.shape == (512, 3)
    assert 0.8 <= d[:, 0].min() and d[:, 0].max() <= 1.2
    assert 0.9 <= d[:, 1].min() and d[:, 1].max() <= 1.3
    truncated = stats.truncnorm(-1.0, 3.0, loc=1.0, scale=0.1)
    assert stats.kstest(d[:, 1], truncated.cdf).pvalue > 1e-3
    assert stats.kstest(np.log10(d[:, 2]), stats.uniform(-6, 4).cdf).pvalue > 1e-3
    if sampling == 'lhs':  # one draw in each of the 512 strata of every key
        assert len(np.unique(np.floor((d[:, 0] - 0.8) / 0.4 * 512))) == 512


@pytest.mark.parametrize(('keys', 'message'), [
    ({'vary': {'plant.params.mu_statc': {'uniform': [0.8, 1.2]}}}, 'mu_statc'),
    ({'vary': {'plant.params.mass': {'uniform': [1.2, 0.8]}}}, 'vary.plant.params.mass.uniform'),
    ({'vary': {'plant.params.mass': {'uniform': [1, 2], 'grid': [1]}}}, 'exactly one'),
    ({'vary': {'plant.params.mass': {'normal': {'mean': 1.0}}}}, 'normal.stddev'),
    ({'vary': {'plant..mass': {'grid': [1.0]}}}, 'dotted key path'),
    ({'vary': {'plant.params.mass': {'uniform': [0.5, 2]}}, 'samples': None}, 'samples'),
    ({'samples': 0}, 'samples'), ({'samples': 10 ** 7}, 'at most'),
    ({'sampling': 'halton'}, 'sampling'), ({'require': {}}, 'require.pass_rate'),
    ({'require': {'pass_rate': 1.5}}, 'require.pass_rate'), ({'bogus': 1}, 'bogus'),
    ({'scenario': 'missing.yaml'}, 'scenario'), ({'from_fit': 'missing.yaml'}, 'from_fit'),
    ({'report': {'map': ['plant.params.mass', 'plant.params.mass']}}, 'report.map'),
    ({'seed': -1}, 'seed'),
])
def test_a_bad_campaign_is_one_line_naming_the_key_and_exit_2(tmp_path, keys, message):
    path = campaign_file(tmp_path, **keys)
    with pytest.raises(CampaignError, match=message.replace('.', r'\.')):
        Campaign.load(path)
    run = cli(path, '--quiet', '--out', str(tmp_path / 'out'))
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and 'c.yaml' in lines[0] and message in lines[0], lines


def test_bad_command_lines_are_exit_2(tmp_path):
    path = campaign_file(tmp_path)
    for args in (['--executor', 'threads'], ['--workers', '0'],
                 ['--controller', 'python:math:nan'], ['--report', str(tmp_path / 'no/r.html')]):
        run = cli(path, '--quiet', '--out', str(tmp_path / 'o'), *args)
        assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, (args, run)
    (tmp_path / 'a_file').write_text('')
    run = cli(path, '--quiet', '--out', str(tmp_path / 'a_file'))
    assert run.returncode == 2 and 'cannot write the results' in run.stderr, run.stderr


# --- one definition of a run: overrides, --set, reproduce -------------------------------------

def test_overrides_keep_every_other_key_and_parse_back_exactly(tmp_path):
    s = Scenario.from_dict({**BELT, 'plant': {'params': {'initial_position': 0.3,
                                                         'engine': 'event'}}})
    assert s.source['plant']['params'] == {'initial_position': 0.3, 'engine': 'event'}
    t = with_overrides(s, {'plant.params.mass': 1.25, 'assessments[1].below': 0.5})
    assert (t.initial_position, t.engine, t.params.mass) == (0.3, 'event', 1.25)
    assert t.assessments[1].options['below'] == 0.5
    for value in (1e-05, 0.1 + 0.2, 'event', '1', 3, True, math.pi * 1e300):
        assert parse_assignment(format_assignment('a.b', value)) == ('a.b', value)
    with pytest.raises(ValueError, match='no such list item'):
        with_overrides(s, {'assessments[5].below': 1.0})


def test_friction_osc_test_set_changes_the_run_and_refuses_a_bad_key(tmp_path):
    path = tmp_path / 'belt.yaml'
    path.write_text(yaml.safe_dump(BELT))

    def run(*args):
        return subprocess.run([sys.executable, '-m', 'friction_osc_ros.testing.cli', str(path),
                               *args], capture_output=True, text=True, timeout=300)
    slow, fast = run('--set', 'plant.params.base_velocity=0.3'), run(
        '--set', 'plant.params.base_velocity=0.9')
    assert (slow.returncode, fast.returncode) == (1, 0), (slow.stdout, fast.stdout)
    bad = run('--set', 'plant.params.bogus=1')
    assert bad.returncode == 2 and 'bogus' in bad.stderr and '--set' in bad.stderr
    assert run('--set', 'no_equals').returncode == 2


def test_the_printed_command_reproduces_a_run_alone(tmp_path):
    result = run_campaign(Campaign.load(campaign_file(tmp_path)), PID, SerialExecutor(),
                          out=str(tmp_path / 'out'), failure_reports=1)
    codes = {r['exit_code'] for r in result.rows}
    assert codes == {0, 1}, result.summary()  # the campaign has both verdicts
    for code in (0, 1):
        row = next(r for r in result.rows if r['exit_code'] == code)
        command = result.reproduce_command(row['index'])
        words = shlex.split(command)
        assert words[0] == 'friction_osc_test'
        alone = subprocess.run([sys.executable, '-m', 'friction_osc_ros.testing.cli',
                                *words[1:]], capture_output=True, text=True, timeout=300)
        assert alone.returncode == code, (command, alone.stdout, alone.stderr)
        for a in result.campaign.scenario.assessments:
            value = row[assessment_columns(a.name)[0]]
            assert f'{a.name}: value {value:.6g}' in alone.stdout, alone.stdout
    assert len(result.failure_reports) == 1 and not result.unreproducible
    # the failure report shows the failing run: its index, seed, drawn values, the command
    (index, report), = result.failure_reports.items()
    row, text = result.rows_by_index[index], open(report).read()
    import html as markup
    assert 'id="campaign-run"' in text and f'<code>{row["seed"]}</code>' in text
    assert markup.escape(result.reproduce_command(index)) in text
    mu = row['plant.params.mu_static']
    assert f'<code>{mu!r}</code>' in text and f'mu_static: {mu!r}' in text  # as it ran


# --- executors, the journal, resume ------------------------------------------------------------

def test_rows_are_identical_with_every_executor_and_number_of_workers(tmp_path):
    import concurrent.futures as cf
    import multiprocessing
    campaign = Campaign.load(campaign_file(tmp_path))
    serial = run_campaign(campaign, PID, SerialExecutor(), out=str(tmp_path / 's'))
    rows = without_wall_time(serial.rows)
    assert [r['index'] for r in serial.rows] == list(range(16))
    for workers in (1, 2):
        with cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(
                'spawn')) as pool:
            pooled = run_campaign(campaign, PID, pool, out=str(tmp_path / f'p{workers}'))
        assert without_wall_time(pooled.rows) == rows
    distributed = pytest.importorskip('dask.distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dasked = run_campaign(campaign, PID, client.get_executor(), out=str(tmp_path / 'd'))
    assert without_wall_time(dasked.rows) == rows
    assert without_wall_time(read_table(str(tmp_path / 'd'))) == rows


class Integrating:
    """A stateful controller object: each run must start from a fresh copy."""

    def __init__(self):
        self.integral = 0.0

    def __call__(self, t, x, v):
        self.integral += (0.5 - x) * 0.001
        return 20.0 * (0.5 - x) + 10.0 * self.integral - 5.0 * v


def test_the_command_line_runs_on_a_dask_local_cluster(tmp_path):
    pytest.importorskip('dask.distributed')
    path = campaign_file(tmp_path, samples=2)
    dasked = cli(path, '--controller', PID, '--quiet', '--out', str(tmp_path / 'd'),
                 '--executor', 'dask-local', '--workers', '2', '--failure-reports', '0')
    serial = run_campaign(path, PID, SerialExecutor(), out=str(tmp_path / 's'))
    assert dasked.returncode == serial.exit_code, dasked.stderr
    assert without_wall_time(read_table(str(tmp_path / 'd'))) == without_wall_time(serial.rows)


def test_a_stateful_controller_object_starts_every_run_afresh(tmp_path):
    campaign = Campaign.load(campaign_file(tmp_path, samples=4))
    controller = Integrating()
    first = run_campaign(campaign, controller, SerialExecutor(), out=str(tmp_path / 'a'))
    second = run_campaign(campaign, controller, SerialExecutor(), out=str(tmp_path / 'b'))
    spec = run_campaign(campaign, PID, SerialExecutor(), out=str(tmp_path / 'c'))
    assert controller.integral == 0.0  # the caller's object is not run
    assert without_wall_time(first.rows) == without_wall_time(second.rows)
    strip = [{k: v for k, v in r.items() if k not in ('wall_time',)} for r in spec.rows]
    assert without_wall_time(first.rows) == strip  # the same law as the pid spec


def _campaign_running(path, out, lines, **popen):
    """The campaign CLI on 2 workers, once its journal has `lines` lines (a count, not a time)."""
    proc = subprocess.Popen([sys.executable, '-m', 'friction_osc_ros.testing.campaign_cli', path,
                             '--controller', PID, '--quiet', '--out', str(out), '--workers', '2',
                             '--failure-reports', '0', '--batch', '1'], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, **popen)
    journal = out / 'runs.jsonl'
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not (
            journal.exists() and journal.read_text().count('\n') >= lines):
        time.sleep(0.05)
    return proc, journal


def test_a_campaign_killed_with_sigkill_resumes_to_the_same_table(tmp_path):
    path = campaign_file(tmp_path, samples=16)
    whole = cli(path, '--controller', PID, '--quiet', '--out', str(tmp_path / 'whole'),
                '--workers', '2', '--failure-reports', '0')
    assert whole.returncode in (0, 1), whole.stderr
    out = tmp_path / 'killed'  # (run by run: a batch of 16 journals its 16 rows at once, and
    # the kill must land mid-campaign)
    proc, journal = _campaign_running(path, out, lines=8, start_new_session=True)
    os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its workers
    proc.wait(30)
    done = journal.read_text().count('\n') - 1
    assert 7 <= done < 32, done
    with open(journal, 'a') as f:
        f.write('{"index": 31, "seed": 1, "exit_')  # a line the kill cut short
    again = cli(path, '--controller', PID, '--quiet', '--out', str(out), '--resume',
                '--workers', '2', '--failure-reports', '0')
    assert again.returncode == whole.returncode, again.stderr
    assert without_wall_time(read_table(str(out))) == without_wall_time(
        read_table(str(tmp_path / 'whole')))
    lines = [json.loads(line) for line in journal.read_text().splitlines()[1:]]
    assert sorted(r['index'] for r in lines) == list(range(32))  # no run twice, none lost


def test_an_existing_or_foreign_journal_is_refused(tmp_path):
    path = campaign_file(tmp_path, samples=2)
    out = str(tmp_path / 'out')
    assert cli(path, '--quiet', '--out', out, '--executor', 'serial').returncode in (0, 1)
    again = cli(path, '--quiet', '--out', out, '--executor', 'serial')
    assert again.returncode == 2 and '--resume' in again.stderr
    other = campaign_file(tmp_path, name='d.yaml', samples=2, seed=99)
    foreign = cli(other, '--quiet', '--out', out, '--resume', '--executor', 'serial')
    assert foreign.returncode == 2 and 'another campaign' in foreign.stderr


def test_the_table_is_readable_while_the_campaign_runs(tmp_path):
    import pyarrow.parquet as pq
    seen = []
    out = str(tmp_path / 'out')

    def progress(done, total):
        table = os.path.join(out, 'runs.parquet')
        if os.path.exists(table):
            seen.append(pq.read_table(table).num_rows)
    import friction_osc_ros.testing.journal as module
    interval, module.TABLE_INTERVAL = module.TABLE_INTERVAL, 0.0
    try:
        run_campaign(Campaign.load(campaign_file(tmp_path, samples=3)), PID, SerialExecutor(),
                     out=out, progress=progress)
    finally:
        module.TABLE_INTERVAL = interval
    assert seen == list(range(1, 7))


# --- verdicts ----------------------------------------------------------------------------------

def test_invalid_draws_are_reported_and_not_counted(tmp_path):
    path = campaign_file(tmp_path, samples=16, vary={
        'plant.params.mu_kinetic': {'uniform': [0.5, 1.3]}})  # above mu_static = 1.0: no plant
    result = run_campaign(Campaign.load(path), PID, SerialExecutor(), out=str(tmp_path / 'o'))
    bad = [r for r in result.rows if r['exit_code'] == 2]
    assert bad and all(r['plant.params.mu_kinetic'] > 1.0 for r in bad)
    assert all(r['exit_code'] != 2 for r in result.rows if r['plant.params.mu_kinetic'] < 1.0)
    assert len(result.judged) == 16 - len(bad)
    assert f'{len(bad)} draws were no valid plant' in result.summary()


def test_the_pass_rate_its_interval_and_the_requirement():
    assert wilson_interval(0, 16) == pytest.approx((0.0, 0.19360), abs=1e-5)
    z = stats.norm.ppf(0.975)
    p, n = 0.9, 50
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert wilson_interval(45, 50) == pytest.approx((centre - half, centre + half), rel=1e-9)
    assert requirement_met(95, 100, 0.95) and not requirement_met(94, 100, 0.95)
    assert not requirement_met(95, 100, 0.95, confidence=0.95)  # its lower end is below
    assert not requirement_met(0, 0, 0.0)  # no run passes nothing
    x = np.linspace(0, 1, 50)
    assert sensitivity(x, x > 0.5) > 0.8 and sensitivity(x, x < 0.5) < -0.8
    assert math.isnan(sensitivity(x, np.ones(50)))


def test_the_closed_form_decides_the_free_belt_and_the_simulation_agrees(tmp_path):
    path = tmp_path / 'belt.yaml'
    path.write_text(yaml.safe_dump({'scenario': BELT, 'samples': 32, 'seed': 2, 'vary': {
        'plant.params.base_velocity': {'uniform': [0.2, 1.0]},
        'plant.params.mu_kinetic': {'uniform': [0.3, 0.9]}}, 'require': {'pass_rate': 0.3}}))
    campaign = Campaign.load(str(path))
    result = run_campaign(campaign, None, SerialExecutor(), out=str(tmp_path / 'o'))
    column = assessment_columns(campaign.scenario.assessments[0].name)[3]
    for row in result.rows:
        s = campaign.scenario_of(row['index'])
        margin, _ = closed_form_margin(s.assessments[0], s)
        critical = closed_form.critical_base_velocity(s.params, 0.0, 0.0)
        assert margin == pytest.approx(s.params.base_velocity - critical)
        assert critical == pytest.approx(s.params.omega * s.params.kinetic_deflection)
        if abs(margin) > 0.02:  # away from the boundary the verdict is the closed form's
            assert row[column] is (margin > 0), row
    assert 0 < result.passed < 32
    boundary = logistic_boundary(*(np.array([r[k] for r in result.rows]) for k in (
        'plant.params.base_velocity', 'plant.params.mu_kinetic')), np.array(
        [r['exit_code'] == 0 for r in result.rows]))
    assert boundary is not None
    assert boundary(np.array([0.9]), np.array([0.4]))[0] > 0.5 > boundary(
        np.array([0.3]), np.array([0.8]))[0]


def test_junit_has_a_case_per_run_and_the_requirement(tmp_path):
    import xml.etree.ElementTree as ET
    path = campaign_file(tmp_path, require={'pass_rate': 0.99})
    junit = tmp_path / 'c.xml'
    run = cli(path, '--controller', PID, '--quiet', '--out', str(tmp_path / 'o'),
              '--executor', 'serial', '--junit', str(junit), '--failure-reports', '0')
    assert run.returncode == 1, run.stderr
    suite = ET.parse(junit).getroot().find('testsuite')
    cases = suite.findall('testcase')
    assert len(cases) == 17 and cases[-1].get('name') == 'requirement'
    assert cases[-1].find('failure') is not None
    failed = sum(c.find('failure') is not None for c in cases[:-1])
    table = read_table(str(tmp_path / 'o'))
    assert failed == sum(r['exit_code'] == 1 for r in table) > 0
    assert int(suite.get('failures')) == failed + 1


def test_friction_plant_campaign_asserts_the_requirement(pytester):
    pytester.makepyfile(test_rig=f"""
        import pytest
        SCENARIO = {SCENARIO!r}
        CAMPAIGN = {{'scenario': SCENARIO, 'samples': 4, 'seed': 5,
                     'vary': {{'plant.params.mu_static': {{'uniform': [0.7, 1.6]}}}}}}

        def test_met(friction_plant):
            result = friction_plant.campaign({{**CAMPAIGN, 'require': {{'pass_rate': 0.0}}}},
                                             {PID!r})
            assert result.met and len(result.rows) == 4

        def test_not_met(friction_plant):
            friction_plant.campaign({{**CAMPAIGN, 'require': {{'pass_rate': 1.0}}}}, {PID!r})
    """)
    outcome = pytester.runpytest_subprocess('-q', '-p', 'no:cacheprovider')
    outcome.assert_outcomes(passed=1, failed=1)
    assert 'requirement NOT met' in outcome.stdout.str()


def test_the_fit_covariance_round_trips_into_draws(tmp_path):
    names = ('mu_static', 'mu_kinetic', 'delay')
    sd = {'mu_static': 0.02, 'mu_kinetic': 0.01, 'delay': math.inf}
    rho = np.array([[1.0, 0.6, 0.0], [0.6, 1.0, 0.0], [0.0, 0.0, 1.0]])
    fitted = tmp_path / 'fitted.yaml'
    fitted.write_text('/**:\n  ros__parameters:\n    mass: 1.0\n' + uncertainty_yaml(
        names, {'mu_static': 1.0, 'mu_kinetic': 0.6, 'delay': 0.0}, rho, sd))
    fit = read_uncertainty(str(fitted))
    assert fit.names == ('mu_static', 'mu_kinetic')  # delay: not pinned, not drawn
    np.testing.assert_allclose(fit.covariance, [[4e-4, 1.2e-4], [1.2e-4, 1e-4]], rtol=1e-12)
    path = campaign_file(tmp_path, vary=None, from_fit='fitted.yaml', samples=4096)
    c = Campaign.load(path)
    assert c.paths == ('plant.params.mu_static', 'plant.params.mu_kinetic')
    np.testing.assert_allclose(c.draws.mean(axis=0), [1.0, 0.6], atol=2e-3)
    np.testing.assert_allclose(np.cov(c.draws.T), fit.covariance, rtol=0.08, atol=1e-6)
    twice = campaign_file(tmp_path, from_fit='fitted.yaml', vary={
        'plant.params.mu_static': {'uniform': [0.9, 1.1]}})
    with pytest.raises(CampaignError, match='once only'):
        Campaign.load(twice)


def test_from_fit_keeps_the_fitted_delay_and_scales_the_covariance(tmp_path):
    """The fitted delay is drawn by default (a fit's lag is part of the rig), never below 0;
    `scale` multiplies the covariance (a fit's errors judged too small by the engineer)."""
    names = ('mu_static', 'delay')
    fitted = tmp_path / 'fitted.yaml'
    fitted.write_text('/**:\n  ros__parameters:\n    mass: 1.0\n' + uncertainty_yaml(
        names, {'mu_static': 1.0, 'delay': 0.002}, np.eye(2),
        {'mu_static': 0.02, 'delay': 0.002}))
    c = Campaign.load(campaign_file(tmp_path, vary=None, from_fit='fitted.yaml', samples=4096))
    assert c.paths == ('plant.params.mu_static', 'actuator.force.delay')
    delays = c.draws[:, 1]
    assert delays.min() == 0.0 and np.mean(delays == 0.0) == pytest.approx(0.16, abs=0.02)
    np.testing.assert_allclose(np.std(c.draws[:, 0]), 0.02, rtol=0.05)
    scaled = Campaign.load(campaign_file(tmp_path, vary=None, samples=4096, from_fit={
        'file': 'fitted.yaml', 'parameters': ['mu_static'], 'scale': 4.0}))
    assert scaled.paths == ('plant.params.mu_static',)
    np.testing.assert_allclose(np.std(scaled.draws[:, 0]), 0.04, rtol=0.05)
    for bad in (0.0, -1.0, math.inf, 'big'):
        with pytest.raises(CampaignError, match='from_fit.scale'):
            Campaign.load(campaign_file(tmp_path, vary=None, from_fit={
                'file': 'fitted.yaml', 'scale': bad}))



@needs_chromium
def test_the_report_opens_in_a_headless_browser_and_maps_the_boundary(tmp_path):
    path = tmp_path / 'belt.yaml'
    path.write_text(yaml.safe_dump({'name': 'belt', 'scenario': BELT, 'samples': 32, 'seed': 2,
                                    'vary': {'plant.params.base_velocity': {'uniform': [0.2, 1.0]},
                                             'plant.params.mu_kinetic': {'uniform': [0.3, 0.9]},
                                             'plant.params.mass': {'uniform': [0.9, 1.1]}},
                                    'require': {'pass_rate': 0.9}}))
    report = tmp_path / 'report.html'
    run = cli(str(path), '--quiet', '--out', str(tmp_path / 'o'), '--workers', '2',
              '--report', str(report), '--failure-reports', '2')
    assert run.returncode == 1, run.stderr
    text = report.read_text()
    assert 'http' not in text.split('<body>')[1].split('<pre>')[0]  # self-contained
    dom = browser_dom(report)
    figures = text.count('<img ')
    assert figures == 3 and f'data-figures="{figures}"' in dom.stdout, dom.stderr[-2000:]
    assert 'belt: REQUIREMENT NOT MET' in dom.stdout
    table = read_table(str(tmp_path / 'o'))
    passed = sum(r['exit_code'] == 0 for r in table)
    low, _ = wilson_interval(passed, 32)
    assert f'data-passed="{passed}" data-runs="32" data-low="{low:.9g}"' in dom.stdout
    # The map's axes: the two keys that decide (not the mass), with the closed form drawn.
    assert ('pass/fail map over plant.params.base_velocity and plant.params.mu_kinetic'
            in dom.stdout) and 'eq. 14: v0 = v0*' in dom.stdout
    assert dom.stdout.count('>report</a>') == 2
    for link in ('failures/run-',):
        assert link in text


def test_the_shipped_campaigns_load_and_the_belt_one_meets_eq_14(tmp_path):
    folder = os.path.join(ROOT, 'config', 'campaigns')
    for name in os.listdir(folder):
        Campaign.load(os.path.join(folder, name))
    belt = Campaign.load(os.path.join(folder, 'belt_stick_boundary.yaml'))
    result = run_campaign(belt, None, out=str(tmp_path / 'belt'), workers=2, failure_reports=0)
    # Eq. 14: the mass never sticks iff v0 > mu_k N / k (omega = 1): half of the box.
    low, high = result.interval()
    assert low < 0.5 < high and result.met, result.summary()


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_a_dask_scheduler_address_runs_the_campaign_on_its_workers(tmp_path):
    pytest.importorskip('dask.distributed')
    port = _free_port()
    dask = os.path.join(os.path.dirname(sys.executable), 'dask')
    procs = [subprocess.Popen([dask, 'scheduler', '--port', str(port), '--no-dashboard'],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    try:
        procs.append(subprocess.Popen([dask, 'worker', f'tcp://127.0.0.1:{port}', '--nworkers',
                                       '2', '--nthreads', '1', '--no-dashboard'],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True))
        path = campaign_file(tmp_path, samples=4)
        remote = cli(path, '--controller', PID, '--quiet', '--out', str(tmp_path / 'tcp'),
                     '--executor', f'tcp://127.0.0.1:{port}', '--failure-reports', '0')
        local = cli(path, '--controller', PID, '--quiet', '--out', str(tmp_path / 'serial'),
                    '--executor', 'serial', '--failure-reports', '0')
        assert remote.returncode == local.returncode in (0, 1), remote.stderr
        assert without_wall_time(read_table(str(tmp_path / 'tcp'))) == without_wall_time(
            read_table(str(tmp_path / 'serial')))
    finally:
        for proc in procs:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(30)
    gone = cli(path, '--quiet', '--out', str(tmp_path / 'gone'), '--executor',
               f'tcp://127.0.0.1:{port}')
    assert gone.returncode == 2 and 'no dask scheduler' in gone.stderr


def test_the_runs_whose_worker_dies_are_rows_and_the_rest_are_the_clean_runs(tmp_path):
    flag = tmp_path / 'crash'
    flag.write_text('')
    module = tmp_path / 'crashing.py'
    module.write_text(
        'import os, signal\n'
        'def make(flag):\n'
        '    def control(t, x, v):\n'
        '        if t > 0.5 and x > 0.3 and os.path.exists(flag):\n'
        '            os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer does\n'
        '        return 20.0 * (0.5 - x) - 5.0 * v\n'
        '    return control\n')
    spec = f'python:{module}:make({str(flag)!r})'
    path = campaign_file(tmp_path, samples=4)
    out = str(tmp_path / 'out')
    died = cli(path, '--controller', spec, '--quiet', '--out', out, '--workers', '2',
               '--failure-reports', '0', '--report', str(tmp_path / 'died.html'))
    assert died.returncode in (0, 1), (died.stdout, died.stderr)
    rows = read_table(out)
    assert [r['index'] for r in rows] == list(range(8))  # every run journaled once
    dead = [r for r in rows if r['exit_code'] == 3]
    assert dead and all('its worker died: signal 9' in r['message'] for r in dead), [
        r['message'] for r in dead]
    flag.unlink()
    clean = cli(path, '--controller', spec, '--quiet', '--out', str(tmp_path / 'clean'),
                '--executor', 'serial', '--failure-reports', '0')
    assert clean.returncode in (0, 1), clean.stderr
    alive = {r['index'] for r in rows if r['exit_code'] != 3}
    assert without_wall_time([r for r in rows if r['index'] in alive]) == without_wall_time(
        [r for r in read_table(str(tmp_path / 'clean')) if r['index'] in alive])


def test_the_issues_example_campaign_loads_as_written(tmp_path, monkeypatch):
    # The scenario path is relative to the working folder here (not to the campaign file), and
    # a noise stddev varied on a scenario without sensors makes that noise gaussian.
    path = tmp_path / 'campaign.yaml'
    path.write_text("""
scenario: config/scenarios/pid_hunting.yaml
vary:
  plant.params.mu_static:  {uniform: [0.8, 1.2]}
  plant.params.mass:       {normal: {mean: 1.0, stddev: 0.05}, bounds: [0.8, 1.2]}
  sensors.position.noise.stddev: {grid: [1.0e-5, 1.0e-4, 1.0e-3]}
samples: 500
sampling: sobol
seeds: {per_run: true}
seed: 7
require: {pass_rate: 0.95}
""")
    monkeypatch.chdir(ROOT)
    c = Campaign.load(str(path))
    assert c.runs == 1500 and c.pass_rate == 0.95
    noise = c.scenario_of(1499).sensors['position'].noise
    assert (noise.type, noise.stddev) == ('gaussian', 1e-3)
    assert 0.8 <= c.values(3)['plant.params.mass'] <= 1.2


def _journal_lines(out):
    with open(os.path.join(out, 'runs.jsonl')) as f:
        return [json.loads(line) for line in f]


def _rewrite(out, header, rows, tail=''):
    with open(os.path.join(out, 'runs.jsonl'), 'w') as f:
        f.write(json.dumps(header) + '\n')
        for row in rows:
            f.write((row if isinstance(row, str) else json.dumps(row)) + '\n')
        f.write(tail)


def test_resume_trusts_no_row_that_is_not_the_campaigns(tmp_path):
    """A foreign row, a failure journaled as a pass, wrong types: dropped and run again."""
    path = campaign_file(tmp_path, samples=3)
    out = str(tmp_path / 'out')
    first = run_campaign(Campaign.load(path), PID, SerialExecutor(), out=out, failure_reports=0)
    header, *rows = _journal_lines(out)
    failing = next(r for r in rows if r['exit_code'] == 1)
    forged = dict(failing, exit_code=0)  # a failure journaled again as a pass...
    forged[next(k for k in forged if k.endswith('.passed'))] = True
    forged['seed'] = failing['seed'] + 1  # ...with another seed
    foreign = dict(rows[1], **{'plant.params.mu_static': 0.123})  # another campaign's values
    hostile = [forged, foreign, {**rows[2], 'index': 2.0}, {**rows[3], 'index': 'x'},
               {**rows[4], 'index': True}, {**rows[5], 'exit_code': 'banana'}, {'index': 4},
               '[1, 2]', '"text"']
    _rewrite(out, header, hostile)
    again = run_campaign(Campaign.load(path), PID, SerialExecutor(), out=out, resume=True,
                         failure_reports=0)
    assert without_wall_time(again.rows) == without_wall_time(first.rows)
    assert again.passed == first.passed
    assert any('journaled row(s) were no run of this campaign' in n for n in again.notes)
    # the same index twice with different content is refused
    _rewrite(out, header, [rows[0], dict(rows[0], message='other')])
    with pytest.raises(CampaignError, match='twice with different results'):
        run_campaign(Campaign.load(path), PID, SerialExecutor(), out=out, resume=True)
    _rewrite(out, [1, 2], [])  # a header that is no mapping
    with pytest.raises(CampaignError, match='not a campaign journal'):
        run_campaign(Campaign.load(path), PID, SerialExecutor(), out=out, resume=True)


class DiesStartingAt:
    """A controller whose worker dies (segfault or os._exit(7)) on the plant that starts at x0."""

    def __init__(self, x0, how):
        self.x0, self.how = x0, how

    def __call__(self, t, x, v):
        if t == 0.0 and abs(x - self.x0) < 0.01:
            if self.how == 'segfault':
                os.kill(os.getpid(), signal.SIGSEGV)
            os._exit(7)
        return 0.0


def _start_grid(tmp_path, starts):
    return {'scenario': str(tmp_path / 's.yaml'),
            'vary': {'plant.params.initial_position': {'grid': starts}},
            'require': {'pass_rate': 0.5}}


def _short_scenario(tmp_path, duration=1.0):
    (tmp_path / 's.yaml').write_text(yaml.safe_dump({
        'plant': {'preset': 'moving_base_coulomb'}, 'duration': duration,
        'assessments': [{'kind': 'max_abs', 'signal': 'x', 'limit': 100.0}]}))


@pytest.mark.parametrize('how, said', [('segfault', 'signal 11'),  # the worker dies
                                       ('exit', 'SystemExit')])  # os._exit: fails its run
def test_a_run_that_kills_its_worker_is_its_row_and_the_campaign_goes_on(tmp_path, how, said):
    from friction_osc_ros.testing.pool import RenewingPool
    _short_scenario(tmp_path)
    pool = RenewingPool(2)
    try:
        result = run_campaign(_start_grid(tmp_path, [0.0, 0.1, 0.5, 0.2, 0.3]),
                              DiesStartingAt(0.5, how), pool, out=str(tmp_path / 'out'),
                              failure_reports=0)
    finally:
        pool.shutdown()
    codes = [row['exit_code'] for row in result.rows]
    assert codes == [0, 0, 3, 0, 0] and result.complete, result.rows
    assert said in result.rows[2]['message'], result.rows[2]['message']
    assert result.exit_code == 0


class Leaks:
    """A controller that keeps 1 MB more every call."""

    def __init__(self):
        self.kept = []

    def __call__(self, t, x, v):
        self.kept.append(bytearray(1 << 20))
        return 0.0


def test_a_worker_that_outgrows_its_memory_limit_is_its_runs_row(tmp_path):
    from friction_osc_ros.testing.pool import RenewingPool
    _short_scenario(tmp_path, duration=5.0)
    pool = RenewingPool(1)
    try:
        result = run_campaign(_start_grid(tmp_path, [0.0]), Leaks(), pool,
                              out=str(tmp_path / 'out'), failure_reports=0,
                              worker_memory=1 << 30)
    finally:
        pool.shutdown()
    assert result.rows[0]['exit_code'] == 3
    assert 'grew past its memory limit of 1 GiB' in result.rows[0]['message']


def _children(pid):
    found = set()
    for task in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{task}/children') as f:
                found.update(int(c) for c in f.read().split())
        except OSError:
            pass
    return found


def test_workers_end_when_the_campaign_is_killed(tmp_path):
    proc, _ = _campaign_running(campaign_file(tmp_path, samples=16), tmp_path / 'out', lines=3)
    children = _children(proc.pid)
    assert children, 'no workers seen'
    proc.kill()  # the campaign alone: its workers must follow
    proc.wait(30)
    alive = set(children)
    deadline = time.monotonic() + 30
    while alive and time.monotonic() < deadline:
        alive = {c for c in alive if os.path.exists(f'/proc/{c}')
                 and open(f'/proc/{c}/stat').read().split()[2] != 'Z'}
        time.sleep(0.1)
    assert not alive, f'workers {alive} outlived their campaign'


def test_a_scheduler_address_that_is_no_scheduler_is_exit_2_within_a_bound(tmp_path, capsys,
                                                                            monkeypatch):
    import http.server
    import socket
    import threading

    from friction_osc_ros.testing import campaign_cli
    monkeypatch.setattr(campaign_cli, 'SCHEDULER_TIMEOUT', 2.0)
    silent = socket.socket()
    silent.bind(('127.0.0.1', 0))
    silent.listen(8)  # accepts (the kernel does) and never answers
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):  # (the refused handshakes: not the test's output)
            pass

    web = http.server.ThreadingHTTPServer(('127.0.0.1', 0), Quiet)
    threading.Thread(target=web.serve_forever, daemon=True).start()
    try:
        for port in (silent.getsockname()[1], web.server_address[1]):
            started = time.monotonic()
            code = campaign_cli.main([campaign_file(tmp_path), '--controller', PID, '--quiet',
                                      '--executor', f'tcp://127.0.0.1:{port}',
                                      '--out', str(tmp_path / f'out{port}')])
            err = capsys.readouterr().err.strip().splitlines()
            assert code == 2 and len(err) == 1 and 'no dask scheduler' in err[0], err
            assert time.monotonic() - started < 30.0
    finally:
        silent.close()
        web.shutdown()


def test_after_a_full_disk_the_summary_says_what_was_written(tmp_path, monkeypatch):
    import errno

    import friction_osc_ros.testing.journal as journal
    path = campaign_file(tmp_path, samples=2)
    out = str(tmp_path / 'out')
    real = journal.write_table

    def full(rows, campaign, table):
        if len(rows) > 2:
            raise OSError(errno.ENOSPC, 'No space left on device')
        real(rows, campaign, table)

    monkeypatch.setattr(journal, 'TABLE_INTERVAL', 0.0)
    monkeypatch.setattr(journal, 'write_table', full)
    result = run_campaign(Campaign.load(path), PID, SerialExecutor(), out=out, failure_reports=0)
    assert result.exit_code == 3 and 'No space left' in result.summary()
    assert 'holds only 2 of the' in result.summary() and 'runs.jsonl holds all' in \
        result.summary()
    monkeypatch.setattr(journal, 'write_table', real)
    again = run_campaign(Campaign.load(path), PID, SerialExecutor(), out=out, resume=True,
                         failure_reports=0)
    assert again.exit_code in (0, 1) and len(read_table(out)) == 4
    assert f'table: {os.path.join(out, "runs.parquet")}\n' in again.summary() + '\n'


def test_an_isolated_rerun_has_a_deadline():
    from friction_osc_ros.testing.pool import RenewingPool, WorkerDeathError
    pool = RenewingPool(1)
    started = time.monotonic()
    try:
        with pytest.raises(WorkerDeathError, match='did not answer within 2 s'):
            pool.isolated(time.sleep, 600, timeout=2.0)
    finally:
        pool.shutdown()
    assert time.monotonic() - started < 120.0
