"""A self-contained HTML report of a scenario run that diagnoses: verdicts, zoomed panels, inputs.

Per assessment a panel zoomed on its window: the signal, the reference or the target, the
tolerance band or the limit, the measured value marked, the verdict in the panel's frame and
title (colours that do not blend); then the error against the reference, every input (belt
speed, disturbance, reference), the phase portrait, and who ran it: the controller, the wall
time and real-time factor, the exit code. `compare` puts two runs of one scenario side by side.
"""
import base64
import html
import io
import math
import platform
from typing import Any, Optional

import numpy as np
import yaml

from .. import __version__
from ..dynamics import ExitCode, Verdict
from ..plotting.plots import plot_phase_portrait
from ..scenario import (
    AssessmentResult,
    ASSESSMENTS,
    describe_answers,
    reference_of,
    ScenarioResult,
)

COLOURS = {True: '#1a7f37', False: '#cf222e', None: '#6e7781'}


class Panel:
    """One figure of the report: its caption, PNG, the x range its first axes show, the figure."""

    def __init__(self, caption: str, fig: Any, window: Optional[tuple[float, float]] = None):
        self.figure = fig
        buffer = io.BytesIO()
        fig.savefig(buffer, format='png', dpi=90, edgecolor=fig.get_edgecolor())
        self.caption, self.png = caption, base64.b64encode(buffer.getvalue()).decode()
        self.xlim = tuple(float(v) for v in fig.axes[0].get_xlim()) if fig.axes else None
        self.window = window

    def html(self) -> str:
        """The figure element, with its ranges as data attributes (for headless checks)."""
        data = ''
        if self.xlim is not None:
            data += f' data-xlim="{self.xlim[0]:.9g} {self.xlim[1]:.9g}"'
        if self.window is not None:
            data += f' data-window="{self.window[0]:.9g} {self.window[1]:.9g}"'
        return (f'<figure{data}><img alt="{html.escape(self.caption)}" '
                f'src="data:image/png;base64,{self.png}"><figcaption>'
                f'{html.escape(self.caption)}</figcaption></figure>')


def _window(a: AssessmentResult, t: np.ndarray) -> Optional[tuple[float, float]]:
    if not len(t):
        return None
    start, end = a.window
    start, end = max(start, float(t[0])), min(end, float(t[-1]))
    if not (math.isfinite(start) and math.isfinite(end)) or end <= start:
        return float(t[0]), float(t[-1])
    return start, end


def assessment_panel(result: ScenarioResult, a: AssessmentResult) -> Optional[Panel]:
    """The panel of one assessment, zoomed on its window."""
    from matplotlib.figure import Figure
    sig, t = result.signals, result.signals['t']
    window = _window(a, t)
    if window is None:
        return None
    o = next(x.options for x in result.scenario.assessments if x.name == a.name)
    drawing = ASSESSMENTS[a.kind].drawing
    name = o.get('signal') or drawing.signal
    if name not in sig:  # (the run has no such signal: a lockstep run's step timing)
        return None
    y = sig[name].astype(float)
    m = (t >= window[0]) & (t <= window[1])
    fig = Figure(figsize=(7, 2.6), layout='constrained', edgecolor=COLOURS[a.passed],
                 linewidth=4)
    ax = fig.add_subplot()
    ax.plot(t[m], y[m], lw=1.0, color='C0', label=name)
    reference = reference_of(name, sig, result.scenario)
    if reference is not None and np.isfinite(reference[m]).any():
        ax.plot(t[m], reference[m], lw=1.0, ls='--', color='k', label='reference')
    band = o.get('tolerance') if drawing.band else None
    # the judged step's value: the reference inside the window (at its end the next step's)
    inside = m & (t < window[1])
    target = o.get('target', reference[inside][-1] if reference is not None and inside.any()
                   else None)
    before = t < window[0]
    if band is not None and o.get('tolerance_relative') and reference is not None:
        # a percentage of the step: from the reference before the window to the target
        start = reference[before][-1] if before.any() else math.nan
        band = band * abs(target - start) if target is not None else math.nan
    if target is not None and math.isfinite(target):
        if drawing.target:
            ax.axhline(target, color='k', ls='--', lw=0.8, label='target')
        if band is not None and math.isfinite(band):
            ax.axhspan(target - band, target + band, color='#d0d7de', alpha=0.6, lw=0,
                       label=f'+-{band:g}')
            _zoom_on_band(ax, y[m], target, band)
        if drawing.peak and reference is not None and before.any():
            _draw_peak(ax, t[m], y[m], float(reference[before][-1]), target, o['below'])
    if drawing.limit:
        for sign in (1, -1):
            ax.axhline(sign * o['limit'], color=COLOURS[False], ls=':', lw=1.0)
    if drawing.mark is not None and math.isfinite(a.value):
        at = a.value if drawing.mark == 'time' else window[0] + a.value
        ax.axvline(at, color=COLOURS[a.passed], lw=1.5, label=f'value {a.value:.4g} s')
    ax.set_xlim(*window)
    ax.set_xlabel('t [s]')
    ax.set_title(f'{a.name}: {Verdict.of(a.passed)}  (value {a.value:.6g}, limit {a.limit:.6g})',
                 color=COLOURS[a.passed], fontsize='medium', loc='left')
    ax.legend(loc='best', fontsize='x-small')
    return Panel(f'{a.name}: {Verdict.of(a.passed)} - {a.message}', fig, window)


