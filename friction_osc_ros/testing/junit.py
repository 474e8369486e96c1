"""JUnit XML for CI systems: a scenario run (a testcase per assessment), a campaign (per run)."""
import math
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

from ..scenario import ScenarioResult

if TYPE_CHECKING:
    from .campaign import CampaignResult


def junit_xml(result: ScenarioResult) -> str:
    """JUnit XML of a result: every assessment a testcase (not evaluated = error)."""
    cases = []
    for r in result.assessments:
        body = ''
        if r.passed is None:
            body = f'<error message={quoteattr(r.message)}/>'
        elif not r.passed:
            body = f'<failure message={quoteattr(r.message)}/>'
        detail = (f'value={r.value:.9g} limit={r.limit:.9g} margin={r.margin:.9g}'
                  + ('' if r.expected is None else f' expected={r.expected:.9g}'))
        cases.append(f'  <testcase classname={quoteattr(result.scenario.name)} '
                     f'name={quoteattr(r.name)}>{body}<system-out>{_escape(detail)}'
                     '</system-out></testcase>')
    failures = sum(r.passed is False for r in result.assessments)
    errors = sum(r.passed is None for r in result.assessments)
    wall = result.wall_time if math.isfinite(result.wall_time) else 0.0
    head = (f'<testsuite name={quoteattr(result.scenario.name)} '
            f'tests="{len(result.assessments)}" failures="{failures}" errors="{errors}" '
            f'time="{wall:.3f}">')
    props = (f'  <properties><property name="seed" value="{result.seed}"/>'
             f'<property name="exit_code" value="{result.exit_code}"/>'
             f'<property name="message" value={quoteattr(result.message)}/></properties>')
    return '\n'.join(['<?xml version="1.0" encoding="utf-8"?>', '<testsuites>', head, props,
                      *cases, '</testsuite>', '</testsuites>', ''])


def _escape(text: str) -> str:
    return text.replace('&', '&amp;').replace('<', '&lt;').replace('>', '&gt;')



def campaign_junit_xml(result: 'CampaignResult') -> str:
    """JUnit XML of a campaign: a testcase per run, then one for the campaign's requirement."""
    cases = []
    for row in result.rows:
        code, message = row['exit_code'], row['message'] or ''
        failed = [a.name for a in result.campaign.scenario.assessments
                  if row.get(f'{a.name}.passed') is False]
        body = ''
        if code == 1:
            body = f'<failure message={quoteattr("failed: " + ", ".join(failed))}/>'
        elif code in (2, 3):
            body = f'<error message={quoteattr(f"exit {code}: {message}")}/>'
        cases.append(f'  <testcase classname={quoteattr(result.campaign.name)} '
                     f'name="run {row["index"]}" time="{row["wall_time"]:.3f}">{body}'
                     f'<system-out>{_escape(result.reproduce_command(row["index"]))}'
                     '</system-out></testcase>')
    verdict = '' if result.met else (
        f'<failure message={quoteattr(result.summary().splitlines()[0])}/>')
    cases.append(f'  <testcase classname={quoteattr(result.campaign.name)} '
                 f'name="requirement">{verdict}<system-out>{_escape(result.summary())}'
                 '</system-out></testcase>')
    failures = sum(r['exit_code'] == 1 for r in result.rows) + (not result.met)
    errors = sum(r['exit_code'] in (2, 3) for r in result.rows)
    head = (f'<testsuite name={quoteattr(result.campaign.name)} tests="{len(cases)}" '
            f'failures="{failures}" errors="{errors}" time="{result.wall_time:.3f}">')
    return '\n'.join(['<?xml version="1.0" encoding="utf-8"?>', '<testsuites>', head, *cases,
                      '</testsuite>', '</testsuites>', ''])
