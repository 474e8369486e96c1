"""Output-error identification of the oscillator by multiple shooting (pure numpy/scipy).

The fitting window is cut into segments; each segment's initial state (x, x') is a decision
variable beside the model's parameters and the input delay, its rollout under the recorded
inputs (held, shifted by the delay) is compared with the measured states, and the state at its
end is tied to the next segment's initial state by continuity residuals (Bock's multiple
shooting: a wrong guess cannot drift across the whole record). scipy's bounded trust-region
least squares solves it, with finite differences grouped by the Jacobian's sparsity (one
rollout per parameter, four for all the segment states), then polishes the optimum. Standard
errors and correlations are covariance.py's sandwich (residuals that correlate widen them).
"""
from dataclasses import dataclass, field
import math
import time
from typing import Any, Optional

import numpy as np
from scipy.optimize import least_squares

from ..dynamics import (
    OscillatorParams,
)
from ..dynamics.params import FIELD_NAMES
from .covariance import parameter_covariance, physical
from .data import (
    DEFAULT_BASE_VELOCITY_TOPIC,
    DEFAULT_COMMAND_TOPIC,
    DEFAULT_STATE_TOPIC,
    IdentificationError,
    read_recording,
    recorded_params,
    Recording,
    Series,
)
from .guess import _Features, _features, _initial_guess
from .problem import DIFF_STEP, LUGRE_DIFF_STEP, ShootingProblem
from .uncertainty import uncertainty_yaml

#: The parameters fitted for each law (normal_force stays fixed: only mu Fn is identifiable).
LAW_PARAMETERS = {
    'coulomb': ('mass', 'stiffness', 'mu_kinetic', 'mu_static'),
    'exponential': ('mass', 'stiffness', 'mu_kinetic', 'mu_static', 'decay'),
    'stribeck': ('mass', 'stiffness', 'mu_kinetic', 'mu_static', 'stribeck_velocity',
                 'viscous_damping'),
    'lugre': ('mass', 'stiffness', 'mu_kinetic', 'mu_static', 'stribeck_velocity',
              'viscous_damping', 'bristle_stiffness', 'bristle_damping'),
}


@dataclass
class Fit:
    """What `identify` found.

    Attributes
    ----------
    params : OscillatorParams
        The fitted model (fixed fields as given or recorded).
    free : tuple of str
        The fitted parameter names (and 'delay' when fitted).
    standard_errors : dict
        One standard error per free name (inf where the data cannot pin it).
    correlation : ndarray
        Correlation matrix over `free`.
    delay : float
        The input delay [s] (the plant responds to an input `delay` after its stamp).
    nrmse_fit, nrmse_validation : float
        RMS position error over the standard deviation of the measured position: on the
        fitting window (the shooting segments) and on the held-out window (segments of the same
        length started from the smoothed measured state); nan without a validation window.
    warnings : list of str
        Parameters the data cannot pin (zero, singular or ill-conditioned Jacobian, correlation
        above 0.99, a bound hit), and what the data lacked.
    """

    params: OscillatorParams
    free: tuple[str, ...]
    standard_errors: dict[str, float]
    correlation: np.ndarray
    delay: float
    nrmse_fit: float
    nrmse_validation: float
    warnings: list[str]
    recording: Recording
    method: str
    windows: dict[str, tuple[float, float]]
    curves: dict[str, np.ndarray] = field(default_factory=dict)
    iterations: int = 0
    seconds: float = 0.0

    def parameters_yaml(self, node: str = '/**') -> str:
        """A sim_node parameters file of the fitted plant (``--params-file``)."""
        lines = [f'# friction_osc_identify: {self.params.friction_law} law fitted to '
                 f'{self.recording.topics["state"]} joint {self.recording.joint!r}',
                 f'# input delay {self.delay:.6g} s (not a sim_node parameter: the plant '
                 'responds at once); NRMSE fit '
                 f'{self.nrmse_fit:.4g}, validation {self.nrmse_validation:.4g}',
                 f'{node}:', '  ros__parameters:']
        for name in FIELD_NAMES:
            value = getattr(self.params, name)
            error = self.standard_errors.get(name)
            note = f'  # +- {error:.3g}' if error is not None else ''
            text = f"'{value}'" if isinstance(value, str) else repr(float(value))
            lines.append(f'    {name}: {text}{note}')
        values = {name: self.delay if name == 'delay' else float(getattr(self.params, name))
                  for name in self.free}
        return '\n'.join(lines) + '\n' + uncertainty_yaml(self.free, values, self.correlation,
                                                          self.standard_errors)


