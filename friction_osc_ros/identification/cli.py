"""friction_osc_identify: fit the plant's friction law to a bag of a real rig."""
import argparse
import math
import sys
from typing import Optional

import numpy as np

from ..dynamics import EngineMethod, ExitCode
from ..dynamics.params import FIELD_NAMES
from .data import (
    DEFAULT_BASE_VELOCITY_TOPIC,
    DEFAULT_COMMAND_TOPIC,
    DEFAULT_STATE_TOPIC,
    IdentificationError,
)
from .fit import identify, LAW_PARAMETERS, unidentified


def _fixed(text: str) -> dict[str, float]:
    values = {}
    for item in filter(None, (part.strip() for part in text.split(','))):
        name, sep, value = item.partition('=')
        if not sep:
            raise argparse.ArgumentTypeError(f'{item!r} is not NAME=VALUE')
        try:
            number = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{name}: {value!r} is not a number') from None
        if not math.isfinite(number):
            raise argparse.ArgumentTypeError(f'{name}: {value!r} is not finite')
        values[name.strip()] = number
    return values


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    parser = argparse.ArgumentParser(
        prog='friction_osc_identify', description=__doc__ + ' Writes a sim_node parameters '
        'file (--params-file) of the fitted plant.')
    parser.add_argument('log', help='rosbag2 MCAP file (any producer)')
    parser.add_argument('--law', choices=tuple(LAW_PARAMETERS), default='coulomb')
    parser.add_argument('--joint', help='joint name in the JointState (default: its only one)')
    parser.add_argument('--state-topic', default=DEFAULT_STATE_TOPIC,
                        help='sensor_msgs/JointState topic')
    parser.add_argument('--command-topic', default=DEFAULT_COMMAND_TOPIC,
                        help="force input [N]: TOPIC (Float64, or a JointState's effort) or "
                        "TOPIC:FIELD (e.g. /cmd:wrench.force.x); '' = none")
    parser.add_argument('--base-velocity-topic', default=DEFAULT_BASE_VELOCITY_TOPIC,
                        help="belt speed input [m/s], as --command-topic; '' = none (the "
                        'base_velocity parameter); by default a log that carries the belt '
                        'speed in effect (base_velocity/state) gives that')
    parser.add_argument('--from', dest='start', type=float, help='window start [s]')
    parser.add_argument('--to', dest='end', type=float, help='window end [s]')
    parser.add_argument('--fix', type=_fixed, default={},
                        help=f'NAME=VALUE,... held fixed ({", ".join(FIELD_NAMES)}, delay)')
    parser.add_argument('--method', choices=[str(m) for m in EngineMethod], default='switch',
                        help='engine of the rollouts')
    parser.add_argument('--max-delay', type=float, default=0.05, help='input delay bound [s]')
    parser.add_argument('--validation', type=float, default=0.25,
                        help='held-out final fraction of the window')
    parser.add_argument('-o', '--output', default='fitted.yaml', help='parameters file')
    parser.add_argument('--report', help='HTML report (recorded vs simulated, residuals, '
                        'parameters)')
    return parser


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point: 0 on a fit (warnings printed), 1 when one is not identified, 2 on bad input.

    Not identified: a fitted parameter whose standard error is above its value (named).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        fit = identify(args.log, law=args.law, joint=args.joint, state_topic=args.state_topic,
                       command_topic=args.command_topic or None,
                       base_velocity_topic=args.base_velocity_topic or None,
                       start=args.start, end=args.end, fix=args.fix, method=args.method,
                       validation_fraction=args.validation, max_delay=args.max_delay)
    except IdentificationError as error:
        print(f'friction_osc_identify: {error}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    except (np.linalg.LinAlgError, FloatingPointError, ValueError) as error:  # a degenerate fit
        print(f'friction_osc_identify: the data do not determine a fit ({error.__class__.__name__}'
              f': {str(error).splitlines()[0] if str(error) else "degenerate"})', file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        with open(args.output, 'w') as f:
            f.write(fit.parameters_yaml())
        if args.report:
            from .report import write_report
            write_report(fit, args.report)
    except OSError as error:
        print(f'friction_osc_identify: cannot write: {error}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    print(f'{fit.params.friction_law} fit of joint {fit.recording.joint!r} in {fit.seconds:.1f} s'
          f' (NRMSE fit {fit.nrmse_fit:.4g}, validation {fit.nrmse_validation:.4g})')
    for name in fit.free:
        value = fit.delay if name == 'delay' else getattr(fit.params, name)
        print(f'  {name:<18} {value:<14.6g} +- {fit.standard_errors[name]:.3g}')
    for warning in fit.warnings:
        print(f'warning: {warning}', file=sys.stderr)
    print(f'wrote {args.output}' + (f' and {args.report}' if args.report else ''))
    missing = unidentified(fit)
    if missing:  # a fit that does not know: exit 1, naming what it does not know
        print(f'friction_osc_identify: not identified by the data (standard error above the '
              f'value): {"; ".join(missing)}', file=sys.stderr)
        return ExitCode.FAILED
    return ExitCode.PASSED


if __name__ == '__main__':
    sys.exit(main())
