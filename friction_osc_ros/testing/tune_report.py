"""The tuning report: one self-contained HTML file of what the tuner tried and what it chose.

The best candidate on the tuning draws and on held-out draws (a tuned pass rate is optimistic:
both are shown), the objective over the candidates in the order they were judged with the best
so far, each gain's effect on the objective, the best candidate's pass/fail map over the
campaign's keys and its failed runs.
"""
import html
import math
from typing import Any

import numpy as np

from .campaign import CampaignResult
from .campaign_report import map_panel, numeric_columns
from .report import _STYLE, _versions, COLOURS, Panel
from .tune import Candidate, TuneResult


def _objective_panel(result: TuneResult) -> Panel:
    from matplotlib.figure import Figure
    c = result.candidates
    number = np.array([x.number for x in c])
    value = np.array([x.objective for x in c], dtype=float)
    loss = np.array([x.loss for x in c], dtype=float)
    sign = -1.0 if result.spec.objective.sense == 'maximize' else 1.0
    fig = Figure(figsize=(10.5, 4.5), layout='constrained')
    ax = fig.subplots()
    ax.plot(number, value, '.', color='#57606a', label='candidate')
    best_so_far = sign * np.minimum.accumulate(np.where(np.isfinite(loss), loss, np.inf))
    ax.step(number, best_so_far, where='post', color=COLOURS[True], label='best so far')
    if result.best is not None:
        ax.plot([result.best.number], [result.best.objective], '*', ms=14,
                color=COLOURS[True], label='chosen')
    if result.held_out is not None and result.best is not None:
        ax.plot([result.best.number], [result.held_out.objective], 'D', color='#0969da',
                label='chosen, held-out draws')
    ax.set_xlabel('candidate (in the order judged)')
    ax.set_ylabel(result.spec.objective.measure)
    ax.legend(fontsize='small')
    return Panel(f'{result.spec.objective.text} over the {len(c)} candidates', fig)


def _gain_panel(result: TuneResult) -> Panel:
    from matplotlib.figure import Figure
    gains = result.spec.gains
    fig = Figure(figsize=(10.5, 3.6), layout='constrained')
    axes = np.atleast_1d(fig.subplots(1, len(gains), sharey=True))
    value = np.array([x.objective for x in result.candidates], dtype=float)
    for ax, gain in zip(axes, gains, strict=True):
        x = np.array([c.gains[gain.name] for c in result.candidates])
        ax.plot(x, value, '.', color='#57606a')
        if result.best is not None:
            ax.plot([result.best.gains[gain.name]], [result.best.objective], '*', ms=14,
                    color=COLOURS[True])
        ax.set_xscale('log' if gain.log else 'linear')
        ax.set_xlim(gain.low, gain.high)
        ax.set_xlabel(gain.name)
    axes[0].set_ylabel(result.spec.objective.measure)
    return Panel("each gain's effect: the objective of every candidate against the gain", fig)


def _verdict_row(label: str, c: Candidate, seed: int, meets: bool) -> str:
    return (f'<tr class="{"pass" if meets else "fail"}"><td>{html.escape(label)}</td>'
            f'<td>{"MEETS" if meets else "DOES NOT MEET"}</td><td>{seed}</td>'
            f'<td>{c.passed} of {c.judged}</td><td>{c.pass_rate:.4g} [{c.pass_rate_low:.4g}, '
            f'{c.pass_rate_high:.4g}]</td><td>{c.objective:.6g}</td></tr>')


def _failures(rows: list[dict[str, Any]], paths: tuple[str, ...], count: int = 10) -> str:
    failed = [r for r in rows if r['exit_code'] in (1, 3)][:count]
    if not failed:
        return '<p>None: every run passed.</p>'
    head = ''.join(f'<th>{html.escape(p)}</th>' for p in paths)
    body = ''.join(
        f'<tr><td>{r["index"]}</td><td>{r["exit_code"]}</td>'
        + ''.join(f'<td>{html.escape(repr(r.get(p)))}</td>' for p in paths)
        + f'<td>{html.escape(str(r["message"]))}</td></tr>' for r in failed)
    return (f'<table id="failures"><tr><th>run</th><th>exit</th>{head}<th>message</th></tr>'
            f'{body}</table>')


def write_tune_report(result: TuneResult, path: str) -> None:
    """Write the tuning report as one self-contained HTML file."""
    import matplotlib
    matplotlib.use('Agg')
    spec = result.spec
    status = {0: 'A CANDIDATE MEETS THE REQUIREMENT', 1: 'NO CANDIDATE MEETS THE REQUIREMENT',
              3: 'INCOMPLETE'}[result.exit_code]
    panels = [_objective_panel(result), _gain_panel(result)] if result.candidates else []
    verdicts = ''
    if result.best is not None:
        best_rows = CampaignResult(spec.campaign, result.best_rows, result.out,
                                   result.best.controller)
        panel = map_panel(best_rows, numeric_columns(best_rows))
        panels += [panel] if panel is not None else []
        verdicts = _verdict_row('tuned draws', result.best, spec.campaign.seed,
                                result.meets(result.best))
        if result.held_out is not None:
            verdicts += _verdict_row('held-out draws', result.held_out, result.held_out_seed,
                                     result.meets(result.held_out))
    chosen = (html.escape(result.best.controller) if result.best is not None else 'none')
    rejudge = html.escape(result.rejudge_command()) if result.held_out is not None else ''
    gains = ''.join(f'<tr><td>{html.escape(g.name)}</td><td>[{g.low:g}, {g.high:g}]</td>'
                    f'<td>{"log" if g.log else "linear"}</td><td>'
                    f'{result.best.gains[g.name] if result.best else math.nan:.6g}</td></tr>'
                    for g in spec.gains)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(spec.name)}: {status}</title>
<style>{_STYLE}</style></head><body>
<h1 id="verdict" data-exit="{result.exit_code}">{html.escape(spec.name)}: {status}</h1>
<p>{html.escape(spec.description)}</p>
<p id="chosen">Chosen: <code>{chosen}</code></p>
<p>{len(result.candidates)} candidates ({spec.optimizer}, seed {spec.seed}, budget
{spec.candidates}) judged over the {spec.campaign.runs} runs of campaign
{html.escape(spec.campaign.name)} (the same draws and seeds for every candidate), objective
{html.escape(spec.objective.text)}{', tie-break ' + html.escape(spec.tie_break.text)
                                   if spec.tie_break else ''}, in {result.wall_time:.1f} s.
{html.escape(result.message)}</p>
<p>{html.escape(_versions())}</p>
<h2>The chosen gains</h2><table id="gains"><tr><th>gain</th><th>range</th><th>scale</th>
<th>chosen</th></tr>{gains}</table>
<h2>Tuned and held out</h2><p>A tuned pass rate is optimistic: the held-out draws (fresh draws
and seeds) are what to expect on another rig of the same uncertainty.</p>
<table id="verdicts"><tr><th>draws</th><th>requirement</th><th>seed</th><th>passed</th>
<th>pass rate [95 % Wilson]</th><th>objective</th></tr>{verdicts}</table>
<p>Re-judge: <code>{rejudge}</code></p>
<h2>Candidates</h2>{''.join(panel.html() for panel in panels)}
<h2>The chosen candidate's failed runs (tuned draws)</h2>
{_failures(result.best_rows, spec.campaign.paths)}
<script>window.addEventListener('load', () => {{document.body.dataset.figures =
  [...document.images].filter(i => i.complete && i.naturalWidth > 0).length;}});</script>
</body></html>
"""
    with open(path, 'w', encoding='utf-8') as f:
        f.write(page)
