"""The campaign report: one self-contained HTML file that maps where a controller fails.

The pass rate with its Wilson interval, each assessment's pass rate, a pass/fail map over two
varied keys (the report's `map`, else the two with the largest verdict sensitivity) with the
estimated boundary (`campaign.stats.logistic_boundary`) and, where a closed form decides an
assessment (eqs. 12-14, `scenario.closed_form_margin`), the closed form's boundary over the
simulated verdicts; each assessment's values against its limit; the sensitivity of each
verdict to each key (Spearman); the worst runs with their reproduce commands and reports.
"""
import html
import math
import os
from typing import Any, Optional

import numpy as np

from ..campaign import logistic_boundary, sensitivity, separating_pair, wilson_interval
from ..scenario import ASSESSMENTS, BAD_SCENARIO, closed_form_margin, PASSED, ScenarioError
from ..scenario.overrides import with_overrides
from .campaign import CampaignResult
from .journal import assessment_columns
from .report import _STYLE, _versions, COLOURS, Panel

#: Points per axis of the closed-form boundary's grid.
CLOSED_FORM_GRID = 40


def numeric_columns(result: CampaignResult) -> dict[str, np.ndarray]:
    """The varied keys whose values are numbers, as arrays over the rows."""
    out = {}
    for path in result.campaign.paths:
        values = [r.get(path) for r in result.rows]
        if values and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                          for v in values):
            column = np.array(values, dtype=float)
            if np.ptp(column) > 0:
                out[path] = column
    return out


def _passed(result: CampaignResult, name: Optional[str] = None) -> np.ndarray:
    """1 pass, 0 fail, nan not judged: the run's verdict, or one assessment's."""
    out = []
    for r in result.rows:
        if name is None:
            out.append(math.nan if r['exit_code'] == BAD_SCENARIO
                       else float(r['exit_code'] == PASSED))
        else:
            v = r.get(assessment_columns(name)[3])
            out.append(math.nan if v is None else float(v))
    return np.array(out)


def map_axes(result: CampaignResult) -> Optional[tuple[str, str]]:
    """The campaign's `report.map`, else the two keys that separate pass from fail best."""
    columns = numeric_columns(result)
    if result.campaign.map_axes and all(a in columns for a in result.campaign.map_axes):
        return result.campaign.map_axes
    verdicts = _passed(result)
    return separating_pair(columns, np.nan_to_num(verdicts, nan=0.0)) if columns else None


def closed_form_boundaries(result: CampaignResult, axes: tuple[str, str],
                           columns: dict[str, np.ndarray]
                           ) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """(label, X, Y, margin) of every assessment a closed form decides, over the map's grid.

    The other varied keys are held at their medians (numbers) or first value.
    """
    campaign = result.campaign
    fixed: dict[str, Any] = {}
    for path in campaign.paths:
        if path in axes:
            continue
        fixed[path] = (float(np.median(columns[path])) if path in columns
                       else result.rows[0].get(path))
    xs = np.linspace(columns[axes[0]].min(), columns[axes[0]].max(), CLOSED_FORM_GRID)
    ys = np.linspace(columns[axes[1]].min(), columns[axes[1]].max(), CLOSED_FORM_GRID)
    decided = [i for i, a in enumerate(campaign.scenario.assessments)
               if ASSESSMENTS[a.kind].closed_form is not None]
    if not decided:
        return []
    grid = [[_at(campaign, {**fixed, axes[0]: float(x), axes[1]: float(y)}) for x in xs]
            for y in ys]
    out = []
    for i in decided:
        margin = np.full((len(ys), len(xs)), np.nan)
        label = ''
        for iy, row in enumerate(grid):
            for ix, scenario in enumerate(row):
                found = None if scenario is None else closed_form_margin(
                    scenario.assessments[i], scenario)
                if found is not None:
                    margin[iy, ix], label = found
        if np.isfinite(margin).any() and np.nanmin(margin) < 0 < np.nanmax(margin):
            X, Y = np.meshgrid(xs, ys)
            out.append((f'{campaign.scenario.assessments[i].name}: {label}', X, Y, margin))
    return out


def _at(campaign: Any, values: dict[str, Any]) -> Any:
    try:
        return with_overrides(campaign.scenario, values)
    except ScenarioError:
        return None


