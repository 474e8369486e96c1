"""Compiled switch-model kernel (numba): `CompiledSwitchEngine` and the sweeps of Fig. 10.

The same model, integrator and tolerances as `SwitchEngine` (Dormand-Prince 5(4) with scipy's
tableau and dense output, signed band and static-limit events, eq. 19's stick field, work
budget, step-size underflow and chattering), written as one numba function that advances the
state, samples it and returns the stick/slip events. Event times are located by
bisection on the dense output instead of brentq; a guard that dips below zero and returns within
one step is found, as the engine finds it, from the sign change of its rate. `available()` says
whether numba is installed; the pure-Python engine remains the reference (tests/test_kernel.py
checks that both agree).
"""
import math
from typing import Callable, Optional

import numpy as np
from scipy.integrate import RK45

from .constants import (
    BAND_TOLERANCE_FRACTION,
    BISECTIONS,
    ERROR_EXPONENT,
    FIRST_STEP,
    GRAZE_RELATIVE,
    KernelCode,
    MAX_FACTOR,
    MAX_INSTANT_SWITCHES,
    MAX_STEP_FRACTION,
    MIN_FACTOR,
    MIN_RELATIVE_STEP,
    Mode,
    SAFETY,
    SCALE_FLOOR,
    SLIVER_RELATIVE,
    Status,
    SWITCH_RTOL,
)
from .engine import HybridEngine, state_scale
from .event import EventEngine
from .laws import LAW_TRAITS, SlipCurve
from .params import OscillatorParams
from .records import Advance, Event
from .rk import RkMotion
from .switch import SwitchEngine

try:
    from numba import njit
except ImportError:  # numba is optional
    njit = None  # type: ignore[assignment]

# scipy's RK45 tableau; global arrays are compile-time constants of the compiled functions.
RK_C, RK_A, RK_B, RK_E, RK_P = (np.array(RK45.C, dtype=float), np.array(RK45.A, dtype=float),
                                np.array(RK45.B, dtype=float), np.array(RK45.E, dtype=float),
                                np.array(RK45.P, dtype=float))
#: The entries of the model array `_advance` takes (one argument: numba's dispatcher costs
#: about 0.2 us per argument, and an advance of the node is called every step).
MODEL_FIELDS = ('V', 'fc', 'us', 'eta', 'a', 'b', 'decay_omega', 'power', 'viscous', 'band',
                'rtol', 'atol', 'max_step', 'graze')
# The shared Mode vocabulary as plain ints (numba freezes module globals as constants).
SLIP_POS, SLIP_NEG, STICK = int(Mode.SLIP_POS), int(Mode.SLIP_NEG), int(Mode.STICK)
TRANS_POS, TRANS_NEG = int(Mode.TRANSITION_POS), int(Mode.TRANSITION_NEG)


#: The friction laws the kernel compiles (others run on the pure-Python engines).
LAWS = tuple(str(law) for law, t in LAW_TRAITS.items() if t.compiled_switch)


def available() -> bool:
    """True if numba is installed (the kernel can run)."""
    return njit is not None


def _check_law(p: OscillatorParams) -> None:
    if p.friction_law not in LAWS:
        raise ValueError(f'the compiled kernel has the {" and ".join(LAWS)} laws, not '
                         f'{p.friction_law!r}: use the pure-Python engines')


def warm_up() -> None:
    """Compile the kernel now (numba caches it on disk), if numba is installed."""
    if njit is not None:
        p = OscillatorParams(mu_static=1.0, mu_kinetic=0.8, base_velocity=0.5)
        CompiledSwitchEngine(p).advance_to(0.01, sample_dt=0.001)
        switch_transitions(p, 0.0, 0.0, 0.0, 1, 10.0)


def _slip(a, b, speed, decay_omega, power, viscous):
    """Slip friction over k at abs(w) = `speed` (non-dimensional).

    Coulomb (power 0): a; exponential (eq. 8): a + (b - a) exp(-delta omega abs(w)) (power 1);
    Stribeck: a + (b - a) exp(-(omega abs(w) / v_s)^i) + sigma_2 omega abs(w) / k.
    """
    if power == 0.0:
        return a
    return a + (b - a) * math.exp(-(decay_omega * speed) ** power) + viscous * speed


