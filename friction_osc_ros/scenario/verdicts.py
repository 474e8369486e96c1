"""Verdicts of a scenario run: assessments judged on its signals, the result, the exit codes.

Pure (no ROS): the in-process and the ROS runner both use them.
"""
from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np

from ..dynamics import closed_form, Event, Trajectory
from .spec import Assessment, Scenario

#: Exit codes of a run (and of `friction_osc_test`).
PASSED, FAILED, BAD_SCENARIO, INCOMPLETE = 0, 1, 2, 3


@dataclass(frozen=True)
class AssessmentResult:
    """One verdict: passed (None if it could not be evaluated), measured value, limit, margin.

    `margin` is positive when passing (how far from the limit); `expected` is a closed-form
    value where one exists.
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


@dataclass
class ScenarioResult:
    """The outcome of a run: verdicts, the recorded motion and every signal on the step grid."""

    scenario: Scenario
    seed: int
    assessments: list[AssessmentResult]
    log: Trajectory
    signals: dict[str, np.ndarray]
    exit_code: int
    message: str = ''
    log_path: Optional[str] = None
    versions: dict[str, str] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """True if the run completed and every assessment passed."""
        return self.exit_code == PASSED


def transitions(signals: dict[str, np.ndarray]) -> list[Event]:
    """Stick/slip transitions at the grid points where the stick flag changes."""
    stick = signals['stick']
    changes = np.flatnonzero(stick[1:] != stick[:-1]) + 1
    return [Event(float(signals['t'][i]), 'stick' if stick[i] else 'slip',
                  float(signals['x'][i]), float(signals['v'][i])) for i in changes]


def not_evaluated(a: Assessment, reason: str) -> AssessmentResult:
    """The result of an assessment that a run which did not complete could not judge."""
    return AssessmentResult(a.name, a.kind, None, math.nan, math.nan, math.nan,
                            f'not evaluated: {reason}')


def _closed_form_stick(scenario: Scenario) -> Optional[tuple[float, float]]:
    """(stick duration, period) of eqs. 12-13 where they hold: Coulomb, unforced, constant v0."""
    p = scenario.params
    if (not p.law_traits.closed_form or p.drive_amplitude != 0 or p.base_velocity <= 0
            or scenario.base_velocity.segments or scenario.disturbance_force.segments
            or scenario.parameter_changes or p.mu_static == p.mu_kinetic):
        return None
    return closed_form.steady_stick_duration(p), closed_form.steady_period(p, 0.0, 0.0)


def evaluate(a: Assessment, signals: dict[str, np.ndarray], log: Trajectory,
             scenario: Scenario) -> AssessmentResult:
    """Judge one assessment on the signals of a completed run."""
    o, t = a.options, signals['t']

    def result(passed: bool, value: float, limit: float, margin: float, text: str,
               window: tuple[float, float], expected: Optional[float] = None
               ) -> AssessmentResult:
        return AssessmentResult(a.name, a.kind, bool(passed), float(value), float(limit),
                                float(margin), text, expected, window)

    if a.kind == 'no_stick_after':
        m = t > o['t']
        stuck = float(np.count_nonzero(signals['stick'][m]) * scenario.step_size)
        return result(stuck == 0, stuck, 0.0, 0.0 - stuck, f'{stuck:.6g} s of stick after '
                      f't = {o["t"]:g} s', (o['t'], t[-1]))
    if a.kind == 'stick_fraction':
        m = t > o['after']
        fraction = float(np.mean(signals['stick'][m])) if m.any() else math.nan
        cf = _closed_form_stick(scenario)
        expected = None if cf is None else cf[0] / cf[1]
        return result(fraction < o['below'], fraction, o['below'], o['below'] - fraction,
                      f'stick fraction {fraction:.6g} after {o["after"]:g} s', (o['after'], t[-1]),
                      expected)
    if a.kind == 'stick_duration':
        durations = [b.t - s.t for s, b in zip(log.events, log.events[1:], strict=False)
                     if s.kind == 'stick' and b.kind == 'slip' and s.t > o['after']]
        cf = _closed_form_stick(scenario)
        if cf is None or not durations:
            why = 'no closed form (eq. 12 needs Coulomb, no drive, a constant belt speed)' \
                if cf is None else 'no complete stick phase in the window'
            return AssessmentResult(a.name, a.kind, None, math.nan, o['tolerance'], math.nan,
                                    f'not evaluated: {why}')
        mean = float(np.mean(durations))
        error = abs(mean - cf[0])
        return result(error <= o['tolerance'], mean, o['tolerance'], o['tolerance'] - error,
                      f'mean stick duration {mean:.6g} s over {len(durations)} phases, eq. 12: '
                      f'{cf[0]:.6g} s', (o['after'], t[-1]), cf[0])
    x = signals[o['signal']].astype(float)
    if a.kind == 'max_abs':
        peak = float(np.nanmax(np.abs(x))) if np.isfinite(x).any() else math.nan
        return result(peak <= o['limit'], peak, o['limit'], o['limit'] - peak,
                      f'max |{o["signal"]}| = {peak:.6g}', (t[0], t[-1]))
    if a.kind == 'rms_error':
        m = (t > o['after']) & np.isfinite(x)
        rms = float(np.sqrt(np.mean((x[m] - o['reference']) ** 2))) if m.any() else math.nan
        return result(rms < o['below'], rms, o['below'], o['below'] - rms,
                      f'rms({o["signal"]} - {o["reference"]:g}) = {rms:.6g} after '
                      f'{o["after"]:g} s', (o['after'], t[-1]))
    if a.kind == 'limit_cycle_amplitude':
        m = (t > o['after']) & np.isfinite(x)
        amplitude = float((x[m].max() - x[m].min()) / 2) if m.any() else math.nan
        return result(amplitude < o['below'], amplitude, o['below'], o['below'] - amplitude,
                      f'half peak-to-peak of {o["signal"]} = {amplitude:.6g} after '
                      f'{o["after"]:g} s', (o['after'], t[-1]))
    # settles: the first time from which the signal stays within tolerance for `hold` seconds
    inside = np.concatenate(([False], np.abs(x - o['target']) <= o['tolerance'], [False]))
    edges = np.flatnonzero(inside[1:] != inside[:-1])  # starts and ends of the runs inside
    hold_steps = int(round(o['hold'] / scenario.step_size))
    settled = next((float(t[a]) for a, b in zip(edges[::2], edges[1::2], strict=True)
                    if b - a > hold_steps), math.inf)
    within = f'{o["signal"]} within {o["tolerance"]:g} of {o["target"]:g}'
    text = (f'{within} from t = {settled:.6g} s for {o["hold"]:g} s' if math.isfinite(settled)
            else f'{within} for {o["hold"]:g} s: never')
    return result(settled <= o['by'], settled, o['by'], o['by'] - settled, text,
                  (0.0, o['by'] + o['hold']))
