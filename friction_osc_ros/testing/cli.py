"""friction_osc_test: run a controller-test scenario, print one line per assessment, exit 0/1/2/3.

    friction_osc_test SCENARIO.yaml [--controller CONTROLLER] [--seed N] [--junit FILE.xml]
                      [--report FILE.html] [--log FILE.mcap]

CONTROLLER is a command that starts a ROS 2 node (any language; run with use_sim_time on an
isolated ROS domain, against sim_node in lockstep), `python:MODULE:NAME` or
`python:MODULE:FACTORY(ARGS)` (a callable `(t, x_measured, v_measured) -> force`, run
in-process without DDS; ARGS are Python literals), or `none` (no control). Exit codes: 0 every
assessment passed, 1 one failed, 2 the scenario or the command line is wrong (one line naming
the key and the file), 3 the run could not complete (the reason is printed; the partial log is
kept).
"""
import argparse
import ast
import importlib
import math
import os
import re
import sys
import time
from typing import Optional

from ..scenario import BAD_SCENARIO, INCOMPLETE, Scenario, ScenarioError, ScenarioResult
from .junit import junit_xml
from .run import run_scenario

_PYTHON = re.compile(r'^python:([A-Za-z_][\w.]*):([A-Za-z_]\w*)(\((.*)\))?$', re.DOTALL)


class UsageError(ValueError):
    """A bad command line (exit 2)."""


def python_controller(spec: str):
    """The callable named by `python:MODULE:NAME` or `python:MODULE:FACTORY(literal args)`."""
    match = _PYTHON.match(spec)
    if match is None:
        raise UsageError(f'--controller {spec!r}: expected python:MODULE:NAME or '
                         'python:MODULE:FACTORY(ARGS)')
    module_name, name, call, args = match.groups()
    try:
        target = getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError) as error:
        raise UsageError(f'--controller {spec!r}: {error}') from None
    if call is not None:
        try:
            values = ast.literal_eval(f'({args},)') if args.strip() else ()
        except (ValueError, SyntaxError):
            raise UsageError(f'--controller {spec!r}: the arguments must be Python literals'
                             ) from None
        if not callable(target):
            raise UsageError(f'--controller {spec!r}: {module_name}.{name} is not callable')
        try:
            target = target(*values)
        except Exception as error:  # the user's factory: any error is a bad command line
            raise UsageError(f'--controller {spec!r}: {error.__class__.__name__}: {error}'
                             ) from None
    if not callable(target):
        what = 'returned' if call is not None else 'is'
        raise UsageError(f'--controller {spec!r}: {module_name}.{name} {what} '
                         f'{type(target).__name__} {target!r:.60}, not a callable '
                         '(t, x, v) -> force')
    return target


def check_arguments(args: argparse.Namespace) -> None:
    """Refuse, before the run, what would fail after it: a bad guard, an unwritable output."""
    timeout = args.wall_timeout
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise UsageError(f'--wall-timeout {timeout!r}: must be a positive number of seconds')
    for flag, path in (('--junit', args.junit), ('--report', args.report), ('--log', args.log)):
        if path is None:
            continue
        folder = os.path.dirname(os.path.abspath(path))
        if os.path.isdir(path):
            raise UsageError(f'{flag} {path!r}: is a folder')
        if not os.path.isdir(folder):
            raise UsageError(f'{flag} {path!r}: the folder {folder!r} does not exist')
        if not os.access(folder, os.W_OK) or (os.path.exists(path)
                                              and not os.access(path, os.W_OK)):
            raise UsageError(f'{flag} {path!r}: not writable')


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    parser = argparse.ArgumentParser(prog='friction_osc_test', description=__doc__.split(
        '\n\n')[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('scenario', help='scenario YAML file')
    parser.add_argument('--controller', default='none',
                        help="a command starting a ROS 2 node, 'python:MODULE:NAME[(ARGS)]' or "
                             "'none' (default)")
    parser.add_argument('--domain', type=int, help='ROS_DOMAIN_ID of a ROS controller run '
                        '(default: a random one, isolated)')
    parser.add_argument('--wall-timeout', type=float, help='wall-clock guard of the run [s], '
                        'positive (default: 60 + 5 x the duration)')
    parser.add_argument('--seed', type=int, help="override the scenario's seed")
    parser.add_argument('--junit', help='write a JUnit XML file')
    parser.add_argument('--report', help='write a self-contained HTML report')
    parser.add_argument('--log', help='write the run as an MCAP log')
    return parser


def print_result(result: ScenarioResult, wall: float) -> None:
    """One line per assessment, then the verdict."""
    for a in result.assessments:
        verdict = {True: 'PASS', False: 'FAIL', None: 'ERROR'}[a.passed]
        expected = '' if a.expected is None else f' (closed form {a.expected:.6g})'
        print(f'{verdict:5} {a.name}: value {a.value:.6g}, limit {a.limit:.6g}, margin '
              f'{a.margin:.6g}{expected} - {a.message}')
    status = {0: 'passed', 1: 'failed', 3: 'incomplete'}[result.exit_code]
    tail = f': {result.message}' if result.message else ''
    print(f'{result.scenario.name}: {status} (seed {result.seed}, '
          f'{result.scenario.duration:g} s simulated in {wall:.2f} s){tail}')


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    ros = args.controller != 'none' and not args.controller.startswith('python:')
    try:
        check_arguments(args)
        scenario = Scenario.load(args.scenario)
        controller = None if args.controller == 'none' or ros else python_controller(
            args.controller)
        if ros and not args.controller.strip():
            raise UsageError('--controller: an empty command')
    except (ScenarioError, UsageError) as error:
        print(f'friction_osc_test: {error}', file=sys.stderr)
        return BAD_SCENARIO
    start = time.perf_counter()
    if ros:
        from .ros_run import run_ros_scenario
        try:
            result = run_ros_scenario(scenario, args.controller, seed=args.seed,
                                      log_path=args.log, domain=args.domain,
                                      guard=args.wall_timeout)
        except ValueError as error:
            print(f'friction_osc_test: {error}', file=sys.stderr)
            return BAD_SCENARIO
    else:
        result = run_scenario(scenario, controller=controller, seed=args.seed,
                              log_path=args.log, guard=args.wall_timeout)
    wall = time.perf_counter() - start
    print_result(result, wall)
    try:
        if args.junit:
            with open(args.junit, 'w', encoding='utf-8') as f:
                f.write(junit_xml(result))
        if args.report:
            from .report import write_report
            write_report(result, args.report)
    except OSError as error:  # checked before the run; a disk can still fill up
        print(f'friction_osc_test: writing the results failed: {error}', file=sys.stderr)
        return INCOMPLETE
    return result.exit_code


if __name__ == '__main__':
    sys.exit(main())
