"""LuGre rollouts compiled with numba: `LuGreEngine`'s ode23s steps through a timeline of inputs.

For identification, where one fit simulates the record hundreds of times: the same model,
method, tolerances and step-size control as `lugre.LuGreEngine` (without its stick-flag events,
which a rollout does not need), held to it by tests/test_lugre.py. Without numba,
`available()` is False and callers use the engine.
"""
import math

import numpy as np

from . import laws
from .constants import LUGRE_D as D
from .constants import LUGRE_E32 as E32
from .constants import (
    LUGRE_EXPONENT,
    LUGRE_MAX_FACTOR,
    LUGRE_MIN_FACTOR,
    LUGRE_RTOL,
    LUGRE_SAFETY,
    MIN_RELATIVE_STEP,
    SLIVER_RELATIVE,
    Status,
)
from .laws import stribeck_curve, stribeck_slope
from .lugre import LuGreScales
from .params import OscillatorParams

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is optional
    njit = None  # type: ignore[assignment]


def available() -> bool:
    """True if numba is installed."""
    return njit is not None


def _rates(t, x, y, z, V, fc, us, eta, c0, c1, c2, zc, zd, vs, power):
    w = V - y
    speed = abs(w)
    z_rate = w - speed * z / stribeck_curve(speed, zc, zd, vs, power)
    return y, -x + us * math.cos(eta * t) + fc + c0 * z + c1 * z_rate + c2 * w, z_rate


def _jacobian(y, z, V, c0, c1, c2, zc, zd, vs, power):
    w = V - y
    speed = abs(w)
    z_ss = stribeck_curve(speed, zc, zd, vs, power)
    slope = stribeck_slope(speed, zd, vs, power) if speed > 0.0 else 0.0
    sign = 1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0)
    dphi_dw = sign * (1.0 / z_ss - speed * slope / (z_ss * z_ss))
    zy = -(1.0 - z * dphi_dw)
    zz = -speed / z_ss
    return c1 * zy - c2, c0 + c1 * zz, zy, zz


def _solve(hd, q, jyz, jzy, det, rx, ry, rz):
    ky = (ry - hd * rx + hd * jyz * rz / q) / det
    return rx + hd * ky, ky, (rz + hd * jzy * ky) / q


def _rollout(t, x, y, z, h, points, V, fc, sample, us, eta, c0, c1, c2, zc, zd, vs, power,
             rtol, atol_x, atol_y, atol_z, max_step, min_relative, sliver, out):
    """Step to each point with its inputs; (x, y, z) at the sampled ones. (status, n)."""
    n = 0
    for k in range(points.shape[0]):
        target = points[k]
        while t < target:
            fx, fy, fz = _rates(t, x, y, z, V[k], fc[k], us, eta, c0, c1, c2, zc, zd, vs,
                                power)
            jyy, jyz, jzy, jzz = _jacobian(y, z, V[k], c0, c1, c2, zc, zd, vs, power)
            ty = -us * eta * math.sin(eta * t)
            span = target - t
            hh = min(h, max_step, span)
            while True:
                if span - hh < sliver * max(1.0, abs(t)):
                    hh = span
                hd = hh * D
                q = 1.0 - hd * jzz
                det = 1.0 + hd * hd - hd * jyy - hd * hd * jyz * jzy / q
                k1x, k1y, k1z = _solve(hd, q, jyz, jzy, det, fx, fy + hd * ty, fz)
                h2 = 0.5 * hh
                g1x, g1y, g1z = _rates(t + h2, x + h2 * k1x, y + h2 * k1y, z + h2 * k1z,
                                       V[k], fc[k], us, eta, c0, c1, c2, zc, zd, vs, power)
                d2x, d2y, d2z = _solve(hd, q, jyz, jzy, det, g1x - k1x, g1y - k1y, g1z - k1z)
                k2x, k2y, k2z = d2x + k1x, d2y + k1y, d2z + k1z
                xn, yn, zn = x + hh * k2x, y + hh * k2y, z + hh * k2z
                g2x, g2y, g2z = _rates(t + hh, xn, yn, zn, V[k], fc[k], us, eta, c0, c1, c2,
                                       zc, zd, vs, power)
                k3x, k3y, k3z = _solve(hd, q, jyz, jzy, det,
                                       g2x - E32 * (k2x - g1x) - 2.0 * (k1x - fx),
                                       g2y - E32 * (k2y - g1y) - 2.0 * (k1y - fy) + hd * ty,
                                       g2z - E32 * (k2z - g1z) - 2.0 * (k1z - fz))
                e = hh / 6.0
                err = max(abs(e * (k1x - 2.0 * k2x + k3x)) / (atol_x + rtol * max(abs(x),
                                                                                  abs(xn))),
                          abs(e * (k1y - 2.0 * k2y + k3y)) / (atol_y + rtol * max(abs(y),
                                                                                  abs(yn))),
                          abs(e * (k1z - 2.0 * k2z + k3z)) / (atol_z + rtol * max(abs(z),
                                                                                  abs(zn))))
                if err <= 1.0:
                    factor = LUGRE_MAX_FACTOR if err == 0.0 else min(
                        LUGRE_MAX_FACTOR, LUGRE_SAFETY * err ** LUGRE_EXPONENT)
                    if not (hh == span and hh < h):
                        h = min(max_step, hh * factor)
                    t, x, y, z = t + hh, xn, yn, zn
                    if hh == span:
                        t = target
                    break
                if err < math.inf:
                    hh *= max(LUGRE_MIN_FACTOR, LUGRE_SAFETY * err ** LUGRE_EXPONENT)
                else:
                    hh *= LUGRE_MIN_FACTOR
                if hh < min_relative * max(1.0, abs(t)):
                    return 1, n
        if sample[k]:
            out[n, 0] = x
            out[n, 1] = y
            out[n, 2] = z
            n += 1
    return 0, n