def map_panel(result: CampaignResult, columns: dict[str, np.ndarray]) -> Optional[Panel]:
    """The pass/fail map of a campaign's rows over two varied keys (None: fewer than two)."""
    axes = map_axes(result)
    if axes is None:
        return None
    from matplotlib.figure import Figure
    x, y = columns[axes[0]], columns[axes[1]]
    codes = np.array([r['exit_code'] for r in result.rows])
    fig = Figure(figsize=(10.5, 5.5), layout='constrained')
    ax = fig.subplots()
    for code, marker, label, colour in ((0, 'o', 'pass', COLOURS[True]),
                                        (1, 'x', 'fail', COLOURS[False]),
                                        (3, 's', 'incomplete', COLOURS[None]),
                                        (2, '.', 'no valid plant', '#999999')):
        m = codes == code
        if m.any():
            ax.scatter(x[m], y[m], marker=marker, s=22, color=colour, label=f'{label} ({m.sum()})')
    probability = logistic_boundary(x, y, _passed(result))
    gx, gy = np.meshgrid(np.linspace(x.min(), x.max(), 120), np.linspace(y.min(), y.max(), 120))
    if probability is not None:
        p = probability(gx, gy)
        if p.min() < 0.5 < p.max():
            ax.contour(gx, gy, p, levels=[0.5], colors='k', linestyles='--', linewidths=1.2)
            ax.plot([], [], 'k--', label='estimated boundary (logistic P = 0.5)')
    closed = closed_form_boundaries(result, axes, columns)
    for (label, X, Y, margin), colour in zip(closed, ('#0969da', '#8250df', '#bf8700'),
                                             strict=False):
        ax.contour(X, Y, margin, levels=[0.0], colors=colour, linewidths=1.6)
        ax.plot([], [], color=colour, label=f'closed form, {label}')
    ax.set_xlabel(axes[0])
    ax.set_ylabel(axes[1])
    ax.legend(loc='upper left', bbox_to_anchor=(1.02, 1.0), fontsize='x-small')
    ax.set_title('verdicts over the two keys that separate them best' if
                 result.campaign.map_axes is None else 'verdicts over the chosen keys')
    panel = Panel(f'pass/fail map over {axes[0]} and {axes[1]}', fig)
    panel.caption += (f'; closed-form boundaries: {"; ".join(c[0] for c in closed)}'
                      if closed else '')
    return panel


def _histograms(result: CampaignResult) -> list[Panel]:
    from matplotlib.figure import Figure
    panels = []
    for a in result.campaign.scenario.assessments:
        value, limit, _, passed = assessment_columns(a.name)
        values = np.array([r.get(value, math.nan) for r in result.rows], dtype=float)
        verdicts = [r.get(passed) for r in result.rows]
        finite = np.isfinite(values)
        if not finite.any():
            continue
        fig = Figure(figsize=(7.5, 2.8), layout='constrained')
        ax = fig.subplots()
        bins = list(np.histogram_bin_edges(values[finite],
                                           bins=min(40, max(5, int(finite.sum())))))
        for verdict in (True, False):
            m = finite & np.array([v is verdict for v in verdicts])
            if m.any():
                ax.hist(values[m], bins=bins, color=COLOURS[verdict], alpha=0.75,
                        label=f'{"pass" if verdict else "fail"} ({m.sum()})')
        limits = np.array([r.get(limit, math.nan) for r in result.rows], dtype=float)
        if np.isfinite(limits).any():
            ax.axvline(float(np.nanmedian(limits)), color='k', ls='--', label='limit')
        infinite = int(np.sum(np.isinf(values)))
        ax.set_xlabel(f'{a.name}: value' + (f' ({infinite} runs at +-inf not drawn)'
                                             if infinite else ''))
        ax.set_ylabel('runs')
        ax.legend(loc='best', fontsize='x-small')
        panels.append(Panel(f'{a.name}: values against the limit', fig))
    return panels


def _rate_rows(result: CampaignResult) -> str:
    rows = []
    for name, (ok, n) in result.assessment_rates().items():
        low, high = wilson_interval(ok, n)
        rate = ok / n if n else math.nan
        rows.append(f'<tr><td>{html.escape(name)}</td><td>{ok} / {n}</td><td>{rate:.4g}</td>'
                    f'<td>[{low:.4g}, {high:.4g}]</td></tr>')
    return ('<table id="assessments"><tr><th>assessment</th><th>passed</th><th>rate</th>'
            '<th>95 % Wilson</th></tr>' + ''.join(rows) + '</table>')