def _rhs(mode, t, x, y, V, fc, us, eta, a, b, decay_omega, power, viscous):
    w = V - y
    drive = us * math.cos(eta * t) + fc
    if mode == SLIP_POS or mode == SLIP_NEG:
        lam = _slip(a, b, abs(w), decay_omega, power, viscous)
        if mode == SLIP_NEG:
            lam = -lam
        return y, -x + lam + drive
    if mode == STICK:
        return V, w  # eq. 19: x1' = v0/omega
    if mode == TRANS_POS:
        return y, -x + drive - b
    return y, -x + drive + b


def _guard(mode, k, t, x, y, V, fc, us, eta, b, band):
    """Guard k of `mode`, positive inside the mode; inf marks a guard the mode lacks."""
    w = V - y
    fa = -x + us * math.cos(eta * t) + fc
    if mode == SLIP_POS:
        return w - band if k == 0 else math.inf
    if mode == SLIP_NEG:
        return -w - band if k == 0 else math.inf
    if k == 0:
        return band - w
    if k == 1:
        return w + band
    if mode == STICK:
        if k == 2:
            return b - fa
        return b + fa
    if mode == TRANS_POS:
        return fa - b if k == 2 else math.inf
    return -fa - b if k == 2 else math.inf


def _guard_rate(mode, k, t, dx, dy, us, eta):
    """d/dt of guard k of `mode` (dx, dy: the field's rates)."""
    fa_rate = -dx - us * eta * math.sin(eta * t)
    if mode == SLIP_POS:
        return -dy
    if mode == SLIP_NEG:
        return dy
    if k == 0:
        return dy
    if k == 1:
        return -dy
    if mode == STICK:
        return -fa_rate if k == 2 else fa_rate
    return fa_rate if mode == TRANS_POS else -fa_rate


def _dense_rate(q, s):
    """(dx/dt, dy/dt) of the dense output at fraction s of the step."""
    dx = q[0, 0] + s * (2.0 * q[0, 1] + s * (3.0 * q[0, 2] + s * 4.0 * q[0, 3]))
    dy = q[1, 0] + s * (2.0 * q[1, 1] + s * (3.0 * q[1, 2] + s * 4.0 * q[1, 3]))
    return dx, dy


def _bisect_guard(mode, k, q, t, hh, x, y, V, fc, us, eta, b, band, lo, hi):
    """Last s in [lo, hi] with guard >= 0, to 2^-BISECTIONS (guard(lo) >= 0 > guard(hi))."""
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        xm, ym = _dense(q, hh, x, y, mid)
        if _guard(mode, k, t + mid * hh, xm, ym, V, fc, us, eta, b, band) < 0.0:
            hi = mid
        else:
            lo = mid
    return hi


def _dip(mode, k, q, t, hh, x, y, V, fc, us, eta, b, band, graze):
    """Fraction of the step where guard k, positive at both ends, touches zero, or 2.0."""
    lo, hi = 0.0, 1.0
    for _ in range(BISECTIONS):  # the rate's zero: the guard's minimum
        mid = 0.5 * (lo + hi)
        dx, dy = _dense_rate(q, mid)
        if _guard_rate(mode, k, t + mid * hh, dx, dy, us, eta) < 0.0:
            lo = mid
        else:
            hi = mid
    xm, ym = _dense(q, hh, x, y, lo)
    gm = _guard(mode, k, t + lo * hh, xm, ym, V, fc, us, eta, b, band)
    if gm < 0.0:
        return _bisect_guard(mode, k, q, t, hh, x, y, V, fc, us, eta, b, band, 0.0, lo)
    if gm <= graze * max(1.0, abs(t)):
        return lo  # grazing contact
    return 2.0


def _target(mode, k, t, x, y, V, fc, us, eta, b, band):
    """The mode guard k of `mode` leads to; without a band (the event model) no transition."""
    if mode == SLIP_POS or mode == SLIP_NEG:
        fa = -x + us * math.cos(eta * t) + fc
        if abs(fa) <= b:
            return STICK
        if band == 0.0:  # through v_rel = 0 into the other slip (eqs. 5-6)
            return SLIP_NEG if fa > 0 else SLIP_POS
        return TRANS_POS if fa > 0 else TRANS_NEG
    if k == 0:
        return SLIP_POS
    if k == 1:
        return SLIP_NEG
    if mode == STICK:
        if band == 0.0:  # F_a = +mu_s u0 pushes the mass ahead of the belt: v_rel < 0
            return SLIP_NEG if k == 2 else SLIP_POS
        return TRANS_POS if k == 2 else TRANS_NEG
    return STICK