if njit is not None:
    from numba.extending import overload

    @overload(laws.exp)
    def _exp(value):  # the laws' exp of a float, in compiled code
        return lambda value: math.exp(value)

    stribeck_curve = njit(cache=True)(stribeck_curve)
    stribeck_slope = njit(cache=True)(stribeck_slope)
    _rates = njit(cache=True)(_rates)
    _jacobian = njit(cache=True)(_jacobian)
    _solve = njit(cache=True)(_solve)
    _rollout = njit(cache=True)(_rollout)


def rollout(p: OscillatorParams, x0: float, xdot0: float, z0: float, t0: float,
            points: np.ndarray, base_velocity: np.ndarray, force: np.ndarray,
            sample: np.ndarray, rtol: float = LUGRE_RTOL
            ) -> tuple[Status, np.ndarray, np.ndarray, np.ndarray]:
    """LuGre motion from (x0, xdot0, z0) at t0 [s] through `points` [s], as `kernel.rollout`.

    Returns (status, x [m], x' [m/s], z [m]) at the sampled points ('finished' or 'failed').
    """
    if njit is None:
        raise RuntimeError('numba is not installed: use LuGreEngine')
    omega, k, sigma_0 = p.omega, p.stiffness, p.bristle_stiffness
    f_c, f_s = p.mu_kinetic * p.normal_force, p.mu_static * p.normal_force
    scales = LuGreScales.of(p)
    z_scale, v_scale, max_step, h = scales.z, scales.v, scales.max_step, scales.first_step
    c0 = sigma_0 / k
    out = np.empty((int(np.count_nonzero(sample)), 3))
    status, n = _rollout(
        t0 * omega, float(x0), xdot0 / omega, float(z0), h,
        np.ascontiguousarray(points, dtype=float) * omega,
        np.ascontiguousarray(base_velocity, dtype=float) / omega,
        np.ascontiguousarray(force, dtype=float) / k, np.ascontiguousarray(sample, dtype=bool),
        p.u_s, p.eta, c0, p.bristle_damping * omega / k, p.viscous_damping * omega / k,
        f_c / sigma_0, (f_s - f_c) / sigma_0, p.stribeck_velocity / omega, p.stribeck_exponent,
        rtol, rtol * z_scale, rtol * v_scale, rtol * z_scale, max_step, MIN_RELATIVE_STEP,
        SLIVER_RELATIVE, out)
    return ((Status.FINISHED if status == 0 else Status.FAILED), out[:n, 0], out[:n, 1] * omega,
            out[:n, 2])
