"""What the identification reads off a recording before the fit, and its initial guess.

Smoothed states, noise levels and stick phases (the stick-slip features), then parameters
guessed from them.
"""
from dataclasses import dataclass
import math

import numpy as np
from scipy.signal import savgol_filter

from ..dynamics import OscillatorParams
from ..dynamics.laws import SlipCurve
from .data import Recording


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
        columns = [-feats.x, sign]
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


