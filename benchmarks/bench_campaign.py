"""Campaigns: the machinery's cost over run_scenario in a plain loop, parallel efficiency of the
process pool and of a dask LocalCluster (2 workers against 1, pools started beforehand),
BENCH_CAMPAIGN_RUNS (1000) runs of a 10 s scenario with an in-process Python controller on 2
workers: wall time beside its target and the peak memory per worker; and the batched stepper:
the same 1000 runs batched against run by run (same rows), 10x the runs batched (time and
memory), and one run through the batched stepper (N = 1) against run_scenario."""
import concurrent.futures as cf
import cProfile
import multiprocessing
import os
import pstats
import statistics
import tempfile
import time

from common import row

from friction_osc_ros.campaign import Campaign
from friction_osc_ros.testing import run_campaign, run_scenario, SerialExecutor
from friction_osc_ros.testing.campaign_run import worker_peak_memory
from friction_osc_ros.testing.specs import python_controller

PID = 'python:friction_osc_ros.testing.controllers:pid(0.5, 20.0, 10.0, 5.0, 0.001)'
SCENARIO = {'name': 'settle10', 'plant': {'params': {'base_velocity': 0.0, 'mu_static': 1.0,
                                                     'mu_kinetic': 0.6, 'normal_force': 1.0}},
            'duration': 10.0,
            'sensors': {'position': {'noise': {'type': 'gaussian', 'stddev': 1e-4}},
                        'velocity': {'noise': {'type': 'gaussian', 'stddev': 1e-3}}},
            'actuator': {'force': {'min': -12.0, 'max': 12.0, 'time_constant': 0.005,
                                   'delay': 0.001}},
            'assessments': [{'kind': 'settles', 'signal': 'x', 'target': 0.5, 'tolerance': 0.02,
                             'by': 5.0, 'hold': 2.0},
                            {'kind': 'max_abs', 'signal': 'force_command', 'limit': 12.0}]}


def campaign(samples: int) -> Campaign:
    return Campaign.from_dict({'scenario': SCENARIO, 'samples': samples, 'seed': 1, 'vary': {
        'plant.params.mu_static': {'uniform': [0.7, 1.6]},
        'plant.params.mass': {'normal': {'mean': 1.0, 'stddev': 0.1}, 'bounds': [0.8, 1.2]}},
        'require': {'pass_rate': 0.5}}, os.path.join(tempfile.mkdtemp(), 'bench.yaml'))


def plain_loop(c: Campaign) -> None:
    """What a user writes by hand: the runs' scenarios, a fresh controller each, run_scenario."""
    for i in range(c.runs):
        run_scenario(c.scenario_of(i), python_controller(PID), seed=c.seed_of(i))


def machinery(c: Campaign) -> None:
    run_campaign(c, PID, SerialExecutor(), out=tempfile.mkdtemp(), failure_reports=0, batch=1)


def timed(fn, *args) -> float:
    start = time.perf_counter()
    if fn is run_campaign:  # (campaign, controller, executor, out, workers)
        c, controller, executor, out, workers = args
        fn(c, controller, executor, out=out, workers=workers, failure_reports=0, batch=1)
    else:
        fn(*args)
    return time.perf_counter() - start


def _nothing(_: int) -> int:
    return 0


def warm(executor: cf.Executor, workers: int) -> None:
    """Start every worker (imports included) before the clock runs."""
    list(executor.map(_nothing, range(4 * workers)))
    for batch in (1, None):  # both paths loaded (the batch kernel too)
        run_campaign(campaign(2 * workers), PID, executor, out=tempfile.mkdtemp(),
                     failure_reports=0, workers=workers, batch=batch)


def efficiency(make, label: str, c: Campaign) -> None:
    walls = {}
    for workers in (1, 2):
        executor, close = make(workers)
        try:
            warm(executor, workers)
            walls[workers] = statistics.median(timed(
                run_campaign, c, PID, executor, tempfile.mkdtemp(), workers)
                for _ in range(2))
        finally:
            close()
    row('campaign', f'{label}: {c.runs} runs, 1 worker [s]', f'{walls[1]:.2f}')
    row('campaign', f'{label}: 2 workers [s]', f'{walls[2]:.2f}')
    row('campaign', f'{label}: parallel efficiency T1 / (2 T2)',
        f'{walls[1] / (2 * walls[2]):.2f}', '>= 0.8')


def process_pool(workers: int):
    pool = cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('spawn'))
    return pool, lambda: pool.shutdown(wait=True)


def dask_cluster(workers: int):
    from dask.distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)

    def close() -> None:
        client.close()
        cluster.close()
    return client.get_executor(), close


def profile_one(c: Campaign) -> None:
    """Where a run's time goes: its start-up (scenario, controller, plant) against its steps."""
    from friction_osc_ros.scenario import ScenarioPlant
    startup = statistics.median(timed(lambda: ScenarioPlant(c.scenario_of(0), c.seed_of(0))
                                      and python_controller(PID)) for _ in range(5))
    whole = statistics.median(timed(lambda: run_scenario(
        c.scenario_of(0), python_controller(PID), seed=c.seed_of(0))) for _ in range(3))
    row('campaign', 'one run: start-up share (scenario, controller, plant)',
        f'{startup / whole:.1%}', f'of {whole:.3f} s')
    profiler = cProfile.Profile()
    profiler.runcall(run_scenario, c.scenario_of(0), python_controller(PID), seed=c.seed_of(0))
    stats = pstats.Stats(profiler).sort_stats('tottime')
    total = sum(v[2] for v in stats.stats.values())
    top = [(stats.stats[f][2], f'{os.path.basename(f[0])}:{f[2]}') for f in stats.fcn_list[:3]]
    row('campaign', 'profile of one run: top own-time functions', ', '.join(
        f'{name} {t / total:.0%}' for t, name in top))


