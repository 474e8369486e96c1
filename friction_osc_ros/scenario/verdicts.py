"""Verdicts of a scenario run: assessments judged on its signals, the result, the exit codes.

Pure (no ROS): the in-process and the ROS runner both use them.
"""
from dataclasses import dataclass, field
import math
from typing import Any, Callable, Optional

import numpy as np

from ..dynamics import closed_form, Event, Trajectory
from . import metrics
from .spec import Assessment, REFERENCE_KINDS, Scenario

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


@dataclass(repr=False)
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
    #: What controlled the run (a callable's name, a ROS command, 'none'), and how long the
    #: run took [s of wall time].
    controller: str = 'none'
    wall_time: float = math.nan

    @property
    def passed(self) -> bool:
        """True if the run completed and every assessment passed."""
        return self.exit_code == PASSED

    def summary(self) -> str:
        """The verdicts, one line each, then what ended the run and where its log is."""
        word = {True: 'PASS', False: 'FAIL', None: 'ERROR'}
        lines = [f'{self.scenario.name}: exit {self.exit_code} ({len(self.assessments)} '
                 'assessments)']
        lines += [f'  {word[a.passed]} {a.name}: value {a.value:.6g}, limit {a.limit:.6g} - '
                  f'{a.message}' for a in self.assessments]
        if self.message:
            lines.append(f'  {self.message}')
        if self.log_path:
            lines.append(f'  log: {self.log_path}')
        return '\n'.join(lines)

    def __repr__(self) -> str:  # pytest shows it on a failed `assert result.passed`
        return f'<ScenarioResult {self.summary()}>'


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


def judge(signals: dict[str, np.ndarray], log: Trajectory,
          scenario: Scenario) -> tuple[list[AssessmentResult], int]:
    """Every assessment of a completed run, and its exit code: PASSED only if all passed."""
    results = [evaluate(a, signals, log, scenario) for a in scenario.assessments]
    return results, PASSED if all(r.passed for r in results) else FAILED


def _closed_form_stick(scenario: Scenario) -> Optional[tuple[float, float]]:
    """(stick duration, period) of eqs. 12-13 where they hold: Coulomb, unforced, constant v0."""
    p = scenario.params
    if (not p.law_traits.closed_form or p.drive_amplitude != 0 or p.base_velocity <= 0
            or scenario.base_velocity.segments or scenario.disturbance_force.segments
            or scenario.parameter_changes or p.mu_static == p.mu_kinetic):
        return None
    return closed_form.steady_stick_duration(p), closed_form.steady_period(p, 0.0, 0.0)


def closed_form_margin(a: Assessment, scenario: Scenario) -> Optional[tuple[float, str]]:
    """The margin a closed form predicts for `a` on the uncontrolled plant, and its equation.

    Where a closed form decides the outcome (Coulomb, no drive, a constant belt speed, no
    disturbance or parameter change; positive: pass): `stick_fraction` from eqs. 12-13 (the
    limit cycle's stick time over its period), and `no_stick_after`, `stick_count`,
    `stick_time` from eq. 14 (pure slip, never a stick, iff v0 exceeds the critical base
    velocity v0* of the initial point). None where none applies.
    """
    p = scenario.params
    if (not p.law_traits.closed_form or p.drive_amplitude != 0 or p.base_velocity <= 0
            or scenario.base_velocity.segments or scenario.disturbance_force.segments
            or scenario.parameter_changes):
        return None
    if a.kind == 'stick_fraction':
        cf = _closed_form_stick(scenario)
        if cf is None:
            return None
        fraction = cf[0] / cf[1] if not closed_form.in_pure_slip_region(
            p, scenario.initial_position, scenario.initial_velocity) else 0.0
        below = a.options['below']
        return below - fraction, f'eqs. 12-13: stick fraction = {below:g}'
    if a.kind in ('no_stick_after', 'stick_count', 'stick_time'):
        if a.kind != 'no_stick_after' and a.options['below'] <= 0:
            return None
        critical = closed_form.critical_base_velocity(p, scenario.initial_position,
                                                      scenario.initial_velocity)
        return p.base_velocity - critical, 'eq. 14: v0 = v0* (pure slip above)'
    return None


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
        stuck = (float(np.count_nonzero(signals['stick'][m]) * scenario.step_size) if m.any()
                 else math.nan)  # an empty window never passes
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
    if a.kind == 'deadline_misses':
        lateness = signals.get('lateness')
        if lateness is None or not np.isfinite(lateness).any():
            return AssessmentResult(a.name, a.kind, None, math.nan, o['below'], math.nan,
                                    'not evaluated: the run has no step timing (it needs '
                                    '`controller.timing: realtime` against a ROS controller)')
        timed = lateness[np.isfinite(lateness)]
        fraction = float(np.mean(timed > o['bound']))
        return result(fraction < o['below'], fraction, o['below'], o['below'] - fraction,
                      f'{fraction:.4g} of {len(timed)} steps started more than {o["bound"]:g} s '
                      f'late (worst {timed.max() * 1e3:.3g} ms)', (float(t[0]), float(t[-1])))
    end = float(t[-1]) if len(t) else 0.0
    if a.kind in ('stick_count', 'stick_time'):
        before = min(o['before'], end)
        value = (metrics.stick_count(t, signals['stick'], o['after'], before)
                 if a.kind == 'stick_count' else
                 metrics.stick_time(t, signals['stick'], o['after'], before, scenario.step_size))
        what = 'stick phases begun' if a.kind == 'stick_count' else 's stuck'
        return result(value < o['below'], value, o['below'], o['below'] - value,
                      f'{value:.6g} {what} in [{o["after"]:g}, {before:.6g}] s',
                      (o['after'], before))
    if a.kind == 'control_effort':
        u = signals['force_applied'].astype(float)
        value = (metrics.energy(t, u, o['after']) if o['measure'] == 'energy'
                 else metrics.total_variation(t, u, o['after']))
        unit = 'N^2 s' if o['measure'] == 'energy' else 'N'
        return result(value < o['below'], value, o['below'], o['below'] - value,
                      f'{o["measure"]} of the applied force = {value:.6g} {unit} after '
                      f'{o["after"]:g} s', (o['after'], end))
    x = signals[o['signal']].astype(float)
    if a.kind in REFERENCE_KINDS:
        return _against_reference(a, t, x, reference_of(o['signal'], signals, scenario),
                                  scenario, result)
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
        reference = reference_of(o['signal'], signals, scenario)
        if reference is not None and m.any() and np.isfinite(reference[m]).all():
            # about the reference: a mass stuck off target has no cycle, but is not on target
            amplitude = float(np.max(np.abs(x[m] - reference[m])))
            what = f'largest |{o["signal"]} - reference|'
        else:
            amplitude = float((x[m].max() - x[m].min()) / 2) if m.any() else math.nan
            what = f'half peak-to-peak of {o["signal"]}'
        return result(amplitude < o['below'], amplitude, o['below'], o['below'] - amplitude,
                      f'{what} = {amplitude:.6g} after {o["after"]:g} s', (o['after'], t[-1]))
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


