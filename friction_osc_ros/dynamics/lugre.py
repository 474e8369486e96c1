"""LuGre friction (Canudas de Wit, Olsson, Astrom, Lischinsky, IEEE TAC 40(3), 1995) on the belt.

State (x, y = dx/dt, z) in the engines' non-dimensional time t = omega tau, z [m] the mean bristle
deflection. With w = v0/omega - y = v_rel/omega and g the Stribeck curve (F_C = mu_k Fn,
F_S = mu_s Fn, docs/model.md section 9):

    dz/dt = w - abs(w) z / z_ss(w),   z_ss(w) = g(omega abs(w)) / sigma_0     (LuGre eq. 1-3)
    F / k = (sigma_0 z + sigma_1 omega dz/dt + sigma_2 omega w) / k          (LuGre eq. 4)
    y'    = -x + u_s cos(eta t) + f_c + F / k                                (paper eq. 3)

The bristle dynamics are stiff (their rate sigma_0 abs(v_rel) / g reaches 1e5 1/s at the LuGre
paper's parameters, where explicit Euler needs 1e-6 s steps), so the engine steps with the
L-stable linearly implicit Rosenbrock method of MATLAB's ode23s (Shampine & Reichelt, SIAM J. Sci.
Comput. 18, 1997) with the exact Jacobian, its embedded third-order error estimate and its
continuous extension. The stick flag is abs(v_rel) <= stick_band; its changes are located as the
switch engine locates its band crossings.
"""
from dataclasses import dataclass
import math
from typing import Any, Callable, Optional
import warnings

import numpy as np
from scipy.integrate import solve_ivp

from .constants import (
    GRAZE_RELATIVE,
    LUGRE_EXPONENT,
    LUGRE_FIRST_STEP_FRACTION,
    LUGRE_MAX_FACTOR,
    LUGRE_MIN_FACTOR,
    LUGRE_RTOL,
    LUGRE_SAFETY,
    MAX_STEP_FRACTION,
    MIN_RELATIVE_STEP,
    Mode,
    SLIVER_RELATIVE,
)
from .constants import LUGRE_D as D
from .constants import LUGRE_E32 as E32
from .engine import band_guards, Guard, HybridEngine, sin, slip_side
from .laws import stribeck_curve, stribeck_slope
from .params import OscillatorParams


@dataclass(frozen=True)
class LuGreScales:
    """The scales of the LuGre integration (non-dimensional, t = omega tau), engine and kernel.

    z: F_S / sigma_0 [m]; v: max(stick band, v_s) / omega; the largest and the first step.
    """

    z: float
    v: float
    max_step: float
    first_step: float

    @classmethod
    def of(cls, p: OscillatorParams) -> 'LuGreScales':
        """The scales of the model `p`."""
        max_step = MAX_STEP_FRACTION / max(1.0, p.eta)
        return cls(p.mu_static * p.normal_force / p.bristle_stiffness,
                   max(p.stick_band, p.stribeck_velocity) / p.omega, max_step,
                   min(max_step, LUGRE_FIRST_STEP_FRACTION
                       / math.sqrt(1.0 + p.bristle_stiffness / p.stiffness)))


class DissipativityWarning(UserWarning):
    """The LuGre parameters let the friction put energy into the motion."""


def dissipativity_bound(params: OscillatorParams) -> float:
    """The largest dissipative sigma_1 [N s/m], sigma_2 F_C / (F_S - F_C); inf if F_S = F_C."""
    f_c = params.mu_kinetic * params.normal_force
    f_s = params.mu_static * params.normal_force
    return params.viscous_damping * f_c / (f_s - f_c) if f_s > f_c else math.inf


def dissipativity_violation(params: OscillatorParams) -> Optional[str]:
    """Why the LuGre friction of `params` is not dissipative, or None.

    The map v_rel -> F is dissipative (storage sigma_0 z^2 / 2) exactly when
    sigma_1 <= sigma_2 F_C / (F_S - F_C) (any sigma_1 when F_S = F_C): bristles holding nearly
    F_S when v_rel jumps to a speed where g is near F_C give dz/dt ~ -v_rel (F_S - F_C) / F_C,
    and the power sigma_1 dz/dt v_rel then outweighs sigma_2 v_rel^2 (derivation: docs/model.md
    section 9). The LuGre paper's Table I (sigma_1 = sqrt(1e5), sigma_2 = 0.4) breaks it.
    """
    if not params.law_traits.bristles:
        return None
    bound = dissipativity_bound(params)
    if params.bristle_damping <= bound:
        return None
    return (f'`bristle_damping` sigma_1 = {params.bristle_damping:g} N s/m exceeds '
            f'sigma_2 F_C / (F_S - F_C) = {bound:g} N s/m, above which LuGre friction is not '
            'dissipative (it can put energy into the motion)')