def _stages(mode, t, x, y, fx, fy, hh, V, fc, us, eta, a, b, decay_omega, power, viscous,
            C, A, B, K):
    """One Dormand-Prince 5(4) step of `hh` from (t, x, y), f(t, x, y) = (fx, fy).

    Fills the seven stages K (the last is f at the end) and returns the 5th-order end state.
    """
    K[0, 0], K[0, 1] = fx, fy
    for i in range(1, 6):
        sx = 0.0
        sy = 0.0
        for j in range(i):
            sx += A[i, j] * K[j, 0]
            sy += A[i, j] * K[j, 1]
        K[i, 0], K[i, 1] = _rhs(mode, t + C[i] * hh, x + hh * sx, y + hh * sy, V, fc, us, eta,
                                a, b, decay_omega, power, viscous)
    sx = 0.0
    sy = 0.0
    for j in range(6):
        sx += B[j] * K[j, 0]
        sy += B[j] * K[j, 1]
    xn = x + hh * sx
    yn = y + hh * sy
    K[6, 0], K[6, 1] = _rhs(mode, t + hh, xn, yn, V, fc, us, eta, a, b, decay_omega, power,
                            viscous)
    return xn, yn


def _step_error(x, y, xn, yn, hh, E, K, rtol, atol):
    """Embedded error estimate of a step, in units of the tolerance (RMS norm, as scipy)."""
    ex = 0.0
    ey = 0.0
    for j in range(7):
        ex += E[j] * K[j, 0]
        ey += E[j] * K[j, 1]
    scx = atol + rtol * max(abs(x), abs(xn))
    scy = atol + rtol * max(abs(y), abs(yn))
    return math.sqrt(0.5 * ((hh * ex / scx) ** 2 + (hh * ey / scy) ** 2))


def _polish(mode, k, t, x, y, fx, fy, hh, s, V, fc, us, eta, a, b, decay_omega, power,
            viscous, band, rtol, atol, C, A, B, E, K):
    """Event at fraction `s` of the step (from the dense output) polished on the step itself.

    The quartic interpolant is an order less accurate than the step: one Newton update of s on
    guard k, evaluated by a step of s hh from the step's start, then the state there by another
    (both 5th order). Returns (s, x, y), or s and nan where a partial step fails the error
    test (a field that changes too fast there: the interpolant's root is kept).
    """
    xs, ys = _stages(mode, t, x, y, fx, fy, s * hh, V, fc, us, eta, a, b, decay_omega, power,
                     viscous, C, A, B, K)
    if _step_error(x, y, xs, ys, s * hh, E, K, rtol, atol) > 1.0:
        return s, math.nan, math.nan
    g = _guard(mode, k, t + s * hh, xs, ys, V, fc, us, eta, b, band)
    rate = _guard_rate(mode, k, t + s * hh, K[6, 0], K[6, 1], us, eta)
    if rate == 0.0:
        return s, xs, ys
    s_new = min(1.0, max(0.0, s - g / (rate * hh)))
    if s_new == s:
        return s, xs, ys
    xn, yn = _stages(mode, t, x, y, fx, fy, s_new * hh, V, fc, us, eta, a, b, decay_omega,
                     power, viscous, C, A, B, K)
    if _step_error(x, y, xn, yn, s_new * hh, E, K, rtol, atol) > 1.0:
        return s, math.nan, math.nan
    return s_new, xn, yn


def _project(K, P, q):
    """Dense-output coefficients q = K^T P of a step (scipy's RkDenseOutput)."""
    for c in range(2):
        for j in range(4):
            acc = 0.0
            for i in range(7):
                acc += K[i, c] * P[i, j]
            q[c, j] = acc


def _dense(q, h, x0, y0, s):
    px = s * (q[0, 0] + s * (q[0, 1] + s * (q[0, 2] + s * q[0, 3])))
    py = s * (q[1, 0] + s * (q[1, 1] + s * (q[1, 2] + s * q[1, 3])))
    return x0 + h * px, y0 + h * py


def _classify(t, x, y, V, fc, us, eta, b, band):
    w = V - y
    if w > band:
        return SLIP_POS
    if w < -band:
        return SLIP_NEG
    fa = -x + us * math.cos(eta * t) + fc
    if abs(fa) <= b:
        return STICK
    return TRANS_POS if fa > 0 else TRANS_NEG


#: `_advance` status codes.
FINISHED, BUDGET, UNDERFLOW, CHATTER, FULL = (int(code) for code in KernelCode)


