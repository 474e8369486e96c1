"""friction_osc_test: run a controller-test scenario, print one line per assessment, exit 0/1/2/3.

    friction_osc_test SCENARIO.yaml [--controller CONTROLLER] [--seed N] [--junit FILE.xml]
                      [--report FILE.html] [--log FILE.mcap] [--set KEY=VALUE ...]

CONTROLLER is a command that starts a ROS 2 node (any language; run with use_sim_time on an
isolated ROS domain, against sim_node in lockstep), `python:MODULE:NAME` or
`python:MODULE:FACTORY(ARGS)` (a callable `(t, x_measured, v_measured) -> force`, run
in-process without DDS; ARGS are Python literals), or `none` (no control). Exit codes: 0 every
assessment passed, 1 one failed, 2 the scenario or the command line is wrong (one line naming
the key and the file), 3 the run could not complete (the reason is printed; the partial log is
kept).
"""
import argparse
import json
import math
import os
import sys
import time
from typing import Any, Optional

from ..dynamics import ExitCode, Verdict
from ..scenario import BAD_SCENARIO, INCOMPLETE, Scenario, ScenarioError, ScenarioResult
from ..scenario.overrides import parse_assignment, with_overrides
from ..yamlfile import show
from .junit import junit_xml
from .run import run_scenario
from .specs import ControlKind, ControllerCrashError, parse_controller, UsageError


def check_arguments(args: argparse.Namespace) -> None:
    """Refuse, before the run, what would fail after it: a bad guard, an unwritable output."""
    for flag, timeout in (('--wall-timeout', args.wall_timeout),
                          ('--command-wait-timeout', args.command_wait_timeout)):
        if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
            raise UsageError(f'{flag} {show(timeout)}: must be a positive number of seconds')
    if args.command_wait_timeout is not None and args.command_wait_timeout > 60.0:
        raise UsageError(f'--command-wait-timeout {args.command_wait_timeout!r}: at most 60 s')
    for flag, path in (('--junit', args.junit), ('--report', args.report), ('--log', args.log)):
        if path is None:
            continue
        folder = os.path.dirname(os.path.abspath(path))
        if os.path.isdir(path):
            raise UsageError(f'{flag} {show(path)}: is a folder')
        if not os.path.isdir(folder):
            raise UsageError(f'{flag} {show(path)}: the folder {show(folder)} does not exist')
        if not os.access(folder, os.W_OK) or (os.path.exists(path)
                                              and not os.access(path, os.W_OK)):
            raise UsageError(f'{flag} {show(path)}: not writable')
        if flag == '--log' and os.path.lexists(path):
            raise UsageError(f'--log {show(path)}: exists (a log is never overwritten: remove '
                             'it or give another path)')


def _assignment(text: str) -> tuple[str, Any]:
    try:
        return parse_assignment(text)
    except ValueError as error:
        raise UsageError(str(error)) from None


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    parser = argparse.ArgumentParser(
        prog='friction_osc_test', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='friction_osc_test compare RUN_A.mcap RUN_B.mcap --report FILE.html: two runs '
               'of one scenario side by side (verdicts, differences, overlaid states); '
               'friction_osc_test compare --help for its options')
    parser.add_argument('scenario', help='scenario YAML file')
    parser.add_argument('--controller', default='none',
                        help="a command starting a ROS 2 node, 'python:MODULE:NAME[(ARGS)]' or "
                             "'none' (default)")
    parser.add_argument('--domain', type=int, help='ROS_DOMAIN_ID of a ROS controller run '
                        '(default: a random one, isolated)')
    parser.add_argument('--wall-timeout', type=float, help='wall-clock guard of the run [s], '
                        'positive (default: 60 + 5 x the duration)')
    parser.add_argument('--seed', type=int, help="override the scenario's seed")
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='set a scenario key by its dotted path (plant.params.mass=1.2, '
                        'assessments[0].by=15); VALUE is JSON, else text; repeatable')
    parser.add_argument('--command-wait-timeout', type=float,
                        help='wall time [s] a ROS run waits for each answer (default: the '
                        "scenario's controller.command_wait_timeout, else sim_node's)")
    parser.add_argument('--junit', help='write a JUnit XML file')
    parser.add_argument('--report', help='write a self-contained HTML report')
    parser.add_argument('--log', help='write the run as an MCAP log')
    return parser


def print_result(result: ScenarioResult, wall: float) -> None:
    """One line per assessment, then the verdict."""
    for a in result.assessments:
        verdict = Verdict.of(a.passed)
        expected = '' if a.expected is None else f' (closed form {a.expected:.6g})'
        print(f'{verdict:5} {a.name}: value {a.value:.6g}, limit {a.limit:.6g}, margin '
              f'{a.margin:.6g}{expected} - {a.message}')
    status = {0: 'passed', 1: 'failed', 3: 'incomplete'}[result.exit_code]
    tail = f': {result.message}' if result.message else ''
    simulated = float(result.signals['t'][-1]) if len(result.signals['t']) else 0.0
    factor = simulated / wall if wall > 0 else math.nan
    print(f'{result.scenario.name}: {status} (seed {result.seed}, {simulated:g} of '
          f'{result.scenario.duration:g} s simulated in {wall:.2f} s, {factor:.3g}x real '
          f'time){tail}')