class RosenbrockStep:
    """One accepted ode23s step [t_old, t_new] with its continuous extension.

    y(t_old + s h) = y0 + h [s (1 - s) k1 + s (s - 2d) k2] / (1 - 2d), second order.
    """

    __slots__ = ('t_old', 'h', 't_new', '_start', '_end', '_k1', '_k2')

    def __init__(self, t_old: float, h: float, start: tuple[float, float, float],
                 end: tuple[float, float, float], k1: tuple[float, float, float],
                 k2: tuple[float, float, float]) -> None:
        self.t_old, self.h, self.t_new = t_old, h, t_old + h
        self._start, self._end, self._k1, self._k2 = start, end, k1, k2

    def state(self, t: Any) -> tuple[Any, Any, Any]:
        """(x, y, z) at `t` (float or array)."""
        if type(t) is float and t == self.t_new:
            return self._end
        s = (t - self.t_old) / self.h
        a = s * (1.0 - s) / (1.0 - 2.0 * D) * self.h
        b = s * (s - 2.0 * D) / (1.0 - 2.0 * D) * self.h
        (x0, y0, z0), (k1x, k1y, k1z), (k2x, k2y, k2z) = self._start, self._k1, self._k2
        return x0 + a * k1x + b * k2x, y0 + a * k1y + b * k2y, z0 + a * k1z + b * k2z

    def __call__(self, t: Any) -> tuple[Any, Any, Any, Any]:
        """(x, y, dx/dt, dy/dt) of the extension at `t` (the engine's `Dense`)."""
        x, y, _ = self.state(t)
        s = (t - self.t_old) / self.h
        a = (1.0 - 2.0 * s) / (1.0 - 2.0 * D)
        b = (2.0 * s - 2.0 * D) / (1.0 - 2.0 * D)
        return x, y, a * self._k1[0] + b * self._k2[0], a * self._k1[1] + b * self._k2[1]