def _zoom_on_band(ax: Any, y: np.ndarray, target: float, band: float) -> None:
    """Y limits of 5 bands about the target where the signal strays further (the band shows)."""
    finite = y[np.isfinite(y)]
    if band > 0 and finite.size and np.max(np.abs(finite - target)) > 5 * band:
        ax.set_ylim(target - 5 * band, target + 5 * band)


def _draw_peak(ax: Any, t: np.ndarray, y: np.ndarray, start: float, target: float,
               below: float) -> None:
    """The overshoot limit (`below` % of the step past its final value) and the peak."""
    if not (math.isfinite(start) and start != target) or not np.isfinite(y).any():
        return
    up = target > start
    limit = target + (1 if up else -1) * below / 100.0 * abs(target - start)
    ax.axhline(limit, color=COLOURS[False], ls=':', lw=1.0, label=f'limit ({below:g} %)')
    k = int(np.nanargmax(y) if up else np.nanargmin(y))
    ax.plot([t[k]], [y[k]], marker='o', ms=5, color=COLOURS[False], ls='none',
            label=f'peak {y[k]:.4g} at {t[k]:.4g} s')


def figures(result: ScenarioResult) -> list[Panel]:
    """The report's figures.

    The assessments' panels, the error, inputs and states, the phase portrait.
    """
    from matplotlib.figure import Figure
    sig, s, out = result.signals, result.scenario, []
    order = {False: 0, None: 1, True: 2}  # the failing first, then those not evaluated
    for a in sorted(result.assessments, key=lambda a: order[a.passed]):
        panel = assessment_panel(result, a)
        if panel is not None:
            out.append(panel)
    t = sig['t']
    if s.has_reference and len(t):
        fig = Figure(figsize=(9, 2.6), layout='constrained')
        ax = fig.add_subplot()
        ax.plot(t, sig['error'], lw=0.8, color='C3', label='error = reference - x [m]')
        if np.isfinite(sig['velocity_error']).any():
            ax.plot(t, sig['velocity_error'], lw=0.8, color='C4',
                    label='velocity error [m/s]')
        ax.axhline(0.0, color='k', lw=0.5)
        ax.set_xlabel('t [s]')
        ax.legend(loc='best', fontsize='small')
        out.append(Panel('The error against the reference', fig))
    fig = Figure(figsize=(9, 8), layout='constrained')
    axes = fig.subplots(4, 1, sharex=True)
    disturbance = np.array([s.disturbance_force.value_at(float(x)) for x in t])
    axes[0].plot(t, sig['base_velocity'], lw=0.9, color='C5', label='belt speed v0 [m/s]')
    if s.has_reference:
        axes[0].plot(t, sig['reference'], lw=0.9, ls='--', color='k', label='reference [m]')
    axes[0].plot(t, disturbance, lw=0.9, color='C6', label='disturbance [N]')
    axes[0].set_ylabel('inputs')
    for ax, (true, measured, label) in zip(axes[1:3], (('x', 'x_measured', 'x [m]'),
                                                      ('v', 'v_measured', "x' [m/s]")),
                                           strict=True):
        ax.plot(t, sig[measured], lw=0.6, color='C1', label='measured')
        ax.plot(t, sig[true], lw=0.9, color='C0', label='true')
        ax.set_ylabel(label)
    axes[3].plot(t, sig['force_command'], lw=0.8, color='C2', label='command')
    axes[3].plot(t, sig['force_applied'], lw=0.8, color='C3', label='applied')
    axes[3].set_ylabel('force [N]')
    axes[3].set_xlabel('t [s]')
    for ax in axes:
        ax.legend(loc='best', fontsize='x-small')
    out.append(Panel('Inputs (belt speed, reference, disturbance); measured against true '
                     'state; command against applied force', fig))
    fig = Figure(figsize=(7, 4.5), layout='constrained')
    plot_phase_portrait(fig.add_subplot(), result.log)
    out.append(Panel('Phase portrait (true state; stick segments in red)', fig))
    return out


