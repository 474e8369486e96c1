"""Output-error identification of the oscillator by multiple shooting (pure numpy/scipy).

The fitting window is cut into segments; each segment's initial state (x, x') is a decision
variable beside the model's parameters and the input delay, its rollout under the recorded
inputs (held, shifted by the delay) is compared with the measured states, and the state at its
end is tied to the next segment's initial state by continuity residuals (Bock's multiple
shooting: a wrong guess cannot drift across the whole record). scipy's bounded trust-region
least squares solves it, with finite differences grouped by the Jacobian's sparsity (one
rollout per parameter, four for all the segment states). Standard errors and correlations come
from the Jacobian at the optimum (s^2 (J^T J)^-1, the delta method for mapped parameters).
"""
from dataclasses import dataclass, field
import math
import time
from typing import Any, Optional
import warnings as python_warnings

import numpy as np
from scipy import sparse
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from ..dynamics import (
    DissipativityWarning,
    kernel,
    lugre_kernel,
    make_engine,
    OscillatorParams,
    Status,
)
from ..dynamics.laws import SlipCurve, stribeck_curve
from ..dynamics.lugre import dissipativity_bound
from ..dynamics.params import FIELD_NAMES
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
#: Fitted in log10 (positive, over decades).
_LOG = ('mass', 'stiffness', 'decay', 'stribeck_velocity', 'bristle_stiffness')
_BOUNDS = {'mass': (-6.0, 6.0), 'stiffness': (-6.0, 9.0), 'decay': (-4.0, 4.0),
           'stribeck_velocity': (-7.0, 2.0), 'bristle_stiffness': (0.0, 10.0),
           'mu_kinetic': (0.0, 10.0), 'mu_static': (0.0, 10.0), 'viscous_damping': (0.0, 1e6),
           'bristle_damping': (0.0, 1.0)}
#: Relative finite-difference steps: the compiled switch rollouts are exact to ~1e-10, the
#: LuGre ones to their rtol (1e-7), so their differences need steps far above that.
DIFF_STEP, LUGRE_DIFF_STEP = 1e-6, 1e-4
#: Weight of the continuity residuals against one data residual.
CONTINUITY_WEIGHT = 10.0
#: A correlation beyond this, a condition number beyond `ILL_CONDITIONED`: warnings.
HIGH_CORRELATION = 0.99
ILL_CONDITIONED = 1e10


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