# ----------------------------------------------------------------- identify
def identify(source: Any, law: str = 'coulomb', joint: Optional[str] = None,
             state_topic: str = DEFAULT_STATE_TOPIC,
             command_topic: Optional[str] = DEFAULT_COMMAND_TOPIC,
             base_velocity_topic: Optional[str] = DEFAULT_BASE_VELOCITY_TOPIC,
             start: Optional[float] = None, end: Optional[float] = None,
             fix: Optional[dict[str, float]] = None, initial: Optional[OscillatorParams] = None,
             method: str = 'switch', validation_fraction: float = 0.25,
             segment: Optional[float] = None, max_delay: float = 0.05,
             max_iterations: int = 100) -> Fit:
    """Fit the oscillator with friction law `law` to a recorded rig.

    Parameters
    ----------
    source : str or Recording
        A rosbag2 MCAP path (read with `read_recording` and the topic arguments) or a
        `Recording`.
    joint, state_topic, command_topic, base_velocity_topic, start, end
        As `read_recording` (unused with a `Recording`).
    law : {'coulomb', 'exponential', 'stribeck', 'lugre'}
        The friction law to fit (`LAW_PARAMETERS` lists what is fitted).
    fix : dict, optional
        Parameters held at given values (any OscillatorParams field, or 'delay' [s]).
    initial : OscillatorParams, optional
        Where the fixed fields and unfitted defaults come from (default: the bag's recorded
        parameters, else the defaults). normal_force is always fixed (only mu Fn shows).
    method : {'switch', 'event'}
        The engine of the rollouts (LuGre has its own).
    validation_fraction : float
        The final part of the window held out for validation (0: none).
    segment : float, optional
        Shooting segment length [s] (default: one natural period of the initial guess, at
        least 50 samples).
    max_delay : float
        Upper bound of the input delay [s].
    max_iterations : int
        Function evaluations of each solver stage (the solve, each polish).

    Raises
    ------
    IdentificationError
        Unusable data or arguments (one-line message).
    """
    began = time.perf_counter()
    if law not in LAW_PARAMETERS:
        raise IdentificationError(f'law must be one of {tuple(LAW_PARAMETERS)}, got {law!r}')
    if not 0.0 <= validation_fraction < 0.9:
        raise IdentificationError('validation_fraction must be in [0, 0.9)')
    fix = dict(fix or {})
    unknown = set(fix) - set(FIELD_NAMES) - {'delay'}
    if unknown:
        raise IdentificationError(f'--fix: unknown parameter(s) {", ".join(sorted(unknown))} '
                                  f'(known: {", ".join(FIELD_NAMES)}, delay)')
    rec = source if isinstance(source, Recording) else read_recording(
        source, joint, state_topic, command_topic, base_velocity_topic, start, end)
    notes = list(rec.warnings)
    base = _base_params(initial or recorded_params(rec) or OscillatorParams(), law, fix)
    feats = _features(rec, base.base_velocity)
    names = _free_parameters(rec, base, law, fix, feats, notes)
    guess, delay0 = _initial_guess(rec, base, feats, names, max_delay, fix, notes)
    if base.law_traits.bristles:  # steady LuGre slip is Stribeck's: its (fast, robust) fit first
        guess, delay0 = _stribeck_start(rec, base, names, fix, method, segment, max_delay)
    stop, step, starts = _segments(rec, guess, segment, validation_fraction, notes)
    problem = ShootingProblem(rec, guess, names, 'delay' not in fix,
                              float(fix.get('delay', delay0)), max_delay, starts, stop,
                              feats.sigma_x, feats.sigma_v, method)
    result = _solve(problem, guess, delay0, feats, starts, max_iterations)
    p, delay = problem.to_params(result.x[:problem.n_global])
    free = names + (('delay',) if problem.fit_delay else ())
    errors, correlation, diagnostics = parameter_covariance(problem, result, free)
    notes += diagnostics + _pinning_notes(free, {n: delay if n == 'delay' else float(
        getattr(p, n)) for n in free}, errors) + _solution_notes(problem, result, free)
    curves, nrmse_fit, nrmse_validation = _curves(problem, result, p, delay, feats, step)
    notes.extend(_quality_warnings(nrmse_fit, nrmse_validation, feats, names))
    return Fit(params=p, free=free, standard_errors=errors, correlation=correlation,
               delay=delay, nrmse_fit=nrmse_fit, nrmse_validation=nrmse_validation,
               warnings=notes, recording=rec, method=method,
               windows={'fit': (float(rec.t[starts[0]]), float(rec.t[stop])),
                        'validation': (float(rec.t[stop]), float(rec.t[-1]))},
               curves=curves, iterations=int(result.nfev),
               seconds=time.perf_counter() - began)


