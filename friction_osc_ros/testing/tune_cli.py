"""friction_osc_tune: tune a controller's gains over a campaign's uncertainty, exit 0/1/2/3.

    friction_osc_tune TUNE.yaml [--executor serial|process|dask-local|tcp://SCHEDULER]
                      [--workers N] [--out DIR] [--resume] [--report FILE.html]

TUNE.yaml names the campaign (the uncertainty), the controller factory, its fixed and tuned
keyword arguments, the objective, the budget and the seed (`campaign.tuning`). Writes
candidates.parquet, best.yaml and campaign.yaml into --out, prints the best candidate on the
tuning draws and on held-out draws, and the command that re-judges it. Exit codes: 0 the best
candidate meets the campaign's requirement, 1 none does, 2 the file or the command line is
wrong (one line naming the key and the file), 3 the tuning could not complete (continue it
with --resume).
"""
import argparse
import sys
from typing import Optional

from ..campaign import CampaignError
from ..campaign.tuning import TuneError, TuneSpec
from ..scenario import BAD_SCENARIO, INCOMPLETE
from .campaign_cli import make_executor
from .cli import check_arguments, write_outputs
from .specs import ControllerCrashError, parse_controller, UsageError


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    parser = argparse.ArgumentParser(prog='friction_osc_tune', description=__doc__.split(
        '\n\n')[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('tune', help='tuning YAML file')
    parser.add_argument('--executor', default='process', help='serial, process (default), '
                        'dask-local, or the tcp:// address of a dask scheduler')
    parser.add_argument('--workers', type=int, help='worker processes (default: the cores)')
    parser.add_argument('--out', help='results folder (default: ./<name>.tune)')
    parser.add_argument('--resume', action='store_true', help='continue the tuning in --out')
    parser.add_argument('--report', help='write the tuning report (self-contained HTML)')
    return parser


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        check_arguments(argparse.Namespace(wall_timeout=None, command_wait_timeout=None,
                                           junit=None, report=args.report, log=None))
        if args.workers is not None and args.workers < 1:
            raise UsageError(f'--workers {args.workers}: must be >= 1')
        spec = TuneSpec.load(args.tune)
        parse_controller(spec.controller(spec.gains_at([0.5] * len(spec.gains)))).instance()
        executor, close = make_executor(args.executor, args.workers)
    except (CampaignError, TuneError, UsageError) as error:
        print(f'friction_osc_tune: {str(error).splitlines()[0]}', file=sys.stderr)
        return BAD_SCENARIO
    except ControllerCrashError as error:
        print(f'friction_osc_tune: {error}', file=sys.stderr)
        return INCOMPLETE
    from .tune import run_tune
    try:
        result = run_tune(spec, executor, out=args.out or f'{spec.name}.tune',
                          resume=args.resume, workers=args.workers)
    except CampaignError as error:
        print(f'friction_osc_tune: {str(error).splitlines()[0]}', file=sys.stderr)
        return BAD_SCENARIO
    finally:
        close()
    print(result.summary())
    from .tune_report import write_tune_report
    failed = write_outputs('friction_osc_tune', (
        (args.report, lambda path: write_tune_report(result, path)),))
    if args.report and not failed:
        print(f'  report: {args.report}')
    return INCOMPLETE if failed else result.exit_code


if __name__ == '__main__':
    sys.exit(main())