@dataclass
class _Problem:
    recording: Recording
    base: OscillatorParams
    names: tuple[str, ...]          # free physical names, in vector order
    fit_delay: bool
    delay: float                    # when not fitted
    max_delay: float
    starts: np.ndarray              # sample index of each segment's start
    stop: int                       # last sample index of the fitting window (inclusive)
    sigma_x: float
    sigma_v: float
    method: str
    failures: list[str] = field(default_factory=list)

    @property
    def n_global(self) -> int:
        return len(self.names) + (1 if self.fit_delay else 0)

    # ------------------------------------------------------------- parameter vector
    def to_params(self, theta: np.ndarray) -> tuple[OscillatorParams, float]:
        values = dict(zip(self.names, theta[:len(self.names)], strict=True))
        changes: dict[str, float] = {}
        for name, value in values.items():
            changes[name] = 10.0 ** value if name in _LOG else float(value)
        mu_k = changes.get('mu_kinetic', self.base.mu_kinetic)
        if 'mu_static' in changes:  # fitted as the gap mu_s - mu_k >= 0
            changes['mu_static'] = mu_k + changes['mu_static']
        if 'bristle_damping' in changes:  # fitted as a fraction of the dissipativity bound
            p = self.base.replace(**{k: v for k, v in changes.items()
                                     if k != 'bristle_damping'})
            changes['bristle_damping'] = changes['bristle_damping'] * _damping_scale(p)
        delay = float(theta[len(self.names)]) if self.fit_delay else self.delay
        p = self.base.replace(**changes)
        if p.law_traits.bristles and 'bristle_damping' not in changes:
            # a held sigma_1 stays within the dissipativity bound
            p = p.replace(bristle_damping=min(p.bristle_damping, dissipativity_bound(p)))
        return p, delay

    def from_params(self, p: OscillatorParams) -> np.ndarray:
        theta = []
        for name in self.names:
            value = getattr(p, name)
            if name == 'mu_static':
                value = p.mu_static - p.mu_kinetic
            elif name == 'bristle_damping':
                bound = _damping_scale(p)
                value = min(1.0, value / bound) if bound > 0 else 0.0
            theta.append(math.log10(value) if name in _LOG else value)
        return np.array(theta, dtype=float)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low = [_BOUNDS[n][0] for n in self.names] + ([0.0] if self.fit_delay else [])
        high = [_BOUNDS[n][1] for n in self.names] + ([self.max_delay] if self.fit_delay
                                                      else [])
        return np.array(low), np.array(high)

    # ------------------------------------------------------------- rollouts
    def compiled(self, p: OscillatorParams) -> bool:
        """True if the rollouts of `p` run in the compiled kernel (`kernel.rollout`)."""
        return self.method == 'switch' and kernel.available() and p.law_traits.compiled_switch

    def rollout(self, p: OscillatorParams, delay: float, a: int, b: int, x0: float,
                v0: float) -> tuple[np.ndarray, np.ndarray]:
        """Simulated (x, x') at samples a..b from (x0, v0) at sample a."""
        rec = self.recording
        t = rec.t
        points = [t[a + 1:b + 1]]
        for series in (rec.force, rec.base_velocity):
            if series is not None:
                shifted = series.time + delay
                points.append(shifted[(shifted > t[a]) & (shifted < t[b])])
        timeline = np.unique(np.concatenate(points))
        starts = np.concatenate(([t[a]], timeline[:-1]))
        force = rec.force.delayed(starts, delay)
        belt = (rec.base_velocity.delayed(starts, delay) if rec.base_velocity is not None
                else np.full(len(starts), p.base_velocity))
        is_sample = np.isin(timeline, t[a + 1:b + 1])
        if self.compiled(p):
            status, xs, vs = kernel.rollout(p, x0, v0, t[a], timeline, belt, force, is_sample)
            return self._held_after_failure(status, xs, vs, x0, v0, a, b, t)
        if p.law_traits.bristles and lugre_kernel.available():
            status, xs, vs, _ = lugre_kernel.rollout(
                p, x0, v0, _steady_bristle(p, x0, v0, rec, delay, t[a]), t[a], timeline, belt,
                force, is_sample)
            return self._held_after_failure(status, xs, vs, x0, v0, a, b, t)
        with python_warnings.catch_warnings():
            python_warnings.simplefilter('ignore', DissipativityWarning)
            if p.law_traits.bristles:
                engine = make_engine(p, x0, v0, t0=t[a],
                                     z0=_steady_bristle(p, x0, v0, rec, delay, t[a]))
            else:
                engine = make_engine(p, x0, v0, method=self.method, t0=t[a])
        if rec.uniform:  # one call per input change, the samples on the engine's grid
            changes = np.flatnonzero((np.diff(force) != 0) | (np.diff(belt) != 0)) + 1
            ends = np.concatenate((timeline[changes - 1], [t[b]]))
            x_parts, v_parts = [np.array([x0])], [np.array([v0])]
            for k, end in enumerate(ends.tolist()):
                first = 0 if k == 0 else changes[k - 1]
                advance = engine.advance_to(end, base_velocity=float(belt[first]),
                                            external_force=float(force[first]),
                                            sample_dt=rec.period)
                if advance.status == Status.FAILED:
                    self.failures.append(advance.message)
                    break
                x_parts.append(advance.samples.x)
                v_parts.append(advance.samples.v)
            x_grid, v_grid = np.concatenate(x_parts), np.concatenate(v_parts)
            missing = b - a + 1 - len(x_grid)
            if missing > 0:  # a failure: hold the last state
                x_grid = np.concatenate((x_grid, np.full(missing, x_grid[-1])))
                v_grid = np.concatenate((v_grid, np.full(missing, v_grid[-1])))
            return x_grid[:b - a + 1], v_grid[:b - a + 1]
        x_out, v_out = [x0], [v0]
        for target, f, vb, sample in zip(timeline.tolist(), force.tolist(), belt.tolist(),
                                         is_sample.tolist(), strict=True):
            if engine.status != Status.FAILED:
                advance = engine.advance_to(target, base_velocity=vb, external_force=f,
                                            samples=False)
                if advance.status == Status.FAILED:
                    self.failures.append(advance.message)
            if sample:
                x_out.append(engine.x)
                v_out.append(engine.v)
        return np.array(x_out), np.array(v_out)

    def _held_after_failure(self, status: str, xs: np.ndarray, vs: np.ndarray, x0: float,
                            v0: float, a: int, b: int, t: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
        """A compiled rollout's samples from sample a, the last state held after a failure."""
        if status != Status.FINISHED:
            self.failures.append(f'the {self.base.friction_law} model failed after '
                                 f't = {t[a + len(xs)]:g} s (step-size underflow)')
            xs = np.concatenate((xs, np.full(b - a - len(xs), xs[-1] if len(xs) else x0)))
            vs = np.concatenate((vs, np.full(b - a - len(vs), vs[-1] if len(vs) else v0)))
        return np.concatenate(([x0], xs)), np.concatenate(([v0], vs))

    def residuals(self, z: np.ndarray) -> np.ndarray:
        p_theta, states = z[:self.n_global], z[self.n_global:].reshape(-1, 2)
        try:
            p, delay = self.to_params(p_theta)
        except ValueError:  # e.g. mu_s < mu_k from rounding at a bound
            return np.full(self.n_residuals, 1e6)
        rec = self.recording
        out = []
        ends = list(self.starts[1:]) + [self.stop]
        for s, (a, b) in enumerate(zip(self.starts, ends, strict=True)):
            x, v = self.rollout(p, delay, a, b, states[s, 0], states[s, 1])
            last = b if s == len(self.starts) - 1 else b - 1  # a boundary sample counts once
            out.append((x[:last - a + 1] - rec.x[a:last + 1]) / self.sigma_x)
            if rec.v is not None:
                out.append((v[:last - a + 1] - rec.v[a:last + 1]) / self.sigma_v)
            if s + 1 < len(self.starts):
                out.append(CONTINUITY_WEIGHT * np.array(
                    [(x[-1] - states[s + 1, 0]) / self.sigma_x,
                     (v[-1] - states[s + 1, 1]) / self.sigma_v]))
        r = np.concatenate(out)
        return np.where(np.isfinite(r), r, 1e6)

    @property
    def n_residuals(self) -> int:
        n = self.stop - self.starts[0] + 1
        return n * (2 if self.recording.v is not None else 1) + 2 * (len(self.starts) - 1)

    def sparsity(self) -> sparse.csr_matrix:
        per = 2 if self.recording.v is not None else 1
        ends = list(self.starts[1:]) + [self.stop]
        structure = sparse.lil_matrix((self.n_residuals, self.n_global + 2 * len(self.starts)),
                                      dtype=np.int8)
        row = 0
        for s, (a, b) in enumerate(zip(self.starts, ends, strict=True)):
            last = b if s == len(self.starts) - 1 else b - 1
            count = (last - a + 1) * per
            structure[row:row + count, :self.n_global] = 1
            structure[row:row + count, self.n_global + 2 * s:self.n_global + 2 * s + 2] = 1
            row += count
            if s + 1 < len(self.starts):
                structure[row:row + 2, :self.n_global] = 1
                structure[row:row + 2, self.n_global + 2 * s:self.n_global + 2 * s + 4] = 1
                row += 2
        return structure.tocsr()


def _damping_scale(p: OscillatorParams) -> float:
    """What the fitted sigma_1 fraction multiplies: the bound, or 1e3 N s/m without one."""
    bound = dissipativity_bound(p)
    return bound if math.isfinite(bound) else 1e3


def _steady_bristle(p: OscillatorParams, x: float, v: float, rec: Recording, delay: float,
                    t: float) -> float:
    """A LuGre segment's initial bristle deflection: steady slip, or holding the force."""
    belt = (float(rec.base_velocity.at(np.array([t - delay]))[0])
            if rec.base_velocity is not None else p.base_velocity)
    v_rel = belt - v
    f_c, f_s = p.mu_kinetic * p.normal_force, p.mu_static * p.normal_force
    if abs(v_rel) > p.stick_band:
        g = stribeck_curve(abs(v_rel), f_c, f_s - f_c, p.stribeck_velocity,
                           p.stribeck_exponent)
        return math.copysign(g, v_rel) / p.bristle_stiffness
    force = float(rec.force.at(np.array([t - delay]))[0])
    held = max(-f_s, min(f_s, p.stiffness * x - force))
    return held / p.bristle_stiffness


# ----------------------------------------------------------------- features and guesses
@dataclass
class _Features:
    x: np.ndarray        # smoothed position
    v: np.ndarray        # smoothed velocity
    a: np.ndarray        # smoothed acceleration
    sigma_x: float
    sigma_v: float
    stick: np.ndarray    # the mass moves with the belt
    belt: np.ndarray     # belt speed at the samples


def _features(rec: Recording, base_velocity: float) -> _Features:
    dt = rec.period
    window = max(7, int(round(0.05 / dt)) | 1)
    window = min(window, (len(rec.t) // 2) * 2 - 1)
    order = min(3, window - 1)
    x = savgol_filter(rec.x, window, order)
    sigma_x = max(1.4826 * float(np.median(np.abs(rec.x - x))), 1e-12)
    if rec.v is not None:
        v = savgol_filter(rec.v, window, order)
        sigma_v = max(1.4826 * float(np.median(np.abs(rec.v - v))), 1e-12)
        a = savgol_filter(rec.v, window, order, deriv=1, delta=dt)
    else:
        v = savgol_filter(rec.x, window, order, deriv=1, delta=dt)
        sigma_v = sigma_x / dt
        a = savgol_filter(rec.x, window, order, deriv=2, delta=dt)
    belt = (rec.base_velocity.at(rec.t) if rec.base_velocity is not None
            else np.full(len(rec.t), base_velocity))
    scale = max(float(np.max(np.abs(belt))), float(np.std(v)), 1e-9)
    stick = np.abs(belt - v) < max(5 * sigma_v / math.sqrt(window), 0.02 * scale)
    return _Features(x, v, a, sigma_x, sigma_v, stick, belt)


def _initial_guess(rec: Recording, base: OscillatorParams, feats: _Features, names: tuple,
                   max_delay: float, fixed: dict, notes: list[str]) -> tuple[OscillatorParams,
                                                                             float]:
    """Mass, stiffness, mu_k and the delay by regression on slip samples; mu_s from breakaways.

    In slip m x'' = -k x + u(t - d) + F_k sgn(v_rel) (+ sigma_2 v_rel): a linear regression
    for each delay on the sample grid; the delay with the smallest residual wins.
    """
    slip = ~feats.stick
    slip[:5] = slip[-5:] = False
    has_force = rec.force.varies
    candidates = np.arange(0.0, max_delay + 1e-12, rec.period) if 'delay' not in fixed \
        else np.array([fixed['delay']])
    best = None
    sign = np.sign(feats.belt - feats.v)
    for lag in candidates:
        columns = [-feats.x, sign, np.ones(len(rec.t))]
        if has_force:
            columns.insert(1, rec.force.at(rec.t - lag))
        if base.law_traits.slip_curve is SlipCurve.STRIBECK:
            columns.append(feats.belt - feats.v)
        A = np.column_stack(columns)[slip]
        if len(A) < 2 * A.shape[1]:
            break
        coef, *_ = np.linalg.lstsq(A, feats.a[slip], rcond=None)
        cost = float(np.sum((A @ coef - feats.a[slip]) ** 2))
        if best is None or cost < best[0]:
            best = (cost, lag, coef)
    changes: dict[str, float] = {}
    delay = float(candidates[0]) if best is None else float(best[1])
    if best is None:
        notes.append('too few slip samples for the initial regression: starting from the '
                     'recorded or default parameters')
    else:
        coef = best[2]
        mass = base.mass
        if has_force and coef[1] > 0 and 'mass' not in fixed:
            mass = 1.0 / coef[1]
        k_over_m = coef[0]
        kinetic = coef[2 if has_force else 1] * mass
        if 'mass' in names:
            changes['mass'] = mass
        if k_over_m > 0:
            changes['stiffness'] = k_over_m * mass
        if kinetic > 0 and base.normal_force > 0:
            changes['mu_kinetic'] = kinetic / base.normal_force
        if base.law_traits.slip_curve is SlipCurve.STRIBECK and coef[-1] > 0:
            changes['viscous_damping'] = coef[-1] * mass
    changes = {k: v for k, v in changes.items() if k in names and k not in fixed}
    p = base.replace(**changes)
    # mu_s from the applied force at the breakaways (stick -> slip).
    breakaway = np.flatnonzero(feats.stick[:-1] & ~feats.stick[1:])
    if 'mu_static' in names and 'mu_static' not in fixed:
        if len(breakaway) and p.normal_force > 0:
            applied = np.abs(-p.stiffness * feats.x[breakaway]
                             + rec.force.at(rec.t[breakaway] - delay))
            mu_s = float(np.median(applied)) / p.normal_force
            p = p.replace(mu_static=max(mu_s, p.mu_kinetic))
        else:
            p = p.replace(mu_static=max(p.mu_static, p.mu_kinetic))
    slip_speed = float(np.median(np.abs(feats.belt - feats.v)[slip])) if slip.any() else 0.1
    if 'decay' in names and 'decay' not in fixed:
        p = p.replace(decay=1.0 / max(slip_speed, 1e-6))
    if 'stribeck_velocity' in names and 'stribeck_velocity' not in fixed:
        p = p.replace(stribeck_velocity=max(0.2 * slip_speed, 1e-6))
    return p, delay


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
        Function evaluations of the least-squares solver (its Jacobians not counted).

    Raises
    ------
    IdentificationError
        Unusable data or arguments (one-line message).
    """
    began = time.perf_counter()
    if law not in LAW_PARAMETERS:
        raise IdentificationError(f'law must be one of {tuple(LAW_PARAMETERS)}, got {law!r}')
    fix = dict(fix or {})
    unknown = set(fix) - set(FIELD_NAMES) - {'delay'}
    if unknown:
        raise IdentificationError(f'--fix: unknown parameter(s) {", ".join(sorted(unknown))} '
                                  f'(known: {", ".join(FIELD_NAMES)}, delay)')
    rec = source if isinstance(source, Recording) else read_recording(
        source, joint, state_topic, command_topic, base_velocity_topic, start, end)
    notes = list(rec.warnings)
    base = initial or recorded_params(rec) or OscillatorParams()
    try:
        base = base.replace(friction_law=law, **{k: v for k, v in fix.items() if k != 'delay'})
    except ValueError as error:
        raise IdentificationError(f'--fix: {error}') from None
    names = tuple(n for n in LAW_PARAMETERS[law] if n not in fix)
    if 'mass' in names and not rec.force.varies:
        names = tuple(n for n in names if n != 'mass')
        notes.append(f'mass cannot be identified without a varying force input: fixed at '
                     f'{base.mass:g} kg (use --fix mass=...)')
    if base.law_traits.bristles and 'bristle_damping' in names and 'viscous_damping' not in names \
            and base.viscous_damping == 0:
        notes.append('bristle_damping is bounded by sigma_2 F_C / (F_S - F_C) = 0 '
                     '(viscous_damping fixed at 0)')
    if not 0.0 <= validation_fraction < 0.9:
        raise IdentificationError('validation_fraction must be in [0, 0.9)')
    feats = _features(rec, base.base_velocity)
    presliding = base.mu_static * base.normal_force / base.bristle_stiffness
    bristles = [n for n in ('bristle_stiffness', 'bristle_damping') if n in names]
    if bristles and presliding < feats.sigma_x:
        names = tuple(n for n in names if n not in bristles)
        notes.append(f'{" and ".join(bristles)} fixed at {base.bristle_stiffness:g} N/m, '
                     f'{base.bristle_damping:g} N s/m: the presliding displacement F_S/sigma_0 '
                     f'= {presliding:.3g} m is below the position noise {feats.sigma_x:.3g} m, '
                     'so the data cannot pin them (--fix them, or record finer positions)')
    guess, delay0 = _initial_guess(rec, base, feats, names, max_delay, fix, notes)
    if base.law_traits.bristles:  # steady LuGre slip is Stribeck's: its (fast, robust) fit first
        stribeck = identify(rec, law='stribeck',
                            fix={k: v for k, v in fix.items() if k in FIELD_NAMES
                                 and k not in ('bristle_stiffness', 'bristle_damping')
                                 or k == 'delay'},
                            initial=base, method=method, validation_fraction=0.0,
                            segment=segment, max_delay=max_delay)
        guess = base.replace(**{n: getattr(stribeck.params, n) for n in names
                                if n in LAW_PARAMETERS['stribeck']})
        delay0 = stribeck.delay
    if not feats.stick.any() and 'mu_static' in names:
        notes.append('no stick phase in the data: mu_static (the breakaway level) cannot be '
                     'identified from it')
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
    problem = _Problem(rec, guess, names, 'delay' not in fix, float(fix.get('delay', delay0)),
                       max_delay, starts, stop, feats.sigma_x, feats.sigma_v, method)
    low, high = problem.bounds()
    theta0 = problem.from_params(guess)
    if problem.fit_delay:
        theta0 = np.concatenate((theta0, [delay0]))
    margin = 1e-9 * (high - low)
    theta0 = np.clip(theta0, low + margin, high - margin)
    states0 = np.column_stack((feats.x[starts], feats.v[starts])).ravel()
    if 'mu_static' in names:  # the breakaway level moves events: start from a coarse scan
        theta0 = _scan_static(problem, theta0, states0, low, high)
    z0 = np.concatenate((theta0, states0))
    z_low = np.concatenate((low, np.full(len(states0), -np.inf)))
    z_high = np.concatenate((high, np.full(len(states0), np.inf)))
    result = least_squares(problem.residuals, z0, jac='2-point',
                           jac_sparsity=problem.sparsity(), bounds=(z_low, z_high),
                           x_scale='jac', max_nfev=max_iterations,
                           diff_step=LUGRE_DIFF_STEP if base.law_traits.bristles else DIFF_STEP,
                           method='trf', tr_solver='lsmr')
    p, delay = problem.to_params(result.x[:problem.n_global])
    free = names + (('delay',) if problem.fit_delay else ())
    errors, correlation, diagnostics = _uncertainty(problem, result, free, p)
    notes.extend(diagnostics)
    for name, value, bound in _bounds_hit(problem, result.x[:problem.n_global], free):
        notes.append(f'{name} = {value:.6g} is at its bound {bound:.6g}: the fit pushed it '
                     'there (a wrong law, or data that do not pin it)')
    if problem.failures:
        notes.append(f'{len(problem.failures)} rollouts failed (first: {problem.failures[0]})')
    fit_curves = _shooting_curves(problem, result.x, p, delay)
    nrmse_fit = _nrmse(fit_curves[1], rec.x[starts[0]:stop + 1])
    validation = _validation(problem, feats, p, delay, step) if stop < n - 1 else None
    nrmse_validation = math.nan if validation is None else _nrmse(validation[1],
                                                                  rec.x[stop:])
    notes.extend(_quality_warnings(nrmse_fit, nrmse_validation, feats, names))
    curves = {'t': rec.t, 'x': rec.x, 'fit_t': fit_curves[0], 'fit_x': fit_curves[1]}
    if validation is not None:
        curves.update(validation_t=validation[0], validation_x=validation[1])
    return Fit(params=p, free=free, standard_errors=errors, correlation=correlation,
               delay=delay, nrmse_fit=nrmse_fit, nrmse_validation=nrmse_validation,
               warnings=notes, recording=rec, method=method,
               windows={'fit': (float(rec.t[starts[0]]), float(rec.t[stop])),
                        'validation': (float(rec.t[stop]), float(rec.t[-1]))},
               curves=curves, iterations=int(result.nfev),
               seconds=time.perf_counter() - began)


def _scan_static(problem: _Problem, theta: np.ndarray, states: np.ndarray, low: np.ndarray,
                 high: np.ndarray) -> np.ndarray:
    """theta with the mu_s - mu_k gap that fits best among multiples of the guess.

    The cost is flat in mu_s wherever no stick phase ends differently, so a local method can
    stall far from the answer; a few rollouts find the right basin.
    """
    i = problem.names.index('mu_static')
    gap = max(theta[i], 0.05 * max(problem.base.mu_kinetic, 0.01))
    best = (math.inf, theta)
    for factor in (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0):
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


#: Validation error above this multiple of the fit error: the model does not generalise.
VALIDATION_RATIO = 3.0
#: Fewer breakaways than this leave mu_static resting on a handful of events.
MIN_BREAKAWAYS = 5


def _quality_warnings(nrmse_fit: float, nrmse_validation: float, feats: '_Features',
                      names: tuple[str, ...]) -> list[str]:
    """What the fit's own figures say it does not know."""
    notes = []
    if not math.isfinite(nrmse_fit):
        notes.append('the fit error is not finite: the fitted model did not follow the record')
    if math.isfinite(nrmse_validation) and nrmse_validation > VALIDATION_RATIO * max(
            nrmse_fit, 1e-12):
        notes.append(f'the validation error (NRMSE {nrmse_validation:.3g}) is '
                     f'{nrmse_validation / max(nrmse_fit, 1e-12):.3g}x the fit error '
                     f'({nrmse_fit:.3g}): the model does not predict the held-out data '
                     '(a wrong law, inputs the log does not carry, or a closed loop)')
    breakaways = int(np.count_nonzero(feats.stick[:-1] & ~feats.stick[1:]))
    if 'mu_static' in names and 0 < breakaways < MIN_BREAKAWAYS:
        notes.append(f'mu_static rests on {breakaways} breakaway(s): its standard error '
                     'understates what so few events can tell')
    return notes


def _shooting_curves(problem: _Problem, z: np.ndarray, p: OscillatorParams,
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


def _validation(problem: _Problem, feats: _Features, p: OscillatorParams, delay: float,
                step: int) -> tuple[np.ndarray, np.ndarray]:
    n = len(problem.recording.t)
    ts, xs = [], []
    for a in range(problem.stop, n - 1, step):
        b = min(a + step, n - 1)
        x, _ = problem.rollout(p, delay, a, b, feats.x[a], feats.v[a])
        last = b if b == n - 1 else b - 1
        ts.append(problem.recording.t[a:last + 1])
        xs.append(x[:last - a + 1])
    return np.concatenate(ts), np.concatenate(xs)


def _uncertainty(problem: _Problem, result: Any, free: tuple[str, ...], p: OscillatorParams
                 ) -> tuple[dict[str, float], np.ndarray, list[str]]:
    """Standard errors and correlations of the physical free parameters, and warnings."""
    notes: list[str] = []
    J = result.jac.toarray() if sparse.issparse(result.jac) else np.asarray(result.jac)
    m, n = J.shape
    dof = max(m - n, 1)
    s2 = 2.0 * result.cost / dof
    scale = np.linalg.norm(J, axis=0)
    k = problem.n_global
    zero = [free[i] for i in range(k) if scale[i] == 0.0]
    for name in zero:
        notes.append(f'{name}: the data do not depend on it at all (zero Jacobian column): '
                     'it cannot be identified from this record')
    scale = np.where(scale > 0, scale, 1.0)
    Js = J / scale
    u, sv, vt = np.linalg.svd(Js, full_matrices=False)
    condition = sv[0] / sv[-1] if sv[-1] > 0 else math.inf
    if condition > ILL_CONDITIONED and not zero:
        weakest = vt[-1, :k]
        involved = [free[i] for i in np.argsort(-np.abs(weakest))[:2]
                    if abs(weakest[i]) > 0.3]
        notes.append(f'the Jacobian is ill-conditioned (condition number {condition:.3g}): the '
                     f'data cannot pin {" and ".join(involved) or "the segment states"} '
                     'separately')
    inverse = (vt.T / np.where(sv > sv[0] * 1e-14, sv ** 2, np.inf)) @ vt
    covariance_theta = s2 * inverse[:k, :k] / np.outer(scale[:k], scale[:k])
    # The physical parameters as functions of the fitted coordinates (delta method).
    theta = result.x[:k]
    G = np.zeros((k, k))
    for j in range(k):
        h = 1e-7 * max(1.0, abs(theta[j]))
        up, down = theta.copy(), theta.copy()
        up[j] += h
        down[j] -= h
        G[:, j] = (_physical(problem, up, free) - _physical(problem, down, free)) / (2 * h)
    covariance = G @ covariance_theta @ G.T
    errors = {}
    for i, name in enumerate(free):
        errors[name] = math.inf if name in zero else float(math.sqrt(max(covariance[i, i], 0.0)))
    sd = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    with np.errstate(invalid='ignore', divide='ignore'):
        correlation = covariance / np.outer(sd, sd)
    for i in range(k):
        for j in range(i + 1, k):
            if abs(correlation[i, j]) > HIGH_CORRELATION:
                notes.append(f'{free[i]} and {free[j]} are correlated at '
                             f'{correlation[i, j]:.4f}: the data pin a combination of them')
    return errors, correlation, notes


def _physical(problem: _Problem, theta: np.ndarray, free: tuple[str, ...]) -> np.ndarray:
    try:
        p, delay = problem.to_params(theta)
    except ValueError:
        return np.full(len(free), np.nan)
    return np.array([delay if name == 'delay' else getattr(p, name) for name in free])


def _bounds_hit(problem: _Problem, theta: np.ndarray, free: tuple[str, ...]):
    low, high = problem.bounds()
    values = _physical(problem, theta, free)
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
