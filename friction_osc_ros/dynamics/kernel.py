"""Compiled switch-model kernel (numba) for long runs at constant inputs: the sweeps of Fig. 10.

The same model, integrator and tolerances as `SwitchEngine` (Dormand-Prince 5(4) with scipy's
tableau and dense output, signed band and static-limit events, eq. 19's stick field), written as
one numba function that returns the stick -> slip transitions. Event times are located by
bisection on the dense output instead of brentq; a guard that dips below zero and returns within
one step is found, as the engine finds it, from the sign change of its rate. `available()` says
whether numba is installed; the pure-Python engine remains the reference (tests/test_kernel.py
checks that both agree).
"""
import math

import numpy as np
from scipy.integrate import RK45

from .constants import (
    BAND_TOLERANCE_FRACTION,
    BISECTIONS,
    ERROR_EXPONENT,
    FIRST_STEP,
    GRAZE_RELATIVE,
    MAX_FACTOR,
    MAX_STEP_FRACTION,
    MIN_FACTOR,
    Mode,
    SAFETY,
    SCALE_FLOOR,
    SWITCH_RTOL,
)
from .params import OscillatorParams

try:
    from numba import njit
except ImportError:  # numba is optional
    njit = None  # type: ignore[assignment]

_TABLEAU = (np.array(RK45.C, dtype=float), np.array(RK45.A, dtype=float),
            np.array(RK45.B, dtype=float), np.array(RK45.E, dtype=float),
            np.array(RK45.P, dtype=float))
# The shared Mode vocabulary as plain ints (numba freezes module globals as constants).
SLIP_POS, SLIP_NEG, STICK = int(Mode.SLIP_POS), int(Mode.SLIP_NEG), int(Mode.STICK)
TRANS_POS, TRANS_NEG = int(Mode.TRANSITION_POS), int(Mode.TRANSITION_NEG)


def available() -> bool:
    """True if numba is installed (the kernel can run)."""
    return njit is not None


def _rhs(mode, t, x, y, V, fc, us, eta, a, b, decay_omega, exponential):
    w = V - y
    drive = us * math.cos(eta * t) + fc
    if mode == SLIP_POS or mode == SLIP_NEG:
        lam = a
        if exponential:
            lam = a + (b - a) * math.exp(-decay_omega * abs(w))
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


def _target(mode, k, t, x, y, V, fc, us, eta, b):
    if mode == SLIP_POS or mode == SLIP_NEG:
        fa = -x + us * math.cos(eta * t) + fc
        if abs(fa) <= b:
            return STICK
        return TRANS_POS if fa > 0 else TRANS_NEG
    if k == 0:
        return SLIP_POS
    if k == 1:
        return SLIP_NEG
    if mode == STICK:
        return TRANS_POS if k == 2 else TRANS_NEG
    return STICK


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


