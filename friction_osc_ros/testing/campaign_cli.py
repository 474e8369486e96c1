"""friction_osc_campaign: run a robustness campaign, print its verdict, exit 0/1/2/3.

    friction_osc_campaign CAMPAIGN.yaml [--controller SPEC] [--executor serial|process|
                          dask-local|tcp://SCHEDULER] [--workers N] [--out DIR] [--resume]
                          [--report FILE.html] [--junit FILE.xml] [--seed N] [--batch N]

SPEC as for friction_osc_test: `python:MODULE:FACTORY(ARGS)` (built in the worker for every
run), a command starting a ROS 2 node (one plant per run, each on a free ROS domain; --workers
bounds them), or `none`. Exit codes: 0 the requirement is met, 1 it is not, 2 the campaign or
the command line is wrong (one line naming the key and the file), 3 the campaign could not
complete (continue it with --resume).
"""
import argparse
import os
import sys
import threading
from typing import Any, Callable, Optional

from ..campaign import Campaign, CampaignError
from ..scenario import BAD_SCENARIO, INCOMPLETE, ScenarioError
from ..yamlfile import show
from .cli import check_arguments, write_outputs, write_text
from .pool import capped, MAX_WORKERS_PER_CORE, RenewingPool, WORKER_MEMORY
from .specs import ControllerCrashError, parse_controller, UsageError

#: How long connecting to a dask scheduler may take [s] (its handshake included; x 1.5).
SCHEDULER_TIMEOUT = 10.0