class LuGreEngine(HybridEngine):
    """The oscillator with LuGre friction: smooth, stiff, three states (x, x', z).

    `make_engine` returns it for ``friction_law='lugre'`` whatever the method: LuGre friction has
    no stick mode to switch or locate, only the stick flag abs(v_rel) <= stick_band.

    Parameters
    ----------
    params, x0, xdot0, t0
        As `HybridEngine`; ``params.friction_law`` must be 'lugre'.
    z0 : float
        Initial bristle deflection [m] (0: relaxed bristles).
    rtol : float
        Relative tolerance of the local error; the absolute tolerances are `rtol` times
        F_S / sigma_0 (position, deflection) and the larger of stick_band and v_s (velocity).

    Warns
    -----
    DissipativityWarning
        If `dissipativity_violation` finds the parameters non-dissipative.
    """

    def __init__(self, params: OscillatorParams, x0: float = 0.0, xdot0: float = 0.0,
                 t0: float = 0.0, z0: float = 0.0, rtol: float = LUGRE_RTOL) -> None:
        if not params.law_traits.bristles:
            raise ValueError(f'LuGreEngine needs `friction_law` = lugre, got '
                             f'{params.friction_law!r}.')
        if not math.isfinite(z0):
            raise ValueError(f'`z0` must be finite, got {z0!r}.')
        if not rtol > 0:
            raise ValueError(f'`rtol` must be positive, got {rtol!r}.')
        reason = dissipativity_violation(params)
        if reason is not None:
            warnings.warn(reason, DissipativityWarning, stacklevel=2)
        p = params
        omega, k, sigma_0 = p.omega, p.stiffness, p.bristle_stiffness
        f_c, f_s = p.mu_kinetic * p.normal_force, p.mu_static * p.normal_force
        self._c0 = sigma_0 / k
        self._c1 = p.bristle_damping * omega / k
        self._c2 = p.viscous_damping * omega / k
        self._zc, self._zd = f_c / sigma_0, (f_s - f_c) / sigma_0  # z_ss = zc + zd exp(..)
        self._vs = p.stribeck_velocity / omega
        self._exponent = p.stribeck_exponent
        self._band = p.stick_band / omega
        scales = LuGreScales.of(p)
        z_scale = scales.z
        self._rtol = rtol
        self._atol = (rtol * z_scale, rtol * scales.v, rtol * z_scale)
        self._max_step = scales.max_step
        self._h = scales.first_step
        self._z = float(z0)
        self._piece: Optional[RosenbrockStep] = None
        super().__init__(params, x0, xdot0, t0)
        self._graze = GRAZE_RELATIVE * max(z_scale, self._band)
        exit_up, exit_down, enter_pos, enter_neg = band_guards(
            self, self._band, lambda t, x, y: Mode.STICK)
        self._guard_table = {Mode.STICK: (exit_up, exit_down), Mode.SLIP_POS: (enter_pos,),
                             Mode.SLIP_NEG: (enter_neg,)}

    # ----------------------------------------------------------------- public state
    @property
    def bristle(self) -> float:
        """Current mean bristle deflection z [m]."""
        return self._z

    # ----------------------------------------------------------------- model
    def _steady_deflection(self, speed: Any) -> Any:
        """z_ss = g(v) / sigma_0 [m] at abs(w) = `speed` (the Stribeck curve, LuGre eq. 3)."""
        return stribeck_curve(speed, self._zc, self._zd, self._vs, self._exponent)

    def _rates(self, t: float, x: float, y: float, z: float) -> tuple[float, float, float]:
        w = self._inputs.V - y
        speed = abs(w)
        z_rate = w - speed * z / self._steady_deflection(speed)
        y_rate = (-x + self._u_s * math.cos(self._eta * t) + self._inputs.f_c
                  + self._c0 * z + self._c1 * z_rate + self._c2 * w)
        return y, y_rate, z_rate

    def _jacobian(self, x: float, y: float, z: float) -> tuple[float, float, float, float]:
        """(d y'/dy, d y'/dz, d z'/dy, d z'/dz); the x row and d y'/dx = -1 are constant."""
        w = self._inputs.V - y
        speed = abs(w)
        z_ss = self._steady_deflection(speed)
        slope = (stribeck_slope(speed, self._zd, self._vs, self._exponent)
                 if speed > 0.0 else 0.0)  # d z_ss / d speed
        sign = 1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0)
        # z' = w - phi(w) z, phi = abs(w) / z_ss(abs(w)); w = V - y.
        dphi_dw = sign * (1.0 / z_ss - speed * slope / (z_ss * z_ss))
        zy = -(1.0 - z * dphi_dw)
        zz = -speed / z_ss
        return self._c1 * zy - self._c2, self._c0 + self._c1 * zz, zy, zz

    def _friction_over_k(self, mode: Mode, t: Any, x: Any, y: Any) -> Any:
        z = self._bristle_at(t)
        w = self._inputs.V - y
        speed = abs(w)
        z_rate = w - speed * z / self._steady_deflection(speed)
        return self._c0 * z + self._c1 * z_rate + self._c2 * w

    def _bristle_at(self, t: Any) -> Any:
        """z at `t` within the current step (or now, between steps)."""
        return self._z if self._piece is None else self._piece.state(t)[2]

    # ----------------------------------------------------------------- engine specifics
    def _classify_state(self, t: float, x: float, y: float) -> Mode:
        side = slip_side(self._inputs.V - y, self._band)
        return Mode.STICK if side is None else side

    def _guards(self, mode: Mode) -> tuple[Guard, ...]:
        return self._guard_table[mode]

    def _enter(self, mode: Mode) -> None:
        self._piece = None  # the motion is smooth across a flag change: keep the step size

    def _commit(self, t: float, x: float, y: float) -> None:
        super()._commit(t, x, y)
        if self._piece is not None:
            self._z = self._piece.state(t)[2]
            self._piece = None

    def _next_piece(self, target: float) -> tuple[RosenbrockStep, float]:
        self._piece = self._step(target)
        return self._piece, self._piece.t_new

    def _collect(self, out: Any, dense: Any, t_stop: float) -> None:
        chunks = len(out.chunks)
        super()._collect(out, dense, t_stop)
        if len(out.chunks) > chunks:
            out.bristle.append(self._bristle_at(out.chunks[-1][0]))

    def _append_row(self, out: Any, t: float, x: float, y: float) -> None:
        super()._append_row(out, t, x, y)
        out.bristle_rows.append(self._bristle_at(t))

    # ----------------------------------------------------------------- ode23s
    def _step(self, t_bound: float) -> RosenbrockStep:
        """One accepted ode23s step from the current state towards `t_bound` (not past it)."""
        t, x, y, z = self._t, self._x, self._y, self._z
        fx, fy, fz = self._rates(t, x, y, z)
        jyy, jyz, jzy, jzz = self._jacobian(x, y, z)
        ty = -self._u_s * self._eta * sin(self._eta * t)  # d y' / dt
        atol_x, atol_y, atol_z = self._atol
        rtol = self._rtol
        span = t_bound - t
        h = min(self._h, self._max_step, span)
        while True:
            if span - h < SLIVER_RELATIVE * max(1.0, abs(t)):
                h = span
            hd = h * D
            # W = I - h d J, solved by elimination (W's z row is diagonally dominant).
            q = 1.0 - hd * jzz
            w = (hd, q, jyz, jzy, 1.0 + hd * hd - hd * jyy - hd * hd * jyz * jzy / q)
            k1 = _solve(w, fx, fy + hd * ty, fz)
            h2 = 0.5 * h
            g1 = self._rates(t + h2, x + h2 * k1[0], y + h2 * k1[1], z + h2 * k1[2])
            d2 = _solve(w, g1[0] - k1[0], g1[1] - k1[1], g1[2] - k1[2])
            k2 = (d2[0] + k1[0], d2[1] + k1[1], d2[2] + k1[2])
            x_new, y_new, z_new = x + h * k2[0], y + h * k2[1], z + h * k2[2]
            g2 = self._rates(t + h, x_new, y_new, z_new)
            k3 = _solve(w, g2[0] - E32 * (k2[0] - g1[0]) - 2.0 * (k1[0] - fx),
                       g2[1] - E32 * (k2[1] - g1[1]) - 2.0 * (k1[1] - fy) + hd * ty,
                       g2[2] - E32 * (k2[2] - g1[2]) - 2.0 * (k1[2] - fz))
            e = h / 6.0  # the local error estimate h/6 (k1 - 2 k2 + k3), in the max norm
            err = max(
                abs(e * (k1[0] - 2.0 * k2[0] + k3[0])) / (atol_x + rtol * max(abs(x), abs(x_new))),
                abs(e * (k1[1] - 2.0 * k2[1] + k3[1])) / (atol_y + rtol * max(abs(y), abs(y_new))),
                abs(e * (k1[2] - 2.0 * k2[2] + k3[2])) / (atol_z + rtol * max(abs(z), abs(z_new))))
            if err <= 1.0:
                factor = LUGRE_MAX_FACTOR if err == 0.0 else min(
                    LUGRE_MAX_FACTOR, LUGRE_SAFETY * err ** LUGRE_EXPONENT)
                if not (h == span and h < self._h):  # a clipped step says nothing of the next
                    self._h = min(self._max_step, h * factor)
                return RosenbrockStep(t, h, (x, y, z), (x_new, y_new, z_new), k1, k2)
            h *= (max(LUGRE_MIN_FACTOR, LUGRE_SAFETY * err ** LUGRE_EXPONENT)
                  if err < math.inf else LUGRE_MIN_FACTOR)
            if h < MIN_RELATIVE_STEP * max(1.0, abs(t)):
                raise FloatingPointError(f'step size underflow at t={t!r}')


