"""The assessment registry's vocabulary: an assessment, its verdict, a kind's row, the registry.

`assessments.py` registers the kinds; the parser, the JSON Schema, the docs and the reports
read the rows (`ASSESSMENTS`).
"""
from dataclasses import dataclass, field
import math
from typing import Any, Callable, Optional

import numpy as np

from ..dynamics import Trajectory

Signals = dict[str, np.ndarray]


@dataclass(frozen=True)
class Assessment:
    """One assessment of a scenario: its `kind`, its name and its options (the row's keys)."""

    kind: str
    name: str
    options: dict


@dataclass(frozen=True)
class AssessmentResult:
    """One verdict: passed (None if it could not be evaluated), measured value, limit, margin.

    `margin` is positive when passing (how far from the limit); `expected` is a closed-form
    value where one exists; `window` the span of simulated time judged.
    """

    name: str
    kind: str
    passed: Optional[bool]
    value: float
    limit: float
    margin: float
    message: str
    expected: Optional[float] = None
    window: tuple[float, float] = (0.0, math.inf)


@dataclass(frozen=True)
class Drawing:
    """What the report draws in a kind's panel.

    `signal`: drawn when the assessment has no `signal` key; `band`: +-tolerance about the
    target (or the reference's value at the window's end); `target`: a line at `target`;
    `limit`: lines at +-`limit`; `mark`: the value is a time, marked from 0 ('time') or from
    the window's start ('from_window'); `peak`: the step's overshoot limit (`below` percent of
    the step past its final value) and the signal's peak.
    """

    signal: str = 'x'
    band: bool = False
    target: bool = False
    limit: bool = False
    mark: Optional[str] = None
    peak: bool = False


#: evaluate(assessment, signals, log, scenario) -> AssessmentResult (a completed run).
Evaluate = Callable[[Assessment, Signals, Trajectory, Any], AssessmentResult]
#: closed_form(assessment, scenario) -> (margin, equation) or None where none applies.
ClosedForm = Callable[[Assessment, Any], Optional[tuple[float, str]]]


@dataclass(frozen=True)
class AssessmentKind:
    """One kind of assessment: everything every part of the package needs of it."""

    name: str
    keys: tuple[str, ...]
    value: str
    passes: str
    evaluate: Evaluate
    optional: tuple[tuple[str, Any], ...] = ()
    choices: tuple[tuple[str, tuple[str, ...]], ...] = ()
    drawing: Drawing = field(default_factory=Drawing)
    #: True if it compares a signal with the scenario's reference (it needs one).
    needs_reference: bool = False
    #: Keys that may be given as a percentage of the step ('2 %'): kept as a fraction, with
    #: `<key>_relative` True.
    percent_keys: tuple[str, ...] = ()
    closed_form: Optional[ClosedForm] = None


#: Keys of an assessment that are non-negative numbers (the others are any finite number).
NON_NEGATIVE_KEYS = ('tolerance', 'below', 'limit', 'hold', 'bound')
#: Every assessment kind by name (besides `kind`, each takes an optional `name`).
ASSESSMENTS: dict[str, AssessmentKind] = {}


def register(kind: AssessmentKind) -> AssessmentKind:
    """Add `kind` to the registry (parsed, judged, drawn, in the schema and the docs)."""
    ASSESSMENTS[kind.name] = kind
    return kind


def result(a: Assessment, passed: bool, value: float, limit: float, margin: float, text: str,
           window: tuple[float, float], expected: Optional[float] = None) -> AssessmentResult:
    """A judged verdict of `a`."""
    return AssessmentResult(a.name, a.kind, bool(passed), float(value), float(limit),
                            float(margin), text, expected, window)


def unjudged(a: Assessment, limit: float, reason: str) -> AssessmentResult:
    """A verdict that could not be evaluated (never a pass)."""
    return AssessmentResult(a.name, a.kind, None, math.nan, limit, math.nan,
                            f'not evaluated: {reason}')


def below(a: Assessment, value: float, text: str,
          window: tuple[float, float], expected: Optional[float] = None) -> AssessmentResult:
    """The verdict of a kind that passes when its value is below `below` (NaN never does)."""
    limit = a.options['below']
    return result(a, value < limit, value, limit, limit - value, text, window, expected)
