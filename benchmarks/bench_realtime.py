"""sim_node's deadlines at 1 kHz with recording: no load and a CPU hog on every core, each
without and with the real-time options, beside the floor under the same conditions - a plain
Python sleep-to-deadline loop with the same options, and cyclictest (Debian's rt-tests) as the
OS's own floor.

Figures from the plant's own log (`~/timing`: every step's lateness; the states' stamps: the
period): lateness and |period error| p50/p99/p99.9/max, overruns (steps later than a period),
rate. BENCH_RT_SECONDS sets each window (default 60).
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

from common import row
import numpy as np

from friction_osc_ros.testing.processes import isolate_ros_graph, NodeProcess

isolate_ros_graph()

SECONDS = float(os.environ.get('BENCH_RT_SECONDS', '60'))
RATE = 1000.0
PRIORITY = 80
CORE = max(os.sched_getaffinity(0))
OPTIONS = {'thread_priority': PRIORITY, 'cpu_affinity': str(CORE), 'lock_memory': True,
           'gc_policy': 'deadline'}
FLOOR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'floor.py')


def figures(lateness: np.ndarray, periods: np.ndarray) -> str:
    """'p50/p99/p99.9/max' of |period error| [ms], overruns [% of steps], rate [/nominal]."""
    error = np.abs(periods - 1.0 / RATE) * 1e3
    p = np.percentile(error, (50, 99, 99.9))
    overruns = float(np.mean(lateness > 1.0 / RATE)) * 100
    rate = (len(periods) / periods.sum()) / RATE if periods.sum() > 0 else float('nan')
    return (f'{p[0]:.3f}/{p[1]:.3f}/{p[2]:.3f}/{error.max():.2f} ms; overruns {overruns:.3f} %; '
            f'rate {rate:.4f}')


def plant(options: bool, folder: str) -> str:
    from friction_osc_ros.logs import load_log, step_lateness
    path = os.path.join(folder, f'rt_{int(options)}_{time.monotonic_ns()}.mcap')
    params = {'rate': RATE, 'record': True, 'record_path': path, 'command_timeout': 0.0,
              **(OPTIONS if options else {})}
    node = NodeProcess('friction_osc_ros.ros.sim_node', params)
    time.sleep(SECONDS + 3.0)
    node.stop()
    lateness = step_lateness(path)[1000:]  # (the first second: start-up)
    stamps = load_log(path, ground_truth=True).t[1000:]
    return figures(lateness, np.diff(stamps))


def floor(options: bool) -> str:
    extra = [str(CORE), str(PRIORITY)] if options else []
    out = subprocess.run([sys.executable, FLOOR, str(SECONDS), str(RATE), *extra],
                         capture_output=True, text=True, check=True, timeout=SECONDS + 60)
    lateness = np.array([float(x) for x in out.stdout.split()])
    return figures(np.maximum(lateness, 0.0), 1.0 / RATE + np.diff(lateness))


def cyclictest() -> str:
    if shutil.which('cyclictest') is None:
        return 'cyclictest not installed (apt install rt-tests)'
    out = subprocess.run(['cyclictest', '-m', '-q', '-t1', f'-p{PRIORITY}', f'-a{CORE}',
                          '-i1000', f'-D{int(SECONDS)}', '-h20000'], capture_output=True,
                         text=True, timeout=SECONDS + 60).stdout
    histogram = [(int(a), int(b)) for a, b in re.findall(r'^(\d{6}) (\d+)', out, re.M)]
    counts = np.array([c for _, c in histogram], dtype=float)
    if not counts.sum():
        return 'no samples'
    cumulative = np.cumsum(counts) / counts.sum()
    us = [histogram[int(np.searchsorted(cumulative, q))][0] for q in (0.5, 0.99, 0.999)]
    peak = re.search(r'Max Latencies:\s+(\d+)', out)
    return (f'latency p50/p99/p99.9 {us[0]}/{us[1]}/{us[2]} us, max '
            f'{peak.group(1) if peak else "?"} us')


def hog() -> list[subprocess.Popen]:
    """A busy process per core (stress-ng's cpu stressor where installed)."""
    if shutil.which('stress-ng'):
        return [subprocess.Popen(['stress-ng', '--cpu', str(os.cpu_count()), '--timeout',
                                  f'{int(SECONDS * 10)}'], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)]
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(os.cpu_count() or 1)]


def main() -> None:
    folder = tempfile.mkdtemp(prefix='bench_realtime_')
    for load in ('no load', 'CPU hog on every core'):
        hogs = hog() if load != 'no load' else []
        try:
            for options in (False, True):
                what = 'with the real-time options' if options else 'without options'
                row('realtime', f'{load}, sim_node {what}: |period error| p50/p99/p99.9/max',
                    plant(options, folder),
                    '<= 0.25 ms p99, <= 0.1 % overruns, >= 0.999' if options and hogs else '')
                row('realtime', f'{load}, floor: Python sleep loop {what}', floor(options))
            row('realtime', f'{load}, floor: cyclictest (SCHED_FIFO {PRIORITY}, core {CORE})',
                cyclictest())
        finally:
            for process in hogs:
                process.kill()
                process.wait()


if __name__ == '__main__':
    main()