def _sensitivity_table(result: CampaignResult, columns: dict[str, np.ndarray]) -> str:
    verdicts = [('run verdict', None)] + [(a.name, a.name)
                                          for a in result.campaign.scenario.assessments]
    head = ''.join(f'<th>{html.escape(path)}</th>' for path in columns)
    rows = []
    for label, name in verdicts:
        cells = ''.join(f'<td>{sensitivity(x, _passed(result, name)):.3f}</td>'
                        for x in columns.values())
        rows.append(f'<tr><td>{html.escape(label)}</td>{cells}</tr>')
    return (f'<table id="sensitivity"><tr><th>verdict</th>{head}</tr>{"".join(rows)}</table>'
            '<p>Spearman rank correlation of the verdict (1 pass, 0 fail) with each varied key: '
            '+1 passes grow with the key, -1 they fall, 0 no monotone effect; nan: the key or '
            'the verdict is constant.</p>')


def _worst_table(result: CampaignResult, path: str, count: int = 10) -> str:
    rows = []
    folder = os.path.dirname(os.path.abspath(path))
    for r in result.worst(count):
        failed = [a.name for a in result.campaign.scenario.assessments
                  if r.get(assessment_columns(a.name)[3]) is False]
        report = result.failure_reports.get(r['index'])
        link = (f'<a href="{html.escape(os.path.relpath(report, folder))}">report</a>'
                if report else '')
        rows.append(f'<tr><td>{r["index"]}</td><td>{r["exit_code"]}</td>'
                    f'<td>{html.escape(", ".join(failed) or r["message"])}</td><td>{link}</td>'
                    f'<td><code>{html.escape(result.reproduce_command(r["index"]))}</code></td>'
                    '</tr>')
    if not rows:
        return '<p id="worst">No run failed.</p>'
    return ('<table id="worst"><tr><th>run</th><th>exit</th><th>failed</th><th>report</th>'
            '<th>reproduce</th></tr>' + ''.join(rows) + '</table>')


def write_campaign_report(result: CampaignResult, path: str) -> None:
    """Write the campaign report as one self-contained HTML file."""
    import matplotlib
    matplotlib.use('Agg')
    c = result.campaign
    columns = numeric_columns(result)
    low, high = result.interval()
    status = {0: 'REQUIREMENT MET', 1: 'REQUIREMENT NOT MET', 3: 'INCOMPLETE'}[result.exit_code]
    need = f'pass rate >= {c.pass_rate:g}' + (f' (lower end of the {c.confidence:g} Wilson '
                                              'interval)' if c.confidence else '')
    panels = [p for p in [map_panel(result, columns)] if p is not None] + _histograms(result)
    try:
        with open(c.path, encoding='utf-8') as f:
            source = f.read()
    except OSError:
        source = ''
    invalid = (f' {result.invalid} draws were no valid plant (not counted).'
               if result.invalid else '')
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(c.name)}: {status}</title>
<style>{_STYLE}</style></head><body>
<h1 id="verdict" data-exit="{result.exit_code}">{html.escape(c.name)}: {status}</h1>
<p>{html.escape(c.description)}</p>
<p id="pass-rate" data-passed="{result.passed}" data-runs="{len(result.judged)}"
   data-low="{low:.9g}" data-high="{high:.9g}">{result.passed} of {len(result.judged)} runs
passed: pass rate {result.pass_rate:.4g}, 95 % Wilson interval [{low:.4g}, {high:.4g}];
required: {html.escape(need)}.{html.escape(invalid)} {html.escape(result.message)}</p>
<p>Controller {html.escape(result.controller)}; {c.runs} runs ({c.samples} {c.sampling} samples
x {len(c.grid_points)} grid points, seed {c.seed}, per-run seeds {c.per_run_seeds}) in
{result.wall_time:.1f} s; table {html.escape(os.path.join(result.out, 'runs.parquet'))}.</p>
<p>{html.escape(_versions())}</p>
<h2>Assessments</h2>{_rate_rows(result)}
<h2>Where it fails</h2>{''.join(panel.html() for panel in panels)}
<h2>Sensitivity</h2>{_sensitivity_table(result, columns)}
<h2>Worst runs</h2>{_worst_table(result, path)}
<h2>Campaign</h2><pre>{html.escape(source)}</pre>
<script>window.addEventListener('load', () => {{document.body.dataset.figures =
  [...document.images].filter(i => i.complete && i.naturalWidth > 0).length;}});</script>
</body></html>
"""
    with open(path, 'w', encoding='utf-8') as f:
        f.write(page)