def _friction(mode, t, x, y, V, fc, us, eta, a, b, decay_omega, power, viscous):
    """Friction over k in `mode` (as `SwitchEngine._friction_over_k`)."""
    if mode == SLIP_POS or mode == SLIP_NEG:
        lam = _slip(a, b, abs(V - y), decay_omega, power, viscous)
        return lam if mode == SLIP_POS else -lam
    if mode == STICK:
        return (V - y) - (-x + us * math.cos(eta * t) + fc)
    return -b if mode == TRANS_POS else b


def _advance(t, x, y, mode, h, t_end, max_pieces, model, dt, next_index, first_sample, samples,
             events):
    """Integrate the switch model from (t, x, y, mode) towards t_end at constant inputs.

    Each accepted step (cut at its first guard zero) is one piece, as in `HybridEngine`.
    With dt > 0, writes the grid samples k dt (k from next_index) into `samples` from row
    `first_sample` on; with dt = 0, the end of every piece; with dt < 0, none. Mode changes
    between stick and the rest go to `events` (t, x, y, 1.0 for stick / 0.0 for slip). Stops
    when t_end is reached (FINISHED), after max_pieces pieces (BUDGET), at a step-size
    underflow or chattering, or when a buffer is full (FULL: call again).
    `model` holds the inputs, model terms and tolerances in the order of `MODEL_FIELDS`.
    Returns (status, t, x, y, mode, h, next_index, n_samples, n_events, pieces), n_samples
    counting the rows of `samples` filled, from 0.
    """
    V, fc, us, eta, a, b = model[0], model[1], model[2], model[3], model[4], model[5]
    decay_omega, power, viscous, band = model[6], model[7], model[8], model[9]
    rtol, atol, max_step, graze = model[10], model[11], model[12], model[13]
    C, A, B, E, P = RK_C, RK_A, RK_B, RK_E, RK_P
    n_samples = first_sample
    n_events = 0
    pieces = 0
    instant = 0
    K = np.empty((7, 2))
    Kp = np.empty((7, 2))  # the stages of `_polish` (K stays the step's, for the samples)
    q = np.empty((2, 4))
    capacity = samples.shape[0]
    fx, fy = _rhs(mode, t, x, y, V, fc, us, eta, a, b, decay_omega, power, viscous)
    while t < t_end:
        if pieces >= max_pieces:
            return BUDGET, t, x, y, mode, h, next_index, n_samples, n_events, pieces
        if n_events >= events.shape[0] - 1 or (dt == 0.0 and n_samples >= capacity):
            return FULL, t, x, y, mode, h, next_index, n_samples, n_events, pieces
        if dt > 0.0:
            room = capacity - n_samples  # the grid points this step can reach
            if math.floor(min(t + min(h, max_step), t_end) / dt + 1e-9) - next_index >= room:
                return FULL, t, x, y, mode, h, next_index, n_samples, n_events, pieces
        pieces += 1
        span = t_end - t
        # The event model's stick is exact linear motion: its steps do not size the slip's.
        exact = band == 0.0 and mode == STICK
        hh = min(max_step if exact else h, max_step, span)
        while True:
            if span - hh < SLIVER_RELATIVE * max(1.0, abs(t)):
                hh = span  # no sliver step at the end
            xn, yn = _stages(mode, t, x, y, fx, fy, hh, V, fc, us, eta, a, b, decay_omega,
                             power, viscous, C, A, B, K)
            err = _step_error(x, y, xn, yn, hh, E, K, rtol, atol)
            if err <= 1.0:
                factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR,
                                                           SAFETY * err ** ERROR_EXPONENT)
                if exact:
                    pass
                elif hh == span and hh < h:
                    h = max(h, hh)  # a clipped step says nothing about the next one
                else:
                    h = min(max_step, hh * factor)
                break
            hh *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
            if hh < MIN_RELATIVE_STEP * max(1.0, abs(t)):
                return UNDERFLOW, t, x, y, mode, h, next_index, n_samples, n_events, pieces - 1
        # Earliest guard zero inside the step: a sign change (bisection on the dense output), or
        # a dip below zero and back, found from the sign change of the guard's rate.
        hit_k = -1
        hit_s = 2.0
        _project(K, P, q)
        for k in range(4):
            g1 = _guard(mode, k, t + hh, xn, yn, V, fc, us, eta, b, band)
            if g1 == math.inf or g1 == -math.inf:
                continue
            g0 = _guard(mode, k, t, x, y, V, fc, us, eta, b, band)
            s_hit = 2.0
            if g1 < 0.0:
                if g0 < 0.0:
                    s_hit = 0.0
                else:
                    s_hit = _bisect_guard(mode, k, q, t, hh, x, y, V, fc, us, eta, b, band,
                                          0.0, 1.0)
            elif g0 > graze * max(1.0, abs(t)):  # not a mode that starts on this boundary
                r0 = _guard_rate(mode, k, t, K[0, 0], K[0, 1], us, eta)
                r1 = _guard_rate(mode, k, t + hh, K[6, 0], K[6, 1], us, eta)
                if r0 < 0.0 < r1:
                    s_hit = _dip(mode, k, q, t, hh, x, y, V, fc, us, eta, b, band, graze)
            if s_hit < hit_s:
                hit_s, hit_k = s_hit, k
        if hit_k < 0:
            t_stop, x_stop, y_stop = t + hh, xn, yn
        else:
            x_stop = math.nan
            if band == 0.0 and hit_s > 0.0:  # the event model: event times to the step's order
                hit_s, x_stop, y_stop = _polish(mode, hit_k, t, x, y, fx, fy, hh, hit_s, V, fc,
                                                us, eta, a, b, decay_omega, power, viscous,
                                                band, rtol, atol, C, A, B, E, Kp)
            if math.isnan(x_stop):
                x_stop, y_stop = _dense(q, hh, x, y, hit_s)
            t_stop = t + hit_s * hh
        # Samples of this piece, [t, t_stop].
        if dt > 0.0:
            last = math.floor(t_stop / dt + 1e-9)  # a k dt past t_stop by rounding: at t_stop
            while next_index <= last:
                ts = next_index * dt
                if ts >= t_stop:
                    xs, ys = x_stop, y_stop
                else:
                    xs, ys = _dense(q, hh, x, y, (ts - t) / hh)
                samples[n_samples, 0], samples[n_samples, 1] = ts, xs
                samples[n_samples, 2] = ys
                samples[n_samples, 3] = _friction(mode, ts, xs, ys, V, fc, us, eta, a, b,
                                                  decay_omega, power, viscous)
                samples[n_samples, 4] = 1.0 if mode == STICK else 0.0
                n_samples += 1
                next_index += 1
        elif dt == 0.0 and t_stop > t:
            samples[n_samples, 0], samples[n_samples, 1] = t_stop, x_stop
            samples[n_samples, 2] = y_stop
            samples[n_samples, 3] = _friction(mode, t_stop, x_stop, y_stop, V, fc, us, eta, a,
                                              b, decay_omega, power, viscous)
            samples[n_samples, 4] = 1.0 if mode == STICK else 0.0
            n_samples += 1
        instant = instant + 1 if t_stop == t else 0
        if instant > MAX_INSTANT_SWITCHES:
            return CHATTER, t, x, y, mode, h, next_index, n_samples, n_events, pieces
        if hit_k < 0:
            t, x, y = t_stop, x_stop, y_stop
            fx, fy = K[6, 0], K[6, 1]
            continue
        new = _target(mode, hit_k, t_stop, x_stop, y_stop, V, fc, us, eta, b, band)
        if new == STICK and band == 0.0:
            y_stop = V  # the event model's stick: exactly on the belt
        if (mode == STICK) != (new == STICK):
            events[n_events, 0], events[n_events, 1] = t_stop, x_stop
            events[n_events, 2] = y_stop
            events[n_events, 3] = 1.0 if new == STICK else 0.0
            n_events += 1
        t, x, y, mode = t_stop, x_stop, y_stop, new
        fx, fy = _rhs(mode, t, x, y, V, fc, us, eta, a, b, decay_omega, power, viscous)
    return FINISHED, t, x, y, mode, h, next_index, n_samples, n_events, pieces


