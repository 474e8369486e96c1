"""Assessment kinds that judge themselves: one row each, as the friction laws' registry.

A row (`AssessmentKind`) holds a kind's keys, what its value is and how it passes (the parser,
the JSON Schema and the docs read them), its evaluation on a completed run, what the report
draws, whether it needs a reference and the closed form that decides it where one does
(eqs. 12-14). `register` adds a kind; nothing else names the kinds.
"""
import math
from typing import Any, Callable, Optional

import numpy as np

from ..dynamics import closed_form, Trajectory
from . import metrics
from .kinds import (
    Assessment,
    AssessmentKind,
    AssessmentResult,
    ASSESSMENTS,
    below,
    Drawing,
    Evaluate,
    register,
    result,
    Signals,
    unjudged,
)


def _end(signals: Signals) -> float:
    t = signals['t']
    return float(t[-1]) if len(t) else 0.0


# ----------------------------------------------------------------------- closed forms
def _closed_form_plant(scenario: Any) -> bool:
    """True where eqs. 12-14 hold: Coulomb, no drive, a constant positive belt speed."""
    p = scenario.params
    return bool(p.law_traits.closed_form and p.drive_amplitude == 0 and p.base_velocity > 0
                and not scenario.base_velocity.segments
                and not scenario.disturbance_force.segments and not scenario.parameter_changes)


def closed_form_stick(scenario: Any) -> Optional[tuple[float, float]]:
    """(stick duration, period) of eqs. 12-13 where they hold (and mu_s != mu_k)."""
    p = scenario.params
    if not _closed_form_plant(scenario) or p.mu_static == p.mu_kinetic:
        return None
    return closed_form.steady_stick_duration(p), closed_form.steady_period(p, 0.0, 0.0)


def _stick_fraction_margin(a: Assessment, scenario: Any) -> Optional[tuple[float, str]]:
    """Eqs. 12-13: the limit cycle's stick time over its period (0 in the pure-slip region)."""
    if not _closed_form_plant(scenario):
        return None
    cf = closed_form_stick(scenario)
    if cf is None:
        return None
    fraction = cf[0] / cf[1] if not closed_form.in_pure_slip_region(
        scenario.params, scenario.initial_position, scenario.initial_velocity) else 0.0
    limit = a.options['below']
    return limit - fraction, f'eqs. 12-13: stick fraction = {limit:g}'


def _pure_slip_margin(a: Assessment, scenario: Any) -> Optional[tuple[float, str]]:
    """Eq. 14: pure slip (never a stick) iff v0 exceeds v0* of the initial point."""
    if not _closed_form_plant(scenario) or (a.kind != 'no_stick_after'
                                            and a.options['below'] <= 0):
        return None
    p = scenario.params
    critical = closed_form.critical_base_velocity(p, scenario.initial_position,
                                                  scenario.initial_velocity)
    return p.base_velocity - critical, 'eq. 14: v0 = v0* (pure slip above)'