EXECUTORS = ('serial', 'process', 'dask-local')


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    parser = argparse.ArgumentParser(prog='friction_osc_campaign', description=__doc__.split(
        '\n\n')[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('campaign', help='campaign YAML file')
    parser.add_argument('--controller', default='none', help="'python:MODULE:FACTORY(ARGS)', "
                        "a command starting a ROS 2 node, or 'none' (default)")
    parser.add_argument('--executor', default='process', help='serial, process (default), '
                        'dask-local, or the tcp:// address of a dask scheduler')
    parser.add_argument('--workers', type=int, help='concurrent runs (default: the cores; for a '
                        'dask scheduler: its workers)')
    parser.add_argument('--worker-memory', type=float, default=WORKER_MEMORY / 2**30,
                        help='with --executor process: a run whose worker grows past this '
                        '[GiB] is its row, exit 3 (0: unbounded; default %(default)g)')
    parser.add_argument('--out', help='results folder (default: ./<campaign name>.campaign)')
    parser.add_argument('--resume', action='store_true', help='continue the campaign in --out')
    parser.add_argument('--report', help='write the campaign report (self-contained HTML)')
    parser.add_argument('--junit', help='write a JUnit XML file (a test case per run)')
    parser.add_argument('--failure-reports', type=int, default=5, metavar='N',
                        help='single-run reports of the N worst failed runs (default 5)')
    parser.add_argument('--wall-timeout', type=float, help="each run's wall-clock guard [s]")
    parser.add_argument('--seed', type=int, help="the campaign's seed instead of its file's "
                        '(fresh draws and per-run seeds: a held-out judgement)')
    parser.add_argument('--batch', type=int, metavar='N', help='runs stepped together in a task '
                        '(the same rows; default: a vectorized controller batches, others do '
                        'not; 1: never)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    return parser


def make_executor(kind: str, workers: Optional[int]) -> tuple[Any, Callable[[], None]]:
    """The executor named on the command line and what shuts it down."""
    from .campaign import SerialExecutor
    if kind == 'serial':
        return SerialExecutor(), lambda: None
    if kind == 'process':
        pool = RenewingPool(workers)
        return pool, lambda: pool.shutdown(wait=True, cancel_futures=True)
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise UsageError(f'--executor {kind}: needs dask (pip install '
                         "'friction_osc_ros[dask]')") from None
    if kind == 'dask-local':
        cluster = LocalCluster(n_workers=capped(workers), threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)

        def close() -> None:
            client.close()
            cluster.close()
        return client.get_executor(), close
    client = connect_scheduler(Client, kind, SCHEDULER_TIMEOUT)
    return client.get_executor(), client.close


def connect_scheduler(client_class: Any, address: str, timeout: float) -> Any:
    """A dask client of the scheduler at `address`, connected and handshaken within `timeout`.

    The whole start is bounded (a listener that accepts and never answers would hold dask's
    own connect for minutes); any failure of it is a bad command line (UsageError).
    """
    result: dict[str, Any] = {}

    def connect() -> None:
        try:
            result['client'] = client_class(address, timeout=timeout)
        except BaseException as error:  # whatever the other end made dask raise
            result['error'] = error

    thread = threading.Thread(target=connect, name='dask-connect', daemon=True)
    thread.start()
    thread.join(1.5 * timeout)
    if 'client' in result:
        return result['client']
    if thread.is_alive():
        raise UsageError(f'--executor {address}: no dask scheduler answered there within '
                         f'{1.5 * timeout:g} s')
    error = result['error']
    reason = f'{error.__class__.__name__}: {error}'.splitlines()[0][:200]
    raise UsageError(f'--executor {address}: no dask scheduler there ({reason})')


def _check(args: argparse.Namespace) -> None:
    check_arguments(argparse.Namespace(wall_timeout=args.wall_timeout, command_wait_timeout=None,
                                       junit=args.junit, report=args.report, log=None))
    if args.executor not in EXECUTORS and not args.executor.startswith('tcp://'):
        raise UsageError(f'--executor {show(args.executor)}: one of {", ".join(EXECUTORS)} or '
                         'tcp://HOST:PORT')
    local = args.executor in ('process', 'dask-local')
    most = MAX_WORKERS_PER_CORE * (os.cpu_count() or 1) if local else 1024
    if args.workers is not None and not 1 <= args.workers <= most:
        raise UsageError(f'--workers {args.workers}: must be in [1, {most}]' + (
            f' ({MAX_WORKERS_PER_CORE} a core on this machine of {os.cpu_count()})'
            if local else ''))
    if not (args.worker_memory >= 0 and args.worker_memory < 1e6):
        raise UsageError(f'--worker-memory {args.worker_memory!r}: must be in [0, 1e6) GiB')
    if args.failure_reports < 0:
        raise UsageError('--failure-reports: must be >= 0')
    # A bad spec is a bad command line, before any run: a python: spec is built once here.
    args.controller = parse_controller(args.controller)
    args.controller.instance()
    if args.batch is not None:
        from .batch_run import batch_size
        batch_size(args.controller, args.batch, 1, 1)
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise UsageError("the results table needs pyarrow: pip install "
                         "'friction_osc_ros[campaign]'") from None


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        _check(args)
        campaign = Campaign.load(args.campaign)
        if args.seed is not None:
            if args.seed < 0:
                raise UsageError(f'--seed {args.seed}: must be >= 0')
            campaign = campaign.with_seed(args.seed)
        out = args.out or f'{campaign.name}.campaign'
        executor, close = make_executor(args.executor, args.workers)
    except (CampaignError, ScenarioError, UsageError) as error:
        print(f'friction_osc_campaign: {str(error).splitlines()[0]}', file=sys.stderr)
        return BAD_SCENARIO
    except ControllerCrashError as error:
        print(f'friction_osc_campaign: {error}', file=sys.stderr)
        return INCOMPLETE
    from .campaign import run_campaign
    bar = None
    if not args.quiet:
        from tqdm import tqdm
        bar = tqdm(total=campaign.runs, unit='run', file=sys.stderr, desc=campaign.name)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.n = done
            bar.refresh()

    try:
        result = run_campaign(campaign, args.controller,
                              executor, out=out, resume=args.resume, workers=args.workers,
                              guard=args.wall_timeout, failure_reports=args.failure_reports,
                              worker_memory=args.worker_memory * 2**30,
                              progress=progress, batch=args.batch)
    except CampaignError as error:
        print(f'friction_osc_campaign: {str(error).splitlines()[0]}', file=sys.stderr)
        return BAD_SCENARIO
    finally:
        if bar is not None:
            bar.close()
        close()
    print(result.summary())
    for row in result.worst(3):
        print(f'  worst: run {row["index"]} exit {row["exit_code"]}: '
              f'{result.reproduce_command(row["index"])}')
    from .campaign_report import write_campaign_report
    from .junit import campaign_junit_xml
    failed = write_outputs('friction_osc_campaign', (
        (args.junit, lambda path: write_text(path, campaign_junit_xml(result))),
        (args.report, lambda path: write_campaign_report(result, path))))
    if args.report and not failed:
        print(f'  report: {args.report}')
    return INCOMPLETE if failed else result.exit_code


if __name__ == '__main__':
    sys.exit(main())