def _transitions(t, x, y, t_start, t_end, n_max, V, fc, us, eta, a, b, decay_omega,
                 exponential, band, rtol, atol, max_step, graze, C, A, B, E, P):
    """Integrate from t to t_end; record up to n_max stick -> slip times and x after t_start."""
    times = np.empty(n_max)
    xs = np.empty(n_max)
    count = 0
    mode = _classify(t, x, y, V, fc, us, eta, b, band)
    h = min(max_step, FIRST_STEP)
    K = np.empty((7, 2))
    q = np.empty((2, 4))
    fx, fy = _rhs(mode, t, x, y, V, fc, us, eta, a, b, decay_omega, exponential)
    while t < t_end and count < n_max:
        span = t_end - t
        hh = min(h, span)
        while True:
            K[0, 0], K[0, 1] = fx, fy
            for i in range(1, 6):
                sx = 0.0
                sy = 0.0
                for j in range(i):
                    sx += A[i, j] * K[j, 0]
                    sy += A[i, j] * K[j, 1]
                K[i, 0], K[i, 1] = _rhs(mode, t + C[i] * hh, x + hh * sx, y + hh * sy, V, fc,
                                        us, eta, a, b, decay_omega, exponential)
            sx = 0.0
            sy = 0.0
            for j in range(6):
                sx += B[j] * K[j, 0]
                sy += B[j] * K[j, 1]
            xn = x + hh * sx
            yn = y + hh * sy
            K[6, 0], K[6, 1] = _rhs(mode, t + hh, xn, yn, V, fc, us, eta, a, b, decay_omega,
                                    exponential)
            ex = 0.0
            ey = 0.0
            for j in range(7):
                ex += E[j] * K[j, 0]
                ey += E[j] * K[j, 1]
            scx = atol + rtol * max(abs(x), abs(xn))
            scy = atol + rtol * max(abs(y), abs(yn))
            err = math.sqrt(0.5 * ((hh * ex / scx) ** 2 + (hh * ey / scy) ** 2))
            if err <= 1.0:
                factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR,
                                                           SAFETY * err ** ERROR_EXPONENT)
                if not (hh == span and hh < h):
                    h = min(max_step, hh * factor)
                break
            hh *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
        # Earliest guard zero inside the step: a sign change (bisection on the dense output), or
        # a dip below zero and back, found from the sign change of the guard's rate.
        hit_k = -1
        hit_s = 2.0
        projected = False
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
                    if not projected:
                        _project(K, P, q)
                        projected = True
                    s_hit = _bisect_guard(mode, k, q, t, hh, x, y, V, fc, us, eta, b, band,
                                          0.0, 1.0)
            elif g0 > graze * max(1.0, abs(t)):  # not a mode that starts on this boundary
                r0 = _guard_rate(mode, k, t, K[0, 0], K[0, 1], us, eta)
                r1 = _guard_rate(mode, k, t + hh, K[6, 0], K[6, 1], us, eta)
                if r0 < 0.0 < r1:
                    if not projected:
                        _project(K, P, q)
                        projected = True
                    s_hit = _dip(mode, k, q, t, hh, x, y, V, fc, us, eta, b, band, graze)
            if s_hit < hit_s:
                hit_s, hit_k = s_hit, k
        if hit_k < 0:
            t, x, y = t + hh, xn, yn
            fx, fy = K[6, 0], K[6, 1]
            continue
        _project(K, P, q)
        xe, ye = _dense(q, hh, x, y, hit_s)
        te = t + hit_s * hh
        new = _target(mode, hit_k, te, xe, ye, V, fc, us, eta, b)
        if mode == STICK and new != STICK and te >= t_start:
            times[count] = te
            xs[count] = xe
            count += 1
        t, x, y, mode = te, xe, ye, new
        fx, fy = _rhs(mode, t, x, y, V, fc, us, eta, a, b, decay_omega, exponential)
    return times[:count], xs[:count], t, x, y


if njit is not None:
    _rhs = njit(cache=True)(_rhs)
    _guard = njit(cache=True)(_guard)
    _guard_rate = njit(cache=True)(_guard_rate)
    _dense_rate = njit(cache=True)(_dense_rate)
    _bisect_guard = njit(cache=True)(_bisect_guard)
    _dip = njit(cache=True)(_dip)
    _target = njit(cache=True)(_target)
    _project = njit(cache=True)(_project)
    _dense = njit(cache=True)(_dense)
    _classify = njit(cache=True)(_classify)
    _transitions = njit(cache=True)(_transitions)


def switch_transitions(p: OscillatorParams, x0: float, xdot0: float, transient: float,
                       n_transitions: int, max_time: float, rtol: float = SWITCH_RTOL
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Stick -> slip transitions (t [s], x [m]) of the switch model after `transient` [s].

    Constant inputs (belt speed `p.base_velocity`, no force command); tolerances as
    `SwitchEngine`'s defaults.
    """
    if njit is None:
        raise RuntimeError('numba is not installed: use the pure-Python engines')
    omega = p.omega
    band = p.stick_band / omega
    V = p.base_velocity / omega
    scale = max(p.u0, abs(V), abs(p.u_s), SCALE_FLOOR)
    atol = min(rtol * scale, BAND_TOLERANCE_FRACTION * band)
    times, xs, _, _, _ = _transitions(
        0.0, float(x0), xdot0 / omega, transient * omega, max_time * omega, n_transitions, V,
        0.0, p.u_s, p.eta, p.kinetic_deflection, p.static_deflection, p.decay * omega,
        p.friction_law == 'exponential', band, rtol, atol, MAX_STEP_FRACTION / max(1.0, p.eta),
        GRAZE_RELATIVE * scale, *_TABLEAU)
    return times / omega, xs