def _verdict_rows(result: ScenarioResult) -> str:
    rows = []
    for a in result.assessments:
        verdict = {True: 'pass', False: 'fail', None: 'error'}[a.passed]
        expected = '' if a.expected is None else f'{a.expected:.6g}'
        rows.append(f'<tr class="{verdict}"><td>{html.escape(a.name)}</td><td>{verdict}</td>'
                    f'<td>{a.value:.6g}</td><td>{a.limit:.6g}</td><td>{a.margin:.6g}</td>'
                    f'<td>{expected}</td><td>{html.escape(a.message)}</td></tr>')
    return ('<table class="assessments"><tr><th>assessment</th><th>verdict</th><th>value</th>'
            '<th>limit</th><th>margin</th><th>closed form</th><th>detail</th></tr>'
            + ''.join(rows) + '</table>')


def _run_line(result: ScenarioResult) -> str:
    s = result.scenario
    simulated = float(result.signals['t'][-1]) if len(result.signals['t']) else 0.0
    wall = (f'in {result.wall_time:.2f} s of wall time ({simulated / result.wall_time:.3g}x '
            'real time)' if result.wall_time > 0 else '(wall time not recorded)')
    return (f'Controller {result.controller}; exit code {int(result.exit_code)}; seed '
            f'{result.seed}; {simulated:g} of {s.duration:g} s simulated at {s.step_size:g} s '
            f'steps (controller every {s.controller_period:g} s) {wall} with '
            f'{s.controller_timing} controller timing. '
            + (f'The {describe_answers(result.answers)}. ' if result.answers else '')
            + result.message)


_STYLE = """body{font-family:sans-serif;margin:2em;max-width:75em}
table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.3em .6em}
tr.pass td:nth-child(2){color:#1a7f37;font-weight:bold}
tr.fail td:nth-child(2){color:#cf222e;font-weight:bold}
tr.error td:nth-child(2){color:#6e7781}img{max-width:100%}pre{background:#f6f6f6;padding:1em}
.side{display:flex;flex-wrap:wrap;gap:2em}.side>div{flex:1 1 28em;min-width:0;overflow-x:auto}
td{overflow-wrap:anywhere}"""
_SCRIPT = """<script>/* for headless checks: how many figures decoded */
window.addEventListener('load', () => {document.body.dataset.figures =
  [...document.images].filter(i => i.complete && i.naturalWidth > 0).length;});</script>"""


def _versions() -> str:
    import matplotlib
    import scipy
    return (f'friction_osc_ros {__version__}, Python {platform.python_version()}, '
            f'numpy {np.__version__}, scipy {scipy.__version__}, '
            f'matplotlib {matplotlib.__version__}')


