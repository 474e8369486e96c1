"""Campaign soak: SIGKILL of the whole campaign group, resumed; a long campaign's worker memory.

1. The shipped PID-hunting campaign (`samples` draws x its 2 noise levels, its scenario cut to
   10 s) uninterrupted, then `kills` times: started in its own process group, the group
   SIGKILLed once a random number of its runs is journaled, `--resume`d to the end; every
   resumed table must equal the uninterrupted one (wall times aside) and the journal must hold
   every index once.
2. A campaign of `long_runs` runs on 2 workers: the workers' resident memory sampled every
   second (psutil); flat means the last samples' median within 10 % of the first ones'.

    python benchmarks/soak_campaign.py [--kills 20] [--samples 16] [--long-runs 2000]

Not part of `make bench` (minutes): its figures go in the issue notes.
"""
import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time

from common import row
import psutil
import pyarrow.parquet as pq
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CAMPAIGN = os.path.join(ROOT, 'config', 'campaigns', 'pid_hunting_robustness.yaml')
PID = 'python:friction_osc_ros.testing.controllers:pid(0.8, 3.0, 4.0, 6.0, 0.001)'


def command(path: str, out: str, *extra: str) -> list[str]:
    return [sys.executable, '-m', 'friction_osc_ros.testing.campaign_cli', path, '--quiet',
            '--controller', PID, '--out', out, '--workers', '2', '--failure-reports', '0',
            *extra]


def table(out: str) -> list[dict]:
    rows = pq.read_table(os.path.join(out, 'runs.parquet')).to_pylist()
    return sorted(({k: v for k, v in r.items() if k != 'wall_time'} for r in rows),
                  key=lambda r: r['index'])


def journaled(out: str) -> int:
    path = os.path.join(out, 'runs.jsonl')
    if not os.path.exists(path):
        return 0
    with open(path) as f:
        return max(sum(1 for _ in f) - 1, 0)


def campaign_file(folder: str, samples: int) -> str:
    with open(CAMPAIGN) as f:
        data = yaml.safe_load(f)
    with open(os.path.join(os.path.dirname(CAMPAIGN), data['scenario'])) as f:
        scenario = yaml.safe_load(f)
    # 10 s runs (the scenario's windows scaled with it): the soak is about the runs' fate
    scenario['duration'] = 10.0
    scenario['assessments'] = [
        {'kind': 'settles', 'signal': 'x', 'target': 0.8, 'tolerance': 0.01, 'by': 5.0,
         'hold': 2.0},
        {'kind': 'limit_cycle_amplitude', 'signal': 'x', 'after': 5.0, 'below': 0.001},
        {'kind': 'max_abs', 'signal': 'force_command', 'limit': 10.0}]
    data['scenario'] = scenario
    data['samples'] = samples
    path = os.path.join(folder, 'soak.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump(data, f)
    return path


def kills(folder: str, samples: int, trials: int) -> None:
    path = campaign_file(folder, samples)
    whole_out = os.path.join(folder, 'whole')
    whole = subprocess.run(command(path, whole_out), capture_output=True, text=True)
    reference = table(whole_out)
    rng = random.Random(1)
    equal = 0
    for trial in range(trials):
        out = os.path.join(folder, f'killed{trial}')
        target = rng.randint(1, max(1, len(reference) - 2))
        proc = subprocess.Popen(command(path, out), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + 300
        while journaled(out) < target and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(60)
        again = subprocess.run(command(path, out, '--resume'), capture_output=True, text=True)
        with open(os.path.join(out, 'runs.jsonl')) as f:
            indexes = sorted(json.loads(line)['index'] for line in f.read().splitlines()[1:]
                             if line.endswith('}'))
        same = (again.returncode == whole.returncode and table(out) == reference
                and indexes == list(range(len(reference))))
        equal += same
        print(f'  kill {trial + 1}: at {target} journaled, resumed exit {again.returncode}, '
              f'{"equal" if same else "DIFFERENT"}', flush=True)
    row('soak', f'SIGKILL of the campaign group, resumed ({len(reference)} runs)',
        f'{equal}/{trials} tables equal', f'{trials}/{trials}')


def long_campaign(folder: str, runs: int) -> None:
    path = campaign_file(folder, runs // 2)  # x 2 noise levels
    out = os.path.join(folder, 'long')
    log = open(os.path.join(folder, 'long.log'), 'w')
    proc = psutil.Popen(command(path, out), stdout=log, stderr=subprocess.STDOUT)
    samples: list[float] = []
    started = time.monotonic()
    while proc.poll() is None:
        try:
            workers = [p for p in proc.children(recursive=True) if 'python' in p.name()]
            rss = [p.memory_info().rss for p in workers]
        except psutil.Error:
            rss = []
        if rss:
            samples.append(statistics.median(rss) / 2**20)
        time.sleep(1.0)
    seconds = time.monotonic() - started
    log.close()
    done = len(table(out))
    if done < runs:
        with open(log.name) as f:
            print(f'  the long campaign ended with exit {proc.returncode}: {f.read()[-2000:]}')
    head, tail = samples[:5], samples[-5:]
    first, last = statistics.median(head), statistics.median(tail)
    row('soak', f'{runs} runs on 2 workers: rows, wall time [s]', f'{done}, {seconds:.0f}')
    row('soak', 'worker RSS [MiB]: first / last / max (median over workers)',
        f'{first:.0f} / {last:.0f} / {max(samples):.0f}', 'last within 10 % of first')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--kills', type=int, default=20)  # 0: the long campaign only
    parser.add_argument('--samples', type=int, default=16)
    parser.add_argument('--long-runs', type=int, default=2000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        if args.kills:
            kills(folder, args.samples, args.kills)
        long_campaign(folder, args.long_runs)


if __name__ == '__main__':
    main()