def reference_of(signal: str, signals: dict[str, np.ndarray],
                  scenario: Scenario) -> Optional[np.ndarray]:
    """The reference a signal is judged against (None: the scenario gives it none)."""
    if signal in ('x', 'x_measured') and scenario.reference_position is not None:
        return signals['reference']
    if signal in ('v', 'v_measured') and scenario.reference_velocity is not None:
        return signals['reference_velocity']
    if signal in ('error', 'velocity_error'):
        return np.zeros(len(signals['t']))
    return None


def _worst(values: list[float]) -> int:
    """The index of the worst value: NaN first (not judged), then the largest (inf too)."""
    for i, value in enumerate(values):
        if math.isnan(value):
            return i
    return max(range(len(values)), key=lambda i: values[i])


def _against_reference(a: Assessment, t: np.ndarray, y: np.ndarray,
                       reference: Optional[np.ndarray], scenario: Scenario,
                       result: Callable[..., AssessmentResult]) -> AssessmentResult:
    """The assessments that compare a signal with the reference (steps, errors, integrals)."""
    o = a.options
    end = float(t[-1]) if len(t) else 0.0
    if reference is None:
        return AssessmentResult(a.name, a.kind, None, math.nan, o['below'], math.nan,
                                f'not evaluated: {o["signal"]} has no reference in the '
                                'scenario')
    if a.kind in ('overshoot', 'rise_time', 'settling_time'):
        source: Any = (scenario.reference_velocity if o['signal'] in ('v', 'v_measured')
                       else scenario.reference_position)
        steps = source.steps(end) if source is not None else []
        if not steps:
            return AssessmentResult(a.name, a.kind, None, math.nan, o['below'], math.nan,
                                    'not evaluated: the reference has no step')
        if a.kind == 'overshoot':
            values, unit = [metrics.overshoot(t, y, s) for s in steps], '%'
        elif a.kind == 'rise_time':
            values, unit = [metrics.rise_time(t, y, s) for s in steps], 's'
        else:
            values = [metrics.settling_time(t, y, s, o['tolerance']) for s in steps]
            unit = 's'
        worst = _worst(values)
        value, step = values[worst], steps[worst]
        return result(value < o['below'], value, o['below'], o['below'] - value,
                      f'{a.kind.replace("_", " ")} {value:.6g} {unit} of the step '
                      f'{step.r0:g} -> {step.r1:g} at t = {step.at:g} s (the worst of '
                      f'{len(steps)})', (step.at, step.until))
    e = reference - y
    if a.kind == 'steady_state_error':
        value, what = metrics.mean_abs(t, e, o['after']), 'mean |error|'
    elif a.kind == 'tracking_error':
        value = (metrics.rms(t, e, o['after']) if o['measure'] == 'rms'
                 else metrics.max_abs(t, e, o['after']))
        what = f'{o["measure"]} error'
    else:
        value = {'iae': metrics.iae, 'ise': metrics.ise, 'itae': metrics.itae}[a.kind](
            t, e, o['after'])
        what = a.kind.upper()
    return result(value < o['below'], value, o['below'], o['below'] - value,
                  f'{what} of {o["signal"]} = {value:.6g} after {o["after"]:g} s',
                  (o['after'], end))