# ----------------------------------------------------------------------- stick kinds
def _no_stick_after(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
    after, t = a.options['t'], sig['t']
    m = metrics.window(t, after)
    stuck = (float(np.count_nonzero(sig['stick'][m]) * sc.step_size) if m.any()
             else math.nan)  # an empty window never passes
    return result(a, stuck == 0, stuck, 0.0, 0.0 - stuck, f'{stuck:.6g} s of stick after '
                  f't = {after:g} s', (after, t[-1]))


def _stick_fraction(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
    after, t = a.options['after'], sig['t']
    m = metrics.window(t, after)
    fraction = float(np.mean(sig['stick'][m])) if m.any() else math.nan
    cf = closed_form_stick(sc)
    return below(a, fraction, f'stick fraction {fraction:.6g} after {after:g} s', (after, t[-1]),
                 None if cf is None else cf[0] / cf[1])


def _stick_duration(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
    o = a.options
    durations = [b.t - s.t for s, b in zip(log.events, log.events[1:], strict=False)
                 if s.kind == 'stick' and b.kind == 'slip'
                 and s.t >= o['after'] - metrics.WINDOW_EPS]
    cf = closed_form_stick(sc)
    if cf is None:
        return unjudged(a, o['tolerance'], 'no closed form (eq. 12 needs Coulomb, no drive, a '
                        'constant belt speed)')
    if not durations:
        return unjudged(a, o['tolerance'], 'no complete stick phase in the window')
    mean = float(np.mean(durations))
    error = abs(mean - cf[0])
    return result(a, error <= o['tolerance'], mean, o['tolerance'], o['tolerance'] - error,
                  f'mean stick duration {mean:.6g} s over {len(durations)} phases, eq. 12: '
                  f'{cf[0]:.6g} s', (o['after'], sig['t'][-1]), cf[0])


def _stick_count_or_time(a: Assessment, sig: Signals, log: Trajectory,
                         sc: Any) -> AssessmentResult:
    o, t = a.options, sig['t']
    before = min(o['before'], _end(sig))
    value = (metrics.stick_count(t, sig['stick'], o['after'], before)
             if a.kind == 'stick_count' else
             metrics.stick_time(t, sig['stick'], o['after'], before, sc.step_size))
    what = 'stick phases begun' if a.kind == 'stick_count' else 's stuck'
    return below(a, value, f'{value:.6g} {what} in [{o["after"]:g}, {before:.6g}] s',
                 (o['after'], before))


def _deadline_misses(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
    """A step misses when it started over `bound` late or its command is stale by over it."""
    o, t = a.options, sig['t']
    lateness = sig.get('lateness')
    if lateness is None or not np.isfinite(lateness).any():
        return unjudged(a, o['below'], 'the run has no step timing (it needs `controller.timing: '
                        'realtime` against a ROS controller)')
    timed = np.isfinite(lateness)
    late = lateness[timed] > o['bound']
    ages = sig.get('answer_age')
    stale = (np.zeros(len(late), dtype=bool) if ages is None
             else ages[timed] > sc.controller_period + o['bound'])  # inf: none yet
    fraction = float(np.mean(late | stale))
    return below(a, fraction, f'{fraction:.4g} of {len(late)} steps missed their deadline: '
                 f'{np.count_nonzero(late)} started more than {o["bound"]:g} s late (worst '
                 f'{lateness[timed].max() * 1e3:.3g} ms), {np.count_nonzero(stale)} held a '
                 f'command older than a controller period + {o["bound"]:g} s',
                 (float(t[0]), float(t[-1])))


def _control_effort(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
    o, t = a.options, sig['t']
    u = sig['force_applied'].astype(float)
    value = (metrics.energy(t, u, o['after']) if o['measure'] == 'energy'
             else metrics.total_variation(t, u, o['after']))
    unit = 'N^2 s' if o['measure'] == 'energy' else 'N'
    return below(a, value, f'{o["measure"]} of the applied force = {value:.6g} {unit} after '
                 f'{o["after"]:g} s', (o['after'], _end(sig)))


# ----------------------------------------------------------------------- signal kinds
def reference_of(signal: str, signals: Signals, scenario: Any) -> Optional[np.ndarray]:
    """The reference a signal is judged against (None: the scenario gives it none)."""
    if signal in ('x', 'x_measured') and scenario.reference_position is not None:
        return signals['reference']
    if signal in ('v', 'v_measured') and scenario.reference_velocity is not None:
        return signals['reference_velocity']
    if signal in ('error', 'velocity_error'):
        return np.zeros(len(signals['t']))
    return None


def _max_abs(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
    o, t = a.options, sig['t']
    x = sig[o['signal']].astype(float)
    peak = float(np.nanmax(np.abs(x))) if np.isfinite(x).any() else math.nan
    return result(a, peak <= o['limit'], peak, o['limit'], o['limit'] - peak,
                  f'max |{o["signal"]}| = {peak:.6g}', (t[0], t[-1]))


def _rms_error(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
    o, t = a.options, sig['t']
    x = sig[o['signal']].astype(float)
    m = metrics.window(t, o['after']) & np.isfinite(x)
    rms = float(np.sqrt(np.mean((x[m] - o['reference']) ** 2))) if m.any() else math.nan
    return below(a, rms, f'rms({o["signal"]} - {o["reference"]:g}) = {rms:.6g} after '
                 f'{o["after"]:g} s', (o['after'], t[-1]))


def _limit_cycle_amplitude(a: Assessment, sig: Signals, log: Trajectory,
                           sc: Any) -> AssessmentResult:
    o, t = a.options, sig['t']
    x = sig[o['signal']].astype(float)
    m = metrics.window(t, o['after']) & np.isfinite(x)
    reference = reference_of(o['signal'], sig, sc)
    if reference is not None and m.any() and np.isfinite(reference[m]).all():
        # about the reference: a mass stuck off target has no cycle, but is not on target
        amplitude = float(np.max(np.abs(x[m] - reference[m])))
        what = f'largest |{o["signal"]} - reference|'
    else:
        amplitude = float((x[m].max() - x[m].min()) / 2) if m.any() else math.nan
        what = f'half peak-to-peak of {o["signal"]}'
    return below(a, amplitude, f'{what} = {amplitude:.6g} after {o["after"]:g} s',
                 (o['after'], t[-1]))


def _settles(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
    """The first time from which the signal stays within tolerance for `hold` seconds."""
    o, t = a.options, sig['t']
    x = sig[o['signal']].astype(float)
    inside = np.concatenate(([False], np.abs(x - o['target']) <= o['tolerance'], [False]))
    edges = np.flatnonzero(inside[1:] != inside[:-1])  # starts and ends of the runs inside
    hold_steps = int(round(o['hold'] / sc.step_size))
    settled = next((float(t[i]) for i, j in zip(edges[::2], edges[1::2], strict=True)
                    if j - i > hold_steps), math.inf)
    within = f'{o["signal"]} within {o["tolerance"]:g} of {o["target"]:g}'
    text = (f'{within} from t = {settled:.6g} s for {o["hold"]:g} s' if math.isfinite(settled)
            else f'{within} for {o["hold"]:g} s: never')
    return result(a, settled <= o['by'], settled, o['by'], o['by'] - settled, text,
                  (0.0, o['by'] + o['hold']))


def band_of(o: dict, step: metrics.Step) -> float:
    """The settling band of a step: `tolerance` as given, or its percentage of the step."""
    if o.get('tolerance_relative'):
        return o['tolerance'] * abs(step.r1 - step.r0)
    return o['tolerance']


def _worst(values: list[float]) -> int:
    """The index of the worst value: NaN first (not judged), then the largest (inf too)."""
    for i, value in enumerate(values):
        if math.isnan(value):
            return i
    return max(range(len(values)), key=lambda i: values[i])


def _against_reference(evaluate: Callable[[np.ndarray, np.ndarray, dict], tuple[float, str]]
                       ) -> Evaluate:
    """A kind that judges `reference - signal` from `after` on: (value, what) of the error."""
    def judge(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
        o, t = a.options, sig['t']
        reference = reference_of(o['signal'], sig, sc)
        if reference is None:
            return unjudged(a, o['below'], f'{o["signal"]} has no reference in the scenario')
        value, what = evaluate(t, reference - sig[o['signal']].astype(float), o)
        return below(a, value, f'{what} of {o["signal"]} = {value:.6g} after {o["after"]:g} s',
                     (o['after'], _end(sig)))
    return judge


def _worst_piece(a: Assessment, sig: Signals, sc: Any, pieces: str, none: str,
                 measure: Callable[..., float]) -> Any:
    """(value, piece, count) of the worst step or move of the signal's reference.

    `pieces` names the reference's method ('steps', 'moves'); a verdict where it cannot be
    judged.
    """
    o = a.options
    reference = reference_of(o['signal'], sig, sc)
    if reference is None:
        return unjudged(a, o['below'], f'{o["signal"]} has no reference in the scenario')
    source = (sc.reference_velocity if o['signal'] in ('v', 'v_measured')
              else sc.reference_position)
    found = getattr(source, pieces)(_end(sig)) if source is not None else []
    if not found:
        return unjudged(a, o['below'], none)
    y = sig[o['signal']].astype(float)
    values = [measure(sig['t'], y, reference, piece, o) for piece in found]
    worst = _worst(values)
    return values[worst], found[worst], len(found)


def _per_step(measure: Callable[[np.ndarray, np.ndarray, metrics.Step, dict], float],
              unit: str) -> Evaluate:
    """A kind judged on each step of the reference, the worst step deciding."""
    def judge(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
        worst = _worst_piece(a, sig, sc, 'steps', 'the reference has no step (a planned move '
                             'is judged by following_error and move_settling_time)',
                             lambda t, y, r, step, o: measure(t, y, step, o))
        if isinstance(worst, AssessmentResult):
            return worst
        value, step, count = worst
        what = ('did not reach 90 % of the step' if math.isnan(value) else
                f'{a.kind.replace("_", " ")} {value:.6g} {unit}')
        return below(a, value, f'{what} of the step {step.r0:g} -> {step.r1:g} at t = '
                     f'{step.at:g} s (the worst of {count})', (step.at, step.until))
    return judge


def _per_move(measure: Callable[[np.ndarray, np.ndarray, np.ndarray, metrics.Move, dict],
                                 float], unit: Optional[str], after_move: bool) -> Evaluate:
    """A kind judged on each planned move of the reference, the worst move deciding.

    Judged over the move (ramps, trajectory rows), or from its end (`after_move`). No `unit`:
    the signal's (m, m/s).
    """
    def judge(a: Assessment, sig: Signals, log: Trajectory, sc: Any) -> AssessmentResult:
        worst = _worst_piece(a, sig, sc, 'moves', 'the reference has no planned move (a ramp, '
                             'or trajectory rows that change)', measure)
        if isinstance(worst, AssessmentResult):
            return worst
        value, move, count = worst
        shown = unit or ('m/s' if a.options['signal'] in ('v', 'v_measured', 'velocity_error')
                         else 'm')
        return below(a, value, f'{a.kind.replace("_", " ")} {value:.6g} {shown} of the move '
                     f'{move.r0:g} -> {move.r1:g} over {move.at:g}-{move.end:g} s (the worst of '
                     f'{count})', (move.end, move.until) if after_move else (move.at, move.end))
    return judge


_BELOW = 'passes when the value is below `below` (strictly); NaN (an empty window) never passes'
_STICK = Drawing(signal='stick')
_ERROR = ('signal', 'after', 'below')

for _kind in (
    AssessmentKind('no_stick_after', ('t',), 'time stuck after `t` [s]',
                   'passes when it is 0; NaN (an empty window) never passes', _no_stick_after,
                   drawing=_STICK, closed_form=_pure_slip_margin),
    AssessmentKind('stick_fraction', ('after', 'below'), 'fraction of the steps after `after` '
                   'that stick [1] (eq. 12-13 give the closed form)', _BELOW, _stick_fraction,
                   drawing=_STICK, closed_form=_stick_fraction_margin),
    AssessmentKind('settles', ('signal', 'target', 'tolerance', 'by', 'hold'),
                   'the first time from which |signal - target| <= tolerance holds for `hold` '
                   's [s] (inf: never)', 'passes when it is <= `by`', _settles,
                   drawing=Drawing(band=True, target=True, mark='time')),
    AssessmentKind('max_abs', ('signal', 'limit'), 'max |signal| over the run',
                   'passes when it is <= `limit`', _max_abs, drawing=Drawing(limit=True)),
    AssessmentKind('rms_error', ('signal', 'reference', 'after', 'below'),
                   'rms(signal - reference) after `after` (a constant reference)', _BELOW,
                   _rms_error),
    AssessmentKind('limit_cycle_amplitude', ('signal', 'after', 'below'),
                   'half the peak-to-peak of the signal after `after`; with a reference, the '
                   'largest |signal - reference| there (a mass stuck off target fails)', _BELOW,
                   _limit_cycle_amplitude),
    AssessmentKind('stick_duration', ('after', 'tolerance'), 'mean stick duration after '
                   '`after` [s], against eq. 12', 'passes when |value - eq. 12| <= `tolerance`',
                   _stick_duration, drawing=_STICK),
    AssessmentKind('overshoot', ('signal', 'below'), "the worst overshoot over the reference's "
                   'steps [% of the step] (NaN, failing, where the signal never reached 90 % '
                   'of a step)', _BELOW,
                   _per_step(lambda t, y, s, o: metrics.overshoot(t, y, s), '%'),
                   drawing=Drawing(peak=True), needs_reference=True),
    AssessmentKind('rise_time', ('signal', 'below'), 'the worst 10-90 % rise time over the '
                   "reference's steps [s] (inf: never)", _BELOW,
                   _per_step(lambda t, y, s, o: metrics.rise_time(t, y, s), 's'),
                   drawing=Drawing(mark='from_window'), needs_reference=True),
    AssessmentKind('settling_time', ('signal', 'tolerance', 'below'), 'the worst settling time '
                   "into +-tolerance of each step's final value [s] (inf: not settled at the "
                   "window's end); `tolerance` in the signal's unit, or a percentage of each "
                   "step ('2 %')", _BELOW,
                   _per_step(lambda t, y, s, o: metrics.settling_time(
                       t, y, s, band_of(o, s)), 's'),
                   drawing=Drawing(band=True, mark='from_window'), needs_reference=True,
                   percent_keys=('tolerance',)),
    AssessmentKind('following_error', ('signal', 'below'), 'the worst max |reference - '
                   "signal| while the reference's planned moves run (ramps, trajectory rows "
                   'that change) [unit of the signal]', _BELOW,
                   _per_move(lambda t, y, r, m, o: metrics.following_error(t, y, r, m), None,
                             after_move=False),
                   needs_reference=True),
    AssessmentKind('move_settling_time', ('signal', 'tolerance', 'below'), 'the worst time '
                   "after the end of each planned move to settle into +-tolerance of the move's "
                   "final value [s] (inf: not settled before the reference's next change or the "
                   "end); `tolerance` in the signal's unit, or a percentage of the move ('2 %')",
                   _BELOW, _per_move(lambda t, y, r, m, o: metrics.settling_time(
                       t, y, m.arrival(), band_of(o, m.arrival())), 's', after_move=True),
                   drawing=Drawing(band=True, mark='from_window'), needs_reference=True,
                   percent_keys=('tolerance',)),
    AssessmentKind('steady_state_error', _ERROR, 'mean |reference - signal| after `after`',
                   _BELOW, _against_reference(lambda t, e, o: (
                       metrics.mean_abs(t, e, o['after']), 'mean |error|')),
                   needs_reference=True),
    AssessmentKind('tracking_error', _ERROR, 'rms (or max) of reference - signal after '
                   '`after`', _BELOW, _against_reference(lambda t, e, o: (
                       (metrics.rms if o['measure'] == 'rms' else metrics.max_abs)(
                           t, e, o['after']), f'{o["measure"]} error')),
                   optional=(('measure', 'rms'),), choices=(('measure', ('rms', 'max')),),
                   needs_reference=True),
    AssessmentKind('iae', _ERROR, 'integral of |reference - signal| dt from `after` on', _BELOW,
                   _against_reference(lambda t, e, o: (metrics.iae(t, e, o['after']), 'IAE')),
                   needs_reference=True),
    AssessmentKind('ise', _ERROR, 'integral of (reference - signal)^2 dt from `after` on',
                   _BELOW,
                   _against_reference(lambda t, e, o: (metrics.ise(t, e, o['after']), 'ISE')),
                   needs_reference=True),
    AssessmentKind('itae', _ERROR, 'integral of (t - after) |reference - signal| dt from '
                   '`after` on', _BELOW,
                   _against_reference(lambda t, e, o: (metrics.itae(t, e, o['after']), 'ITAE')),
                   needs_reference=True),
    AssessmentKind('control_effort', ('after', 'below'), 'the applied force from `after` on: '
                   'energy, the integral of u^2 dt [N^2 s], or its total variation, sum |du| '
                   '[N]', _BELOW, _control_effort, optional=(('measure', 'energy'),),
                   choices=(('measure', ('energy', 'total_variation')),),
                   drawing=Drawing(signal='force_applied')),
    AssessmentKind('stick_count', ('after', 'below'), 'stick phases that begin in (after, '
                   'before] [1]', _BELOW, _stick_count_or_time,
                   optional=(('before', math.inf),), drawing=_STICK,
                   closed_form=_pure_slip_margin),
    AssessmentKind('stick_time', ('after', 'below'), 'time stuck in [after, before] [s]',
                   _BELOW, _stick_count_or_time, optional=(('before', math.inf),),
                   drawing=_STICK, closed_form=_pure_slip_margin),
    AssessmentKind('deadline_misses', ('bound', 'below'), "the fraction of the plant's steps "
                   'that missed their deadline [1]: started more than `bound` [s] late, or held '
                   'a command older than a controller period + `bound` (a run with '
                   '`controller.timing: realtime` against a ROS controller; not evaluated, so '
                   "never passing, without the plant's step timing)", _BELOW, _deadline_misses,
                   drawing=Drawing(signal='lateness')),
):
    register(_kind)


def closed_form_margin(a: Assessment, scenario: Any) -> Optional[tuple[float, str]]:
    """The margin a closed form predicts for `a` on the uncontrolled plant, and its equation.

    Positive: pass. None where no closed form decides the kind on this scenario.
    """
    row = ASSESSMENTS[a.kind]
    return None if row.closed_form is None else row.closed_form(a, scenario)


def evaluate(a: Assessment, signals: Signals, log: Trajectory, scenario: Any
             ) -> AssessmentResult:
    """Judge one assessment on the signals of a completed run (its row's evaluation)."""
    return ASSESSMENTS[a.kind].evaluate(a, signals, log, scenario)