def _rollout(t, x, y, h, points, V, fc, sample, model, out):
    """Advance through `points` with the inputs V[k], fc[k] over (points[k-1], points[k]].

    What `CompiledSwitchEngine.advance_to` does call by call (an input change reclassifies the
    mode from the state), in one compiled loop. Writes (x, y) at the points where `sample`;
    returns (status, t, number of samples written).
    """
    events = np.empty((EVENT_BUFFER, 4))
    no_samples = np.empty((0, 5))
    step_model = model.copy()  # its inputs V, fc set per point
    us, eta, b, band = model[2], model[3], model[5], model[9]
    mode = _classify(t, x, y, V[0], fc[0], us, eta, b, band)
    n = 0
    for k in range(points.shape[0]):
        if k > 0 and (V[k] != V[k - 1] or fc[k] != fc[k - 1]):
            mode = _classify(t, x, y, V[k], fc[k], us, eta, b, band)
        step_model[0], step_model[1] = V[k], fc[k]
        status = FULL
        while status == FULL:
            status, t, x, y, mode, h, _, _, _, _ = _advance(
                t, x, y, mode, h, points[k], NO_BUDGET, step_model, -1.0, 0, 0, no_samples,
                events)
        if status != FINISHED:
            return status, t, n
        if sample[k]:
            out[n, 0] = x
            out[n, 1] = y
            n += 1
    return FINISHED, t, n