def _solve(w: tuple[float, float, float, float, float], rx: float, ry: float,
           rz: float) -> tuple[float, float, float]:
    """Solve (I - h d J) k = r; `w` = (h d, 1 - h d J_zz, J_yz, J_zy, det / (1 - h d J_zz))."""
    hd, q, jyz, jzy, det = w
    ky = (ry - hd * rx + hd * jyz * rz / q) / det
    return rx + hd * ky, ky, (rz + hd * jzy * ky) / q


def friction_for_velocity(params: OscillatorParams, t: np.ndarray,
                          velocity: Callable[[float], float], z0: float = 0.0,
                          rtol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """LuGre friction along a prescribed relative velocity v_rel(t) [m/s] (no mass dynamics).

    Integrates LuGre eq. 1 with solve_ivp's Radau (stiff) from z(t[0]) = `z0`; returns
    (F [N], z [m]) at the times `t` [s] (increasing). Frictional lag is read off this.
    """
    f_c, f_s = params.mu_kinetic * params.normal_force, params.mu_static * params.normal_force
    sigma_0, v_s, i = params.bristle_stiffness, params.stribeck_velocity, params.stribeck_exponent

    def z_rate(tau: float, z: np.ndarray) -> np.ndarray:
        v = velocity(tau)
        return v - sigma_0 * abs(v) * z / stribeck_curve(abs(v), f_c, f_s - f_c, v_s, i)

    solution = solve_ivp(z_rate, (float(t[0]), float(t[-1])), [z0], method='Radau', t_eval=t,
                         rtol=rtol, atol=rtol * f_s / sigma_0)
    if not solution.success:
        raise FloatingPointError(solution.message)
    z = solution.y[0]
    v = np.array([velocity(tau) for tau in t])
    rate = v - sigma_0 * np.abs(v) * z / stribeck_curve(np.abs(v), f_c, f_s - f_c, v_s, i)
    return sigma_0 * z + params.bristle_damping * rate + params.viscous_damping * v, z