def compare_main(argv: list[str]) -> int:
    """`friction_osc_test compare RUN_A RUN_B --report FILE.html`; 0 written, 2 bad input.

    Two logs of one scenario: their verdicts side by side, their runs overlaid.
    """
    parser = argparse.ArgumentParser(prog='friction_osc_test compare', description=(
        'Two runs of one scenario (two controllers, or two versions of one) side by side.'))
    parser.add_argument('runs', nargs=2, metavar='RUN', help='an MCAP log of a scenario run '
                        '(its scenario is the one recorded in it, or --scenario)')
    parser.add_argument('--scenario', help='the scenario both runs played (default: the one '
                        'the first log names)')
    parser.add_argument('--report', required=True, help='the HTML file to write')
    args = parser.parse_args(argv)
    from ..logs import LogError, read_metadata
    from .report import write_comparison
    from .ros_run import result_from_log
    try:
        check_arguments(argparse.Namespace(wall_timeout=None, command_wait_timeout=None,
                                           junit=None, report=args.report, log=None))
        path = args.scenario
        if path is None:
            recorded = json.loads(read_metadata(args.runs[0]).get('parameters', '{}'))
            path = recorded.get('scenario') or ''
            if not path:
                raise UsageError(f'{args.runs[0]}: no scenario recorded in it: give --scenario')
        scenario = Scenario.load(path)
        results = []
        for run in args.runs:
            if not os.path.isfile(run):
                raise UsageError(f'{show(run)}: no such log')
            metadata = read_metadata(run)
            recorded = (metadata.get('scenario', ''), metadata.get('scenario_fingerprint', ''))
            if recorded[0] != scenario.name or recorded[1] not in ('', scenario.fingerprint()):
                raise UsageError(f'{show(run)}: a run of {show(recorded[0] or "no scenario")}'
                                 f'{" (other keys)" if recorded[0] == scenario.name else ""}, '
                                 f'not of {show(scenario.name)} ({show(path)})')
            seed = int(metadata.get('seed', scenario.seed))
            timing = read_metadata(run, name='friction_osc_ros_run')
            result = result_from_log(run, scenario, seed,
                                     controller=metadata.get('controller') or '(not recorded)',
                                     wall_time=float(timing.get('wall_time_s', 'nan')))
            if not len(result.signals['t']) or result.log.warnings:  # nothing, or damaged
                why = result.log.warnings[0] if result.log.warnings else result.message
                raise UsageError(f'{show(run)}: not a readable run ({why})')
            results.append(result)
    except (ScenarioError, UsageError, LogError, ValueError) as error:
        print(f'friction_osc_test compare: {error}', file=sys.stderr)
        return BAD_SCENARIO
    labels = (os.path.basename(os.path.dirname(os.path.abspath(args.runs[0]))) + '/'
              + os.path.basename(args.runs[0]),
              os.path.basename(os.path.dirname(os.path.abspath(args.runs[1]))) + '/'
              + os.path.basename(args.runs[1]))
    write_comparison(results[0], results[1], labels, args.report)
    for label, result in zip(labels, results, strict=True):
        print(f'{label}: exit {result.exit_code}, '
              + ', '.join(f'{a.name} {Verdict.of(a.passed)}' for a in result.assessments))
    print(f'wrote {args.report}')
    return ExitCode.PASSED


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point; returns the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ['compare']:
        return compare_main(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        check_arguments(args)
        scenario = Scenario.load(args.scenario)
        overrides = dict(_assignment(text) for text in args.set)
        scenario = with_overrides(scenario, overrides, 'from --set')
        spec = parse_controller(args.controller)
        ros = spec.kind is ControlKind.ROS_COMMAND
        controller = spec.instance()  # a python: spec is built (a bad one is exit 2)
    except (ScenarioError, UsageError) as error:
        print(f'friction_osc_test: {error}', file=sys.stderr)
        return BAD_SCENARIO
    except ControllerCrashError as error:
        print(f'friction_osc_test: {error}', file=sys.stderr)
        return INCOMPLETE
    start = time.perf_counter()
    if ros:
        from .ros_run import run_ros_scenario
        try:
            result = run_ros_scenario(scenario, spec.command, seed=args.seed,
                                      log_path=args.log, domain=args.domain,
                                      guard=args.wall_timeout,
                                      command_wait_timeout=args.command_wait_timeout)
        except ValueError as error:
            print(f'friction_osc_test: {error}', file=sys.stderr)
            return BAD_SCENARIO
    else:
        result = run_scenario(scenario, controller=controller, seed=args.seed,
                              log_path=args.log, guard=args.wall_timeout)
    wall = time.perf_counter() - start
    print_result(result, wall)
    from .report import write_report
    failed = write_outputs('friction_osc_test', (
        (args.junit, lambda path: write_text(path, junit_xml(result))),
        (args.report, lambda path: write_report(result, path))))
    return INCOMPLETE if failed else result.exit_code


def write_text(path: str, text: str) -> None:
    """Write `text` to `path` (UTF-8)."""
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)


def write_outputs(program: str, outputs: Any) -> bool:
    """Write each (path or None, writer(path)); on a failing write one line: True if one failed.

    The paths were checked before the run (`check_arguments`); a disk can still fill up.
    """
    try:
        for path, write in outputs:
            if path:
                write(path)
    except OSError as error:
        print(f'{program}: writing the results failed: {error}', file=sys.stderr)
        return True
    return False


if __name__ == '__main__':
    sys.exit(main())