if njit is not None:
    _slip = njit(cache=True)(_slip)
    _rhs = njit(cache=True)(_rhs)
    _guard = njit(cache=True)(_guard)
    _guard_rate = njit(cache=True)(_guard_rate)
    _dense_rate = njit(cache=True)(_dense_rate)
    _bisect_guard = njit(cache=True)(_bisect_guard)
    _dip = njit(cache=True)(_dip)
    _target = njit(cache=True)(_target)
    _stages = njit(cache=True)(_stages)
    _step_error = njit(cache=True)(_step_error)
    _polish = njit(cache=True)(_polish)
    _project = njit(cache=True)(_project)
    _dense = njit(cache=True)(_dense)
    _classify = njit(cache=True)(_classify)
    _friction = njit(cache=True)(_friction)
    _advance = njit(cache=True)(_advance)
    _rollout = njit(cache=True)(_rollout)

#: `_advance` as Python calls it (numba's dispatcher when compiled).
ADVANCE: Callable[..., tuple] = _advance
#: `_rollout` as Python calls it.
ROLLOUT: Callable[..., tuple] = _rollout


#: Events and solver points one `_advance` call can hold before it returns FULL.
EVENT_BUFFER = 256
POINT_BUFFER = 4096
#: `max_pieces` of an advance without a work budget.
NO_BUDGET = np.iinfo(np.int64).max


