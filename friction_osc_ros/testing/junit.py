"""JUnit XML of a scenario result (CI systems read it): every assessment a testcase."""
from xml.sax.saxutils import quoteattr

from ..scenario import ScenarioResult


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
    head = (f'<testsuite name={quoteattr(result.scenario.name)} '
            f'tests="{len(result.assessments)}" failures="{failures}" errors="{errors}">')
    props = (f'  <properties><property name="seed" value="{result.seed}"/>'
             f'<property name="exit_code" value="{result.exit_code}"/>'
             f'<property name="message" value={quoteattr(result.message)}/></properties>')
    return '\n'.join(['<?xml version="1.0" encoding="utf-8"?>', '<testsuites>', head, props,
                      *cases, '</testsuite>', '</testsuites>', ''])


def _escape(text: str) -> str:
    return text.replace('&', '&amp;').replace('<', '&lt;').replace('>', '&gt;')