def write_report(result: ScenarioResult, path: str,
                 run: Optional[dict[str, str]] = None) -> None:
    """Write one self-contained HTML file (no external resources).

    `run`: what identifies a campaign's run (its index, seed, drawn values, the command that
    reproduces it), shown beside its verdict. The scenario shown is the one that ran (a
    campaign's or `--set`'s keys set), not only its file.
    """
    import matplotlib
    matplotlib.use('Agg')
    s = result.scenario
    source = yaml.safe_dump(s.portable_source(), sort_keys=False)
    identity = '' if not run else '<table id="campaign-run">' + ''.join(
        f'<tr><th>{html.escape(key)}</th><td><code>{html.escape(value)}</code></td></tr>'
        for key, value in run.items()) + '</table>'
    status = ExitCode(result.exit_code).name
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(s.name)}: {status}</title>
<style>{_STYLE}</style></head><body>
<h1 id="verdict">{html.escape(s.name)}: {status}</h1>
<p>{html.escape(s.description)}</p>
<p id="run">{html.escape(_run_line(result))}</p>
<p>{html.escape(_versions())}</p>
{identity}
{_verdict_rows(result)}
{''.join(panel.html() for panel in figures(result))}
<h2>Scenario</h2><pre>{html.escape(source)}</pre>
{_SCRIPT}
</body></html>
"""
    with open(path, 'w', encoding='utf-8') as f:
        f.write(page)


def write_comparison(a: ScenarioResult, b: ScenarioResult, labels: tuple[str, str],
                     path: str) -> None:
    """Two runs of one scenario in one HTML file.

    Their verdicts side by side, their states, forces and errors overlaid.
    """
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.figure import Figure
    fig = Figure(figsize=(9, 8), layout='constrained')
    axes = fig.subplots(4 if a.scenario.has_reference else 3, 1, sharex=True)
    for result, label, style in ((a, labels[0], '-'), (b, labels[1], '--')):
        sig = result.signals
        rows = [('x', 'x [m]'), ('v', "x' [m/s]"), ('force_applied', 'applied force [N]')]
        if a.scenario.has_reference:
            rows.append(('error', 'error [m]'))
        for ax, (name, unit) in zip(axes, rows, strict=True):
            ax.plot(sig['t'], sig[name], lw=0.9, ls=style, label=label)
            ax.set_ylabel(unit)
    if a.scenario.has_reference:
        axes[0].plot(a.signals['t'], a.signals['reference'], lw=0.8, color='k', ls=':',
                     label='reference')
    axes[-1].set_xlabel('t [s]')
    for ax in axes:
        ax.legend(loc='best', fontsize='x-small')
    panel = Panel(f'{labels[0]} (solid) against {labels[1]} (dashed)', fig)
    sides = ''.join(f'<div><h2>{html.escape(label)}: exit {int(r.exit_code)}</h2>'
                    f'<p>{html.escape(_run_line(r))}</p>{_verdict_rows(r)}</div>'
                    for r, label in ((a, labels[0]), (b, labels[1])))
    head = ''.join(f'<th>{html.escape(label)}</th>' for label in labels)
    differences = (f'<table id="differences"><tr><th>assessment</th>{head}<th>difference</th>'
                   '</tr>') + ''.join(
        f'<tr><td>{html.escape(x.name)}</td><td>{x.value:.6g} ({Verdict.of(x.passed)})</td>'
        f'<td>{y.value:.6g} ({Verdict.of(y.passed)})</td><td>{y.value - x.value:+.6g}</td></tr>'
        for x, y in zip(a.assessments, b.assessments, strict=True)) + '</table>'
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>{html.escape(a.scenario.name)}: {html.escape(labels[0])} vs {html.escape(labels[1])}</title>
<style>{_STYLE}</style></head><body>
<h1 id="verdict">{html.escape(a.scenario.name)}: two runs</h1>
<p>{html.escape(_versions())}</p>
{differences}
<div class="side">{sides}</div>
{panel.html()}
{_SCRIPT}
</body></html>
"""
    with open(path, 'w', encoding='utf-8') as f:
        f.write(page)