def main() -> None:
    small = campaign(16)
    profile_one(small)
    plain, ours = [], []
    for _ in range(3):  # interleaved, medians: the machine's noise hits both alike
        plain.append(timed(plain_loop, small))
        ours.append(timed(machinery, small))
    p, m = statistics.median(plain), statistics.median(ours)
    row('campaign', f'run_scenario in a plain loop, {small.runs} runs of 10 s [s]', f'{p:.2f}')
    row('campaign', 'run_campaign, serial executor, same runs [s]', f'{m:.2f}')
    row('campaign', 'machinery cost per run over the plain loop', f'{(m / p - 1):+.1%}',
        '<= +10 %')
    medium = campaign(40)
    efficiency(process_pool, 'process pool', medium)
    efficiency(dask_cluster, 'dask LocalCluster', medium)

    runs = int(os.environ.get('BENCH_CAMPAIGN_RUNS', '1000'))
    big = campaign(runs)
    single = p / small.runs
    pool, close = process_pool(2)
    try:
        warm(pool, 2)
        before = max(pool.map(worker_peak_memory, range(8)))
        start = time.perf_counter()
        slow = run_campaign(big, PID, pool, out=tempfile.mkdtemp(), failure_reports=0,
                            workers=2, batch=1)
        wall = time.perf_counter() - start
        peak = max(pool.map(worker_peak_memory, range(8)))
    finally:
        close()
    target = runs * single / 2 * 1.25
    row('campaign', f'{runs} runs of 10 s, 2 process workers [s wall]', f'{wall:.1f}',
        f'<= {target:.1f} (= {runs} x {single:.3f} s / 2 x 1.25)')
    row('campaign', 'peak memory per worker after them [MiB]', f'{peak / 2**20:.0f}',
        f'(after start-up and 4 runs: {before / 2**20:.0f})')
    batched(big, wall, slow.rows)


def same_rows(a, b) -> bool:
    """Every row equal but its wall time (nan equal to nan)."""
    def clean(rows):
        return [{k: ('nan' if isinstance(v, float) and v != v else v) for k, v in r.items()
                 if k != 'wall_time'} for r in rows]
    return clean(a) == clean(b)


def batched(big: Campaign, per_run: float, per_run_rows: list) -> None:
    """The batched stepper against the per-run campaign above: the same runs, pool kind."""
    from friction_osc_ros.testing.batch_run import run_batch
    runs = big.runs
    pool, close = process_pool(2)
    try:
        warm(pool, 2)
        start = time.perf_counter()
        fast = run_campaign(big, PID, pool, out=tempfile.mkdtemp(), failure_reports=0,
                            workers=2)
        wall = time.perf_counter() - start
        before = max(pool.map(worker_peak_memory, range(8)))
        huge = campaign(10 * runs)
        start = time.perf_counter()
        run_campaign(huge, PID, pool, out=tempfile.mkdtemp(), failure_reports=0, workers=2)
        wall10 = time.perf_counter() - start
        peak = max(pool.map(worker_peak_memory, range(8)))
    finally:
        close()
    row('batch', f'{runs} runs of 10 s batched, 2 workers [s wall]', f'{wall:.2f}',
        f'(run by run, above: {per_run:.1f})')
    row('batch', 'speed-up of the batched campaign', f'{per_run / wall:.1f}x', '>= 25x')
    row('batch', 'rows of the two equal (but the wall time)', str(same_rows(fast.rows,
                                                                          per_run_rows)),
        'True')
    row('batch', f'{10 * runs} runs batched, 2 workers [s wall]', f'{wall10:.1f}',
        f'<= {10 * wall:.1f} (10x the {runs})')
    row('batch', f'peak memory per worker after the {10 * runs} [MiB]', f'{peak / 2**20:.0f}',
        f'(after the {runs}: {before / 2**20:.0f})')
    scenario, seed = big.scenario_of(0), big.seed_of(0)
    run_batch([scenario], PID, [seed], scalar_below=1)
    one, alone = [], []
    for _ in range(7):  # interleaved, medians
        start = time.perf_counter()
        run_batch([scenario], PID, [seed], scalar_below=1)  # the array stepper, N = 1
        one.append(time.perf_counter() - start)
        start = time.perf_counter()
        run_scenario(scenario, PID, seed=seed)
        alone.append(time.perf_counter() - start)
    n1, single = statistics.median(one), statistics.median(alone)
    row('batch', 'one run, batched stepper N = 1 [s] (median of 7)', f'{n1:.3f}',
        f'run_scenario: {single:.3f} s')
    row('batch', 'N = 1 over the per-run path', f'{n1 / single - 1:+.0%}',
        'within +-10 % (run_batch of 1 runs the scalar stepper)')


if __name__ == '__main__':
    main()
