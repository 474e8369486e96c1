"""A self-contained HTML report of a scenario run: verdicts, versions and embedded plots."""
import base64
import html
import io
import math
import platform

import numpy as np

from .. import __version__
from ..plotting.plots import plot_phase_portrait
from ..scenario import ScenarioResult


def _png(fig) -> str:
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=90)
    return base64.b64encode(buffer.getvalue()).decode()


def figures(result: ScenarioResult) -> list[tuple[str, str]]:
    """(caption, base64 PNG) of the report's plots."""
    from matplotlib.figure import Figure
    sig, out = result.signals, []
    fig = Figure(figsize=(7, 4.5), layout='constrained')
    plot_phase_portrait(fig.add_subplot(), result.log)
    out.append(('Phase portrait (true state; stick segments in red)', _png(fig)))
    fig = Figure(figsize=(9, 6.5), layout='constrained')
    axes = fig.subplots(3, 1, sharex=True)
    for ax, (true, measured, label) in zip(axes[:2], (('x', 'x_measured', 'x [m]'),
                                                     ('v', 'v_measured', "x' [m/s]")),
                                           strict=True):
        ax.plot(sig['t'], sig[measured], lw=0.6, color='C1', label='measured')
        ax.plot(sig['t'], sig[true], lw=0.9, color='C0', label='true')
        ax.set_ylabel(label)
        ax.legend(loc='best', fontsize='small')
    axes[2].plot(sig['t'], sig['force_command'], lw=0.8, color='C2', label='command')
    axes[2].plot(sig['t'], sig['force_applied'], lw=0.8, color='C3', label='applied')
    axes[2].set_ylabel('force [N]')
    axes[2].set_xlabel('t [s]')
    axes[2].legend(loc='best', fontsize='small')
    for i, a in enumerate(result.assessments):
        start, end = a.window
        end = min(end, float(sig['t'][-1])) if len(sig['t']) else end
        if math.isfinite(start) and math.isfinite(end) and end > start:
            color = {True: 'tab:green', False: 'tab:red', None: 'tab:gray'}[a.passed]
            for ax in axes:
                ax.axvspan(start, end, color=color, alpha=0.06 + 0.02 * (i % 3), lw=0)
    out.append(('Measured against true state, command against applied force; the shaded '
                'spans are the assessment windows (green passed, red failed)', _png(fig)))
    return out


def write_report(result: ScenarioResult, path: str) -> None:
    """Write one self-contained HTML file (no external resources)."""
    import matplotlib
    matplotlib.use('Agg')
    import scipy
    s = result.scenario
    rows = []
    for a in result.assessments:
        verdict = {True: 'pass', False: 'fail', None: 'error'}[a.passed]
        expected = '' if a.expected is None else f'{a.expected:.6g}'
        rows.append(f'<tr class="{verdict}"><td>{html.escape(a.name)}</td><td>{verdict}</td>'
                    f'<td>{a.value:.6g}</td><td>{a.limit:.6g}</td><td>{a.margin:.6g}</td>'
                    f'<td>{expected}</td><td>{html.escape(a.message)}</td></tr>')
    try:
        with open(s.path, encoding='utf-8') as f:
            source = f.read()
    except OSError:
        source = ''
    images = ''.join(f'<figure><img alt="{html.escape(caption)}" '
                     f'src="data:image/png;base64,{data}"><figcaption>'
                     f'{html.escape(caption)}</figcaption></figure>'
                     for caption, data in figures(result))
    status = {0: 'PASSED', 1: 'FAILED', 3: 'INCOMPLETE'}[result.exit_code]
    versions = (f'friction_osc_ros {__version__}, Python {platform.python_version()}, '
                f'numpy {np.__version__}, scipy {scipy.__version__}, '
                f'matplotlib {matplotlib.__version__}')
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(s.name)}: {status}</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:70em}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:.3em .6em}}
tr.pass td:nth-child(2){{color:#070}}tr.fail td:nth-child(2){{color:#b00}}
tr.error td:nth-child(2){{color:#777}}img{{max-width:100%}}pre{{background:#f6f6f6;padding:1em}}
</style></head><body>
<h1 id="verdict">{html.escape(s.name)}: {status}</h1>
<p>{html.escape(s.description)}</p>
<p>Seed {result.seed}; {s.duration:g} s simulated at {s.step_size:g} s steps, controller every
{s.controller_period:g} s. {html.escape(result.message)}</p>
<p>{html.escape(versions)}</p>
<table id="assessments"><tr><th>assessment</th><th>verdict</th><th>value</th><th>limit</th>
<th>margin</th><th>closed form</th><th>detail</th></tr>
{''.join(rows)}</table>
{images}
<h2>Scenario</h2><pre>{html.escape(source)}</pre>
<script>/* for headless checks: how many figures decoded */
window.addEventListener('load', () => {{document.body.dataset.figures =
  [...document.images].filter(i => i.complete && i.naturalWidth > 0).length;}});</script>
</body></html>
"""
    with open(path, 'w', encoding='utf-8') as f:
        f.write(page)
