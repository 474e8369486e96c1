"""Run every benchmark, print one table of figures and write it, dated, into the docs.

`make bench` (not run by CI) writes docs/benchmarks/results.md with the date and the machine;
`run_all.py NAME ...` runs some and prints them; with `--write` it also writes their own page,
docs/benchmarks/NAME.md (dated the same way), for a benchmark re-run alone. Environment knobs:
BENCH_WINDOW, BENCH_DRIFT_WINDOW (node, s), BENCH_LOG_MINUTES (logs), BENCH_SWEEP_POINTS (sweep),
BENCH_CAMPAIGN_RUNS (campaign).
"""
import datetime
import importlib
import os
import platform
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

BENCHMARKS = ('bench_dynamics', 'bench_logs', 'bench_node', 'bench_realtime', 'bench_sweep',
              'bench_scenarios', 'bench_fuzz', 'bench_identify', 'bench_campaign', 'bench_tune')


RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'docs', 'benchmarks',
                       'results.md')


def machine() -> str:
    """The machine the figures come from: OS, processor, cores, Python."""
    model = platform.processor() or platform.machine()
    try:
        with open('/proc/cpuinfo') as f:
            model = next((line.split(':', 1)[1].strip() for line in f
                          if line.startswith('model name')), model)
    except OSError:
        pass
    return (f'{platform.system()} {platform.release()}, {model}, {os.cpu_count()} cores, '
            f'Python {platform.python_version()}')


def table(started: datetime.datetime, title: str = 'Benchmark results',
          by: str = '`make bench`') -> str:
    """The results page: when, where, and every row beside its target."""
    lines = [f'# {title}', '',
             f'Written by {by} (benchmarks/run_all.py), started '
             f'{started:%Y-%m-%d %H:%M} UTC and taking '
             f'{(datetime.datetime.now(datetime.timezone.utc) - started).total_seconds() / 60:.0f}'
             f' min, on {machine()}. Every figure is printed beside its peer of the same run;',
             'this page is rewritten by the next run (do not edit it by hand).', '',
             '| benchmark | metric | value | target |', '|---|---|---|---|']
    lines += ['| ' + ' | '.join(cell.replace('|', '\\|') for cell in row_) + ' |'
              for row_ in common.ROWS]
    return '\n'.join(lines) + '\n'


def main() -> int:
    started = datetime.datetime.now(datetime.timezone.utc)
    args = [a for a in sys.argv[1:] if a != '--write']
    only = args or BENCHMARKS
    for name in only:
        print(f'== {name}', flush=True)
        importlib.import_module(name).main()
    if not args:
        page, path = table(started), RESULTS
    else:
        page = table(started, f'Benchmark results: {", ".join(args)}',
                     f'`python benchmarks/run_all.py {" ".join(args)} --write`')
        path = os.path.join(os.path.dirname(RESULTS), f'{"_".join(args)}.md')
    print('\n' + page)
    if not args or '--write' in sys.argv[1:]:
        with open(path, 'w') as f:
            f.write(page)
        print(f'written to {os.path.relpath(path)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
