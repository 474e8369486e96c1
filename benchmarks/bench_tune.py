"""Tuning: friction_osc_tune's 3 gains, BENCH_TUNE_CANDIDATES (200) candidates over
BENCH_TUNE_RUNS (256) runs of the 10 s positioning scenario (51 200 runs) on 2 workers, beside
what the same runs cost run by run (measured on a few runs of the same campaign, same run)."""
import os
import statistics
import tempfile
import time

from common import row

from friction_osc_ros.campaign import Campaign
from friction_osc_ros.campaign.tuning import TuneSpec
from friction_osc_ros.testing import run_scenario
from friction_osc_ros.testing.pool import RenewingPool
from friction_osc_ros.testing.tune import run_tune

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
TUNE = os.path.join(ROOT, 'config', 'tuning', 'pid_coulomb_positioning.yaml')


def spec(candidates: int, runs: int) -> TuneSpec:
    base = TuneSpec.load(TUNE)
    source = dict(base.campaign.source, samples=runs)
    campaign = Campaign.from_dict(source, base.campaign.path)
    return TuneSpec(base.path, base.name, campaign, base.factory, base.fixed, base.gains,
                    base.objective, base.tie_break, candidates, base.optimizer, base.seed)


def main() -> None:
    candidates = int(os.environ.get('BENCH_TUNE_CANDIDATES', '200'))
    runs = int(os.environ.get('BENCH_TUNE_RUNS', '256'))
    s = spec(candidates, runs)
    controller = s.controller(s.gains_at([0.5] * len(s.gains)))
    single = statistics.median(
        _timed(lambda i=i: run_scenario(s.campaign.scenario_of(i), controller,
                                        seed=s.campaign.seed_of(i))) for i in range(5))
    pool = RenewingPool(2)
    try:
        run_tune(spec(2, 4), pool, out=tempfile.mkdtemp())  # workers started, kernels loaded
        start = time.perf_counter()
        result = run_tune(s, pool, out=tempfile.mkdtemp())
        wall = time.perf_counter() - start
    finally:
        pool.shutdown()
    judged = len(result.candidates) * runs
    row('tune', f'{len(result.candidates)} candidates x {runs} runs of 10 s, 2 workers [s]',
        f'{wall:.1f}', '<= 300')
    row('tune', 'the same runs run by run, 2 workers (estimated) [s]',
        f'{judged * single / 2:.0f}', f'({single:.3f} s a run x {judged} / 2)')
    row('tune', 'best candidate: tuned / held-out pass rate',
        f'{result.best.pass_rate:.3f} / {result.held_out.pass_rate:.3f}',
        f'(exit {result.exit_code})')


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


if __name__ == '__main__':
    main()