def _base_params(base: OscillatorParams, law: str, fix: dict[str, float]) -> OscillatorParams:
    """`base` with the law to fit and the fixed values (IdentificationError: a bad --fix)."""
    try:
        return base.replace(friction_law=law, **{k: v for k, v in fix.items() if k != 'delay'})
    except ValueError as error:
        raise IdentificationError(f'--fix: {error}') from None


def _stribeck_start(rec: Recording, base: OscillatorParams, names: tuple[str, ...],
                    fix: dict[str, float], method: str, segment: Optional[float],
                    max_delay: float) -> tuple[OscillatorParams, float]:
    """A LuGre fit's start: the Stribeck fit of the same data (its steady slip), and delay."""
    stribeck = identify(rec, law='stribeck',
                        fix={k: v for k, v in fix.items() if k in FIELD_NAMES
                             and k not in ('bristle_stiffness', 'bristle_damping')
                             or k == 'delay'},
                        initial=base, method=method, validation_fraction=0.0,
                        segment=segment, max_delay=max_delay)
    return base.replace(**{n: getattr(stribeck.params, n) for n in names
                           if n in LAW_PARAMETERS['stribeck']}), stribeck.delay


def _segments(rec: Recording, guess: OscillatorParams, segment: Optional[float],
              validation_fraction: float, notes: list[str]) -> tuple[int, int, np.ndarray]:
    """(last fitted sample, samples per shooting segment, the segments' first samples)."""
    n = len(rec.t)
    stop = n - 1 if validation_fraction == 0 else int(round(n * (1 - validation_fraction)))
    period = 2 * math.pi / guess.omega
    length = segment if segment is not None else period
    step = max(50, int(round(length / rec.period)))
    starts = np.arange(0, max(stop - step // 2, 1), step)
    if stop - starts[0] < 2 * step or period > rec.t[stop] - rec.t[0]:
        notes.append(f'the fitting window ({rec.t[stop] - rec.t[0]:.3g} s) is shorter than a '
                     f'natural period ({period:.3g} s) or two segments: the data are unlikely '
                     'to pin the parameters')
    return stop, step, starts


def _curves(problem: ShootingProblem, result: Any, p: OscillatorParams, delay: float,
            feats: '_Features', step: int) -> tuple[dict[str, np.ndarray], float, float]:
    """The fitted and validation curves, and their normalised rms errors."""
    rec, starts, stop = problem.recording, problem.starts, problem.stop
    fit_curves = _shooting_curves(problem, result.x, p, delay)
    nrmse_fit = _nrmse(fit_curves[1], rec.x[starts[0]:stop + 1])
    validation = _validation(problem, feats, p, delay, step) if stop < len(rec.t) - 1 else None
    nrmse_validation = math.nan if validation is None else _nrmse(validation[1],
                                                                  rec.x[stop:])
    curves = {'t': rec.t, 'x': rec.x, 'fit_t': fit_curves[0], 'fit_x': fit_curves[1]}
    if validation is not None:
        curves.update(validation_t=validation[0], validation_x=validation[1])
    return curves, nrmse_fit, nrmse_validation


def _free_parameters(rec: Recording, base: OscillatorParams, law: str, fix: dict[str, float],
                     feats: '_Features', notes: list[str]) -> tuple[str, ...]:
    """The parameters of `law` the data can pin (the others noted, held at `base`)."""
    names = tuple(n for n in LAW_PARAMETERS[law] if n not in fix)
    if 'mass' in names and not rec.force.varies:
        names = tuple(n for n in names if n != 'mass')
        notes.append(f'mass cannot be identified without a varying force input: fixed at '
                     f'{base.mass:g} kg (use --fix mass=...)')
    if base.law_traits.bristles and 'bristle_damping' in names and 'viscous_damping' not in names \
            and base.viscous_damping == 0:
        notes.append('bristle_damping is bounded by sigma_2 F_C / (F_S - F_C) = 0 '
                     '(viscous_damping fixed at 0)')
    presliding = base.mu_static * base.normal_force / base.bristle_stiffness
    bristles = [n for n in ('bristle_stiffness', 'bristle_damping') if n in names]
    if bristles and presliding < feats.sigma_x:
        names = tuple(n for n in names if n not in bristles)
        notes.append(f'{" and ".join(bristles)} fixed at {base.bristle_stiffness:g} N/m, '
                     f'{base.bristle_damping:g} N s/m: the presliding displacement F_S/sigma_0 '
                     f'= {presliding:.3g} m is below the position noise {feats.sigma_x:.3g} m, '
                     'so the data cannot pin them (--fix them, or record finer positions)')
    if not feats.stick.any() and 'mu_static' in names:
        notes.append('no stick phase in the data: mu_static (the breakaway level) cannot be '
                     'identified from it')
    return names


def _solve(problem: ShootingProblem, guess: OscillatorParams, delay0: float, feats: '_Features',
           starts: np.ndarray, max_iterations: int) -> Any:
    """The least-squares solution of the multiple-shooting problem (scipy's trf, sparse)."""
    low, high = problem.bounds()
    theta0 = problem.from_params(guess)
    if problem.fit_delay:
        theta0 = np.concatenate((theta0, [delay0]))
    margin = 1e-9 * (high - low)
    theta0 = np.clip(theta0, low + margin, high - margin)
    states0 = np.column_stack((feats.x[starts], feats.v[starts])).ravel()
    if 'mu_static' in problem.names:  # the breakaway level moves events: a coarse scan first
        theta0 = _scan_static(problem, theta0, states0, low, high)
    z0 = np.concatenate((theta0, states0))
    z_low = np.concatenate((low, np.full(len(states0), -np.inf)))
    z_high = np.concatenate((high, np.full(len(states0), np.inf)))
    step = LUGRE_DIFF_STEP if problem.base.law_traits.bristles else DIFF_STEP
    options = dict(jac=lambda z: problem.jacobian(z, step, z_high),
                   bounds=(z_low, z_high), x_scale=1.0, max_nfev=max_iterations, method='trf',
                   tr_solver='exact')
    result = least_squares(problem.residuals, z0, **options)
    evaluations = result.nfev
    for _ in range(MAX_POLISHES):  # a fresh trust region steps on where the last one stalled
        polished = least_squares(problem.residuals, result.x, **options)
        evaluations += polished.nfev
        improved = polished.cost < result.cost - POLISH_GAIN
        if polished.cost <= result.cost:
            result = polished
        if not improved:
            break
    result.nfev = evaluations
    return result


#: The solver's restarts from its own optimum, and the cost gain that earns another one (the
#: cost is half the chi-square of the noise-scaled residuals: 0.01 moves a parameter by about
#: a tenth of its standard error). Stick-slip makes the cost kinked (a breakaway moves with
#: mu_s); scipy's trust region stops on such a kink as converged (xtol) while the optimum lies
#: a few per mille further along the weakly pinned direction (mass, stiffness and mu together):
#: the fit was then tens of its standard errors from the truth. The unknowns are unscaled
#: (x_scale 1: log10 of the wide-ranging ones); scaling by the Jacobian stalled more often.
MAX_POLISHES, POLISH_GAIN = 4, 0.01


#: The multiples of the guessed mu_s - mu_k gap `_scan_static` tries: coarse, and fine near the
#: guess (a breakaway that the spring force only just reaches is lost by a gap 3 % too wide).
SCAN_FACTORS = (0.25, 0.5, 0.75, *np.round(np.linspace(0.8, 1.2, 17), 3).tolist(), 1.5, 2.0, 3.0)


def _scan_static(problem: ShootingProblem, theta: np.ndarray, states: np.ndarray, low: np.ndarray,
                 high: np.ndarray) -> np.ndarray:
    """theta with the mu_s - mu_k gap that fits best among multiples of the guess.

    The cost is flat in mu_s wherever no stick phase ends differently, so a local method can
    stall far from the answer; a few rollouts find the right basin.
    """
    i = problem.names.index('mu_static')
    gap = max(theta[i], 0.05 * max(problem.base.mu_kinetic, 0.01))
    best = (math.inf, theta)
    for factor in SCAN_FACTORS:
        trial = theta.copy()
        trial[i] = min(max(gap * factor, low[i] + 1e-9), high[i] - 1e-9)
        cost = float(np.sum(problem.residuals(np.concatenate((trial, states))) ** 2))
        if cost < best[0]:
            best = (cost, trial)
    return best[1]


def _nrmse(simulated: np.ndarray, measured: np.ndarray) -> float:
    spread = float(np.std(measured))
    return float(np.sqrt(np.mean((simulated - measured) ** 2)) / spread) if spread > 0 \
        else math.nan


#: Validation error above this multiple of the fit error, and above `VALIDATION_FLOOR` (1 % of
#: the position's spread: a validation segment starts from the smoothed measured state, whose
#: error alone is several times a fit at the noise floor), says the model does not generalise.
VALIDATION_RATIO, VALIDATION_FLOOR = 3.0, 0.01
#: Fewer breakaways than this leave mu_static resting on a handful of events.
MIN_BREAKAWAYS = 5


def _quality_warnings(nrmse_fit: float, nrmse_validation: float, feats: '_Features',
                      names: tuple[str, ...]) -> list[str]:
    """What the fit's own figures say it does not know."""
    notes = []
    if not math.isfinite(nrmse_fit):
        notes.append('the fit error is not finite: the fitted model did not follow the record')
    if math.isfinite(nrmse_validation) and nrmse_validation > max(
            VALIDATION_FLOOR, VALIDATION_RATIO * nrmse_fit):
        notes.append(f'the validation error (NRMSE {nrmse_validation:.3g}) is '
                     f'{nrmse_validation / max(nrmse_fit, 1e-12):.3g}x the fit error '
                     f'({nrmse_fit:.3g}): the model does not predict the held-out data '
                     '(a wrong law, inputs the log does not carry, or a closed loop)')
    breakaways = int(np.count_nonzero(feats.stick[:-1] & ~feats.stick[1:]))
    if 'mu_static' in names and 0 < breakaways < MIN_BREAKAWAYS:
        notes.append(f'mu_static rests on {breakaways} breakaway(s): its standard error '
                     'understates what so few events can tell')
    return notes


def _shooting_curves(problem: ShootingProblem, z: np.ndarray, p: OscillatorParams,
                     delay: float) -> tuple[np.ndarray, np.ndarray]:
    states = z[problem.n_global:].reshape(-1, 2)
    ends = list(problem.starts[1:]) + [problem.stop]
    ts, xs = [], []
    for s, (a, b) in enumerate(zip(problem.starts, ends, strict=True)):
        x, _ = problem.rollout(p, delay, a, b, states[s, 0], states[s, 1])
        last = b if s == len(problem.starts) - 1 else b - 1
        ts.append(problem.recording.t[a:last + 1])
        xs.append(x[:last - a + 1])
    return np.concatenate(ts), np.concatenate(xs)


def _validation_start(problem: ShootingProblem, p: OscillatorParams, delay: float, a: int,
                      b: int, x0: float, v0: float) -> tuple[float, float]:
    """The initial state of a validation segment that fits it best (the parameters held).

    A smoothed measured state is off by its noise, and a stick-slip model turns a start a
    hair off into a breakaway missed or made, a prediction lost for the whole segment: the
    model's prediction is judged from the start that suits it, as its fitting segments are.
    """
    rec = problem.recording

    def errors(state: np.ndarray) -> np.ndarray:
        x, v = problem.rollout(p, delay, a, b, float(state[0]), float(state[1]))
        out = [(x - rec.x[a:b + 1]) / problem.sigma_x]
        if rec.v is not None:
            out.append((v - rec.v[a:b + 1]) / problem.sigma_v)
        r = np.concatenate(out)
        return np.where(np.isfinite(r), r, 1e6)

    start = least_squares(errors, np.array([x0, v0]), x_scale=np.array(
        [problem.sigma_x, problem.sigma_v]), max_nfev=VALIDATION_EVALUATIONS)
    return float(start.x[0]), float(start.x[1])


#: Function evaluations for a validation segment's initial state.
VALIDATION_EVALUATIONS = 30


def _validation(problem: ShootingProblem, feats: _Features, p: OscillatorParams, delay: float,
                step: int) -> tuple[np.ndarray, np.ndarray]:
    n = len(problem.recording.t)
    ts, xs = [], []
    for a in range(problem.stop, n - 1, step):
        b = min(a + step, n - 1)
        x0, v0 = _validation_start(problem, p, delay, a, b, feats.x[a], feats.v[a])
        x, _ = problem.rollout(p, delay, a, b, x0, v0)
        last = b if b == n - 1 else b - 1
        ts.append(problem.recording.t[a:last + 1])
        xs.append(x[:last - a + 1])
    return np.concatenate(ts), np.concatenate(xs)


#: A parameter whose standard error exceeds this fraction of its value is poorly pinned (a
#: warning), one whose error exceeds its value (or is not finite) is not identified (exit 1).
POORLY_PINNED, UNIDENTIFIED = 0.2, 1.0


#: The parameters with a positive natural scale, judged against their value (a delay or a
#: damping may be 0: only warned about).
SCALED = ('mass', 'stiffness', 'mu_kinetic', 'mu_static', 'decay', 'stribeck_velocity',
          'bristle_stiffness')


def unidentified(fit: 'Fit') -> list[str]:
    """The parameters the data do not pin: standard error above the value, or not finite."""
    out = []
    for name in (n for n in fit.free if n in SCALED):
        value = fit.delay if name == 'delay' else float(getattr(fit.params, name))
        error = fit.standard_errors.get(name, math.nan)
        if not math.isfinite(error) or error > UNIDENTIFIED * abs(value):
            out.append(f'{name} = {value:.6g} +- {error:.3g}')
    return out


def _pinning_notes(free: tuple[str, ...], values: dict[str, float],
                   errors: dict[str, float]) -> list[str]:
    """A warning for each parameter the data pin poorly (a relative error over 20 %)."""
    return [f'{name} = {values[name]:.6g} +- {errors[name]:.3g} is poorly pinned by the data '
            f'(a relative standard error of {errors[name] / abs(values[name]):.0%}): more '
            'excitation, longer records, or --fix it'
            for name in free if math.isfinite(errors.get(name, math.nan)) and values[name]
            and POORLY_PINNED * abs(values[name]) < errors[name] <= UNIDENTIFIED
            * abs(values[name])]


def _solution_notes(problem: ShootingProblem, result: Any, free: tuple[str, ...]) -> list[str]:
    """What the solution says of itself: parameters at their bounds, failed rollouts."""
    notes = [f'{name} = {value:.6g} is at its bound {bound:.6g}: the fit pushed it there (a '
             'wrong law, or data that do not pin it)'
             for name, value, bound in _bounds_hit(problem, result.x[:problem.n_global], free)]
    if problem.failures:
        notes.append(f'{len(problem.failures)} rollouts failed (first: {problem.failures[0]})')
    return notes


def _bounds_hit(problem: ShootingProblem, theta: np.ndarray, free: tuple[str, ...]):
    low, high = problem.bounds()
    values = physical(problem, theta, free)
    for i, name in enumerate(free):
        span = high[i] - low[i]
        if theta[i] - low[i] < 1e-6 * span:
            if name == 'mu_static':
                yield name, values[i], values[free.index('mu_kinetic')] \
                    if 'mu_kinetic' in free else problem.base.mu_kinetic
            elif name not in ('viscous_damping', 'delay'):  # 0 is a valid answer for these
                yield name, values[i], values[i]
        elif high[i] - theta[i] < 1e-6 * span:
            yield name, values[i], values[i]


__all__ = ['Fit', 'identify', 'IdentificationError', 'LAW_PARAMETERS', 'Series']