def switch_transitions(p: OscillatorParams, x0: float, xdot0: float, transient: float,
                       n_transitions: int, max_time: float, rtol: float = SWITCH_RTOL
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Stick -> slip transitions (t [s], x [m]) of the switch model after `transient` [s].

    Constant inputs (belt speed `p.base_velocity`, no force command); tolerances as
    `SwitchEngine`'s defaults.
    """
    if njit is None:
        raise RuntimeError('numba is not installed: use the pure-Python engines')
    _check_law(p)
    omega = p.omega
    V, band = p.base_velocity / omega, p.stick_band / omega
    model = _model_arguments(p, V, 0.0, rtol)
    t, x, y = 0.0, float(x0), xdot0 / omega
    h = min(MAX_STEP_FRACTION / max(1.0, p.eta), FIRST_STEP)
    mode = _classify(t, x, y, V, 0.0, p.u_s, p.eta, p.static_deflection, band)
    no_samples = np.empty((0, 5))
    times: list[np.ndarray] = []
    positions: list[np.ndarray] = []
    found = 0
    while found < n_transitions:
        events = np.empty((2 * (n_transitions - found) + 2, 4))
        status, t, x, y, mode, h, _, _, n_events, _ = ADVANCE(
            t, x, y, mode, h, max_time * omega, NO_BUDGET, model, -1.0, 0, 0,
            no_samples, events)
        slips = events[:n_events][(events[:n_events, 3] == 0.0)
                                  & (events[:n_events, 0] >= transient * omega)]
        times.append(slips[:, 0])
        positions.append(slips[:, 1])
        found += len(slips)
        if status != FULL:
            break
    t_out, x_out = np.concatenate(times)[:n_transitions], np.concatenate(positions)
    return t_out / omega, x_out[:n_transitions]


def rollout(p: OscillatorParams, x0: float, xdot0: float, t0: float, points: np.ndarray,
            base_velocity: np.ndarray, force: np.ndarray, sample: np.ndarray,
            rtol: float = SWITCH_RTOL) -> tuple[Status, np.ndarray, np.ndarray]:
    """The switch model from (x0 [m], xdot0 [m/s]) at t0 [s] through `points` [s] (increasing).

    Over (points[k-1], points[k]] the belt speed is base_velocity[k] [m/s] and the force
    command force[k] [N]; the state is returned at the points where `sample` is true. The same
    as `CompiledSwitchEngine.advance_to` point by point (tests/test_kernel.py), in one call.
    Returns (status, x [m], x' [m/s]): 'finished', or 'failed' with the states reached.
    """
    if njit is None:
        raise RuntimeError('numba is not installed: use the pure-Python engines')
    _check_law(p)
    omega, k = p.omega, p.stiffness
    V = np.ascontiguousarray(base_velocity, dtype=float) / omega
    fc = np.ascontiguousarray(force, dtype=float) / k
    model = _model_arguments(p, 0.0, 0.0, rtol)
    h = min(MAX_STEP_FRACTION / max(1.0, p.eta), FIRST_STEP)
    out = np.empty((int(np.count_nonzero(sample)), 2))
    status, _, n = ROLLOUT(t0 * omega, float(x0), xdot0 / omega, h,
                           np.ascontiguousarray(points, dtype=float) * omega, V, fc,
                           np.ascontiguousarray(sample, dtype=np.bool_), model, out)
    return KernelCode(status).status, out[:n, 0], out[:n, 1] * omega


def _model_arguments(p: OscillatorParams, V: float, fc: float, rtol: float,
                     exact_stick: bool = False) -> np.ndarray:
    """The model array of `_advance` (`MODEL_FIELDS`; non-dimensional inputs V, fc).

    `exact_stick`: the event model (no band, v_rel = 0 exactly in stick) with the event
    engine's absolute tolerance; otherwise the switch model with `SwitchEngine`'s.
    """
    omega = p.omega
    scale = state_scale(p)
    if exact_stick:
        band, atol = 0.0, rtol * max(p.u0, SCALE_FLOOR)
    else:
        band = p.stick_band / omega
        atol = min(rtol * scale, BAND_TOLERANCE_FRACTION * band)
    curve = p.law_traits.slip_curve
    if curve is SlipCurve.STRIBECK:
        shape = (omega / p.stribeck_velocity, p.stribeck_exponent,
                 p.viscous_damping * omega / p.stiffness)
    else:
        shape = (p.decay * omega, 1.0 if curve is SlipCurve.EXPONENTIAL else 0.0, 0.0)
    return np.array((V, fc, p.u_s, p.eta, p.kinetic_deflection, p.static_deflection, *shape,
                     band, rtol, atol, MAX_STEP_FRACTION / max(1.0, p.eta),
                     GRAZE_RELATIVE * scale), dtype=float)


class _KernelAdvance(HybridEngine):
    """`advance_to` by the compiled `_advance`, for an engine whose model the kernel has.

    Subclasses set `_exact_stick` (event model or switch model) and list this class before
    the pure-Python engine they compile.
    """

    _exact_stick = False
    _rk: RkMotion  # the pure-Python engine's stepper: its first step size

    def _start_kernel(self, rtol: float) -> None:
        if njit is None:
            raise RuntimeError('numba is not installed: use the pure-Python engine')
        self._rtol = rtol
        self._h = self._rk.stepper.h
        # The parameters' part is fixed for the engine's life (a parameter change makes a new
        # engine); an advance sets only the inputs V, fc (`_kernel_model`).
        self._model = _model_arguments(self.params, 0.0, 0.0, rtol, self._exact_stick)
        self._model_inputs: Optional[tuple[float, float]] = None
        self._points = np.empty((POINT_BUFFER, 5))  # reused: what is kept is copied out
        self._found = np.empty((EVENT_BUFFER, 4))
        # Load (or compile) the kernel now, not in the first step of a real-time loop: an
        # advance to the current time does no work.
        ADVANCE(self._t, self._x, self._y, int(self._mode), self._h, self._t, 0,
                self._kernel_model(), 0.0, 0, 0, self._points, self._found)

    def _kernel_model(self) -> np.ndarray:
        """The model array of `_advance` with the current inputs."""
        inputs = (self._inputs.V, self._inputs.f_c)
        if inputs != self._model_inputs:
            self._model[0], self._model[1] = inputs
            self._model_inputs = inputs
        return self._model

    def advance_to(self, t: float, base_velocity: Optional[float] = None,
                   external_force: Optional[float] = None,
                   sample_dt: Optional[float] = None,
                   max_pieces: Optional[int] = None, *, samples: bool = True) -> Advance:
        """As `HybridEngine.advance_to`."""
        target, events, out = self._begin_advance(t, base_velocity, external_force, sample_dt,
                                                  max_pieces, samples)
        model = self._kernel_model()
        budget = NO_BUDGET if max_pieces is None else max_pieces
        if not samples:
            dt, next_index, buffer = -1.0, 0, self._points  # the kernel writes no samples
        elif out.dt is None:
            dt, next_index, buffer = 0.0, 0, self._points
        else:
            assert out.next_index is not None  # set with the grid
            dt, next_index = out.dt, out.next_index
            count = max(0, math.floor(target / dt + 1e-9) - next_index + 1)
            buffer = np.empty((count + 1, 5))  # this advance's own: filled over the calls
        filled = 0
        status = FULL
        while status == FULL:
            status, t_end, x, y, mode, self._h, next_index, n_samples, n_events, used = ADVANCE(
                self._t, self._x, self._y, int(self._mode), self._h, target, budget,
                model, dt, next_index, filled, buffer, self._found)
            budget -= used
            if samples and out.dt is None and n_samples:  # solver points: the buffer is reused
                kept = buffer[:n_samples].copy()  # the stick column becomes bool in build()
                out.chunks.append((kept[:, 0], kept[:, 1], kept[:, 2], kept[:, 3], kept[:, 4]))
            elif out.dt is not None:
                filled = n_samples
            if n_events:
                omega = self._omega
                events.extend(Event(row[0] / omega, 'stick' if row[3] else 'slip', row[1],
                                    row[2] * omega) for row in self._found[:n_events].tolist())
            self._t, self._x, self._y = t_end, x, y
            if mode != self._mode:
                self._mode = Mode(mode)
                self._enter(self._mode)
        if filled:  # one chunk of strided columns: build() makes the arrays
            out.chunks.append(tuple(buffer[:filled, j] for j in range(5)))
        if out.dt is not None:
            out.next_index = next_index
        return self._end_advance(out, events, *self._outcome(status, max_pieces))

    def _outcome(self, status: int, max_pieces: Optional[int]) -> tuple[Status, str]:
        """`Advance.status` and message of a kernel status."""
        code = KernelCode(status)
        if code is KernelCode.FINISHED:
            return code.status, ''
        if code is KernelCode.BUDGET:
            return code.status, f'work budget of {max_pieces} pieces used up at t = {self.t!r} s'
        if code is KernelCode.UNDERFLOW:
            return code.status, (f'step size underflow at t={self._t!r} (at t = {self.t!r} s, '
                              f'{self._mode.label})')
        return code.status, (f'mode chattering at t = {self.t!r} s: more than '
                          f'{MAX_INSTANT_SWITCHES} mode changes without advancing')


class CompiledSwitchEngine(_KernelAdvance, SwitchEngine):
    """`SwitchEngine` with `advance_to` compiled (numba).

    The same model, integrator, events, samples, work budget and failures; the pure-Python
    `SwitchEngine` is the reference (tests/test_kernel.py holds the two together).
    `make_engine` uses it when numba is installed.
    """

    def __init__(self, params: OscillatorParams, x0: float = 0.0, xdot0: float = 0.0,
                 t0: float = 0.0, rtol: float = SWITCH_RTOL) -> None:
        _check_law(params)
        super().__init__(params, x0, xdot0, t0, rtol)
        self._start_kernel(rtol)


#: The laws of the compiled event engine (Coulomb's arcs are closed forms in `EventEngine`).
EVENT_LAWS = tuple(str(law) for law, t in LAW_TRAITS.items() if t.compiled_event)


class CompiledEventEngine(_KernelAdvance, EventEngine):
    """`EventEngine` for the exponential and Stribeck laws with `advance_to` compiled (numba).

    The event model (exact stick on the belt, no band; transitions at v_rel = 0 and
    abs(F_a) = mu_s u0, eqs. 5-6) integrated by the kernel's Dormand-Prince 5(4) at the event
    engine's tolerances, roots located by bisection on the dense output. The pure-Python
    `EventEngine` is the reference (tests/test_kernel.py holds the two together);
    `make_engine(method='event')` uses it when numba is installed.
    """

    _exact_stick = True

    def __init__(self, params: OscillatorParams, x0: float = 0.0, xdot0: float = 0.0,
                 t0: float = 0.0, rtol: float = 1e-12) -> None:
        if params.friction_law not in EVENT_LAWS:
            raise ValueError(f'the compiled event engine has the {" and ".join(EVENT_LAWS)} '
                             f'laws, not {params.friction_law!r}: use EventEngine')
        super().__init__(params, x0, xdot0, t0, rtol)
        self._start_kernel(rtol)
