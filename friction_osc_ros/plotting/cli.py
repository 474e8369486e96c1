"""phase_portrait: plots of a friction_osc_ros MCAP log (also `python -m ...plotting.cli`)."""
import argparse
import os
import sys
from typing import Optional

from ..analysis.motion import is_forced
from ..dynamics import ExitCode
from ..logs import load_log, LogError, TIME_BASES
from . import plots

#: Every kind; the Poincare section only where there is a forcing phase.
DEFAULT_PLOTS = 'phase,time,hysteresis,poincare,3d'


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    parser = argparse.ArgumentParser(
        prog='phase_portrait', description='Plot a friction_osc_ros MCAP log: phase '
        'portrait, time histories, hysteresis loop, Poincare section, 3-D view.')
    parser.add_argument('log', help='MCAP file (ours, or a rosbag2 MCAP with our topics)')
    parser.add_argument('-o', '--output', help='image file (default: LOG with the format '
                        'suffix); with several --plots and no -o, one file per plot')
    parser.add_argument('--format', choices=('png', 'svg', 'pdf'), help='image format '
                        '(default: from the -o suffix, else png)')
    parser.add_argument('--plots', default=DEFAULT_PLOTS,
                        help=f'comma-separated subset of {",".join(plots.PLOT_KINDS)}')
    parser.add_argument('--from', dest='start', type=float, help='window start [s]')
    parser.add_argument('--to', dest='end', type=float, help='window end [s]')
    parser.add_argument('--time-base', choices=TIME_BASES, default='log',
                        help='message log time or header stamp')
    parser.add_argument('--overlay', action='store_true',
                        help="closed-form curves of the log's parameters (eqs. 9, 11)")
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def _progress_bar(disabled: bool):
    from tqdm import tqdm
    bar = {'bar': None}

    def update(n):
        if bar['bar'] is None:
            bar['bar'] = tqdm(total=n, unit='msg', unit_scale=True, disable=disabled,
                              file=sys.stderr, leave=False)
        else:
            bar['bar'].update(n)

    return update, bar


def render(data, kinds: list[str], path: str, fmt: str, overlay: bool) -> None:
    """Draw `kinds` of `data` into one figure saved at `path`."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.figure import Figure
    # The 3-D view takes two rows: its axis labels need the room.
    rows = {'phase': 1, 'time': 3, 'hysteresis': 1, 'poincare': 1, '3d': 2}
    heights = [rows[k] for k in kinds]
    fig = Figure(figsize=(8, 2.6 * sum(heights) + 0.6), layout='constrained')
    grid = fig.add_gridspec(sum(heights), 1)
    row = 0
    for kind in kinds:
        span = grid[row:row + rows[kind], 0]
        row += rows[kind]
        if kind == 'time':
            sub = span.subgridspec(3, 1)
            axes = [fig.add_subplot(sub[i, 0]) for i in range(3)]
            plots.plot_time_histories(axes, data)
        elif kind == '3d':
            plots.plot_phase_3d(fig.add_subplot(span, projection='3d'), data)
        else:
            ax = fig.add_subplot(span)
            if kind == 'phase':
                plots.plot_phase_portrait(ax, data, overlay=overlay)
            elif kind == 'hysteresis':
                plots.plot_hysteresis(ax, data)
            else:
                plots.plot_poincare(ax, data)
    p = data.params
    if p is not None:
        fig.suptitle(f'{p.friction_law}: $m$ = {p.mass:g} kg, $k$ = {p.stiffness:g} N/m, '
                     f'$F_n$ = {p.normal_force:g} N, $\\mu_s$ = {p.mu_static:g}, '
                     f'$\\mu_k$ = {p.mu_kinetic:g}, $v_0$ = {p.base_velocity:g} m/s, '
                     f'$F_0$ = {p.drive_amplitude:g} N, $\\Omega$ = {p.drive_frequency:g} rad/s',
                     fontsize='small')
    fig.savefig(path, format=fmt, dpi=110)


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point; returns the exit code (0 ok, 2 unreadable log or bad arguments)."""
    args = build_parser().parse_args(argv)
    kinds = [k.strip() for k in args.plots.split(',') if k.strip()]
    unknown = sorted(set(kinds) - set(plots.PLOT_KINDS))
    if unknown or not kinds:
        print(f'phase_portrait: unknown plot kind(s) {unknown}; choose from '
              f'{",".join(plots.PLOT_KINDS)}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    fmt = args.format or (os.path.splitext(args.output)[1].lstrip('.').lower()
                          if args.output else 'png')
    if fmt not in ('png', 'svg', 'pdf'):
        print(f'phase_portrait: unsupported format {fmt!r} (png, svg, pdf)', file=sys.stderr)
        return ExitCode.BAD_INPUT
    update, bar = _progress_bar(args.no_progress or not sys.stderr.isatty())
    try:
        data = load_log(args.log, time_base=args.time_base, start=args.start, end=args.end,
                        progress=update)
    except LogError as error:
        print(f'phase_portrait: {error}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    finally:
        if bar['bar'] is not None:
            bar['bar'].close()
    for warning in data.warnings:
        print(f'phase_portrait: warning: {warning}', file=sys.stderr)
    if 'poincare' in kinds and not is_forced(data):
        kinds.remove('poincare')
        if args.plots != DEFAULT_PLOTS:  # asked for by name: say why it is not there
            print('phase_portrait: warning: an unforced run has no forcing phase: the Poincare '
                  'section is omitted', file=sys.stderr)
        if not kinds:
            return ExitCode.BAD_INPUT
    elif 'poincare' in kinds and not any(e.kind == 'slip' for e in data.events):
        print('phase_portrait: warning: no stick -> slip transitions: Poincare section empty',
              file=sys.stderr)
    output = args.output or os.path.splitext(args.log)[0] + '.' + fmt
    try:
        render(data, kinds, output, fmt, args.overlay)
    except OSError as error:
        print(f'phase_portrait: cannot write {output}: {error.strerror}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    print(output)
    return ExitCode.PASSED


if __name__ == '__main__':
    sys.exit(main())
