"""Embedded Dormand-Prince 5(4) stepper for the oscillator's two states, with dense output.

The Butcher tableau, error weights and dense-output matrix are scipy's (`RK45`), so the method is
the one `solve_ivp(method='RK45')` uses; the stepping is written with plain floats because for a
2-state system numpy's per-call overhead dominates (see benchmarks/bench_dynamics.py: about 10x).
"""
import math
from typing import Callable, Optional

from scipy.integrate._ivp.rk import RK45

VectorField = Callable[[float, float, float], tuple[float, float]]

_C = [float(c) for c in RK45.C]
_A = [[float(a) for a in row] for row in RK45.A]
_B = [float(b) for b in RK45.B]
_E = [float(e) for e in RK45.E]
_P = [[float(p) for p in row] for row in RK45.P]
_N_STAGES = RK45.n_stages
#: Step-size controller constants, as scipy's `rk.py` names them.
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
_ERROR_EXPONENT = -1.0 / (RK45.error_estimator_order + 1)


class DenseStep:
    """One accepted step [t_old, t_new] with its quartic interpolant (scipy's RkDenseOutput).

    The interpolant's coefficients are computed on the first evaluation strictly inside the
    step; the ends return the step's own states and slopes.
    """

    __slots__ = ('t_old', 'h', 't_new', '_start', '_end', '_kx', '_ky', '_q')

    def __init__(self, t_old: float, h: float, start: tuple, end: tuple, kx: list,
                 ky: list) -> None:
        self.t_old, self.h, self.t_new = t_old, h, t_old + h
        self._start, self._end = start, end  # (x, y, dx, dy) at the ends
        self._kx, self._ky = kx, ky
        self._q = None

    @property
    def f_new(self) -> tuple[float, float]:
        """f at the step's end (first stage of the next step)."""
        return self._end[2], self._end[3]

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        """Return (x, y, dx/dt, dy/dt) of the interpolant at `t` (float or array)."""
        if type(t) is float:
            if t == self.t_new:
                return self._end
            if t == self.t_old:
                return self._start
        if self._q is None:
            self._q = (_project(self._kx), _project(self._ky))
        qx, qy = self._q
        s = (t - self.t_old) / self.h
        x0, y0 = self._start[0], self._start[1]
        x = x0 + self.h * s * (qx[0] + s * (qx[1] + s * (qx[2] + s * qx[3])))
        y = y0 + self.h * s * (qy[0] + s * (qy[1] + s * (qy[2] + s * qy[3])))
        dx = qx[0] + s * (2.0 * qx[1] + s * (3.0 * qx[2] + s * 4.0 * qx[3]))
        dy = qy[0] + s * (2.0 * qy[1] + s * (3.0 * qy[2] + s * 4.0 * qy[3]))
        return x, y, dx, dy


class Dopri5:
    """Adaptive Dormand-Prince 5(4) steps of ``(x, y)' = f(t, x, y)``.

    Parameters
    ----------
    rtol, atol : float
        Relative and absolute tolerances of the local error (RMS norm, as in scipy).
    max_step : float
        Largest step allowed (non-dimensional time).
    """

    def __init__(self, rtol: float, atol: float, max_step: float) -> None:
        if not (rtol > 0 and atol > 0 and max_step > 0):
            raise ValueError('`rtol`, `atol` and `max_step` must be positive.')
        self.rtol = rtol
        self.atol = atol
        self.max_step = max_step
        self.h = min(max_step, 1e-2)

    def step(self, f: VectorField, t: float, x: float, y: float, t_bound: float,
             fx0: float, fy0: float) -> DenseStep:
        """Take one accepted step from t towards `t_bound` (never past it).

        `fx0, fy0` is f(t, x, y), passed in so the caller can reuse the last stage (FSAL).
        """
        span = t_bound - t
        h = min(self.h, self.max_step, span)
        while True:
            if span - h < 1e-12 * max(1.0, abs(t)):
                h = span  # avoid a sliver step at the end
            kx = [fx0] + [0.0] * _N_STAGES
            ky = [fy0] + [0.0] * _N_STAGES
            for i in range(1, _N_STAGES):
                row = _A[i]
                sx = sy = 0.0
                for j in range(i):
                    sx += row[j] * kx[j]
                    sy += row[j] * ky[j]
                kx[i], ky[i] = f(t + _C[i] * h, x + h * sx, y + h * sy)
            sx = sy = 0.0
            for j in range(_N_STAGES):
                sx += _B[j] * kx[j]
                sy += _B[j] * ky[j]
            x_new = x + h * sx
            y_new = y + h * sy
            kx[_N_STAGES], ky[_N_STAGES] = f(t + h, x_new, y_new)
            ex = ey = 0.0
            for j in range(_N_STAGES + 1):
                ex += _E[j] * kx[j]
                ey += _E[j] * ky[j]
            scale_x = self.atol + self.rtol * max(abs(x), abs(x_new))
            scale_y = self.atol + self.rtol * max(abs(y), abs(y_new))
            err = math.sqrt(0.5 * ((h * ex / scale_x) ** 2 + (h * ey / scale_y) ** 2))
            if err <= 1.0:
                factor = MAX_FACTOR if err == 0.0 else min(
                    MAX_FACTOR, SAFETY * err ** _ERROR_EXPONENT)
                if h == span and h < self.h:
                    factor = 1.0  # a step clipped to the bound says nothing about the next one
                    self.h = max(self.h, h)
                else:
                    self.h = min(self.max_step, h * factor)
                return DenseStep(t, h, (x, y, fx0, fy0),
                                 (x_new, y_new, kx[_N_STAGES], ky[_N_STAGES]), kx, ky)
            h *= max(MIN_FACTOR, SAFETY * err ** _ERROR_EXPONENT)
            if h < 1e-15 * max(1.0, abs(t)):
                raise FloatingPointError(f'step size underflow at t={t!r}')


def _project(k: list[float]) -> tuple[float, float, float, float]:
    q = [0.0, 0.0, 0.0, 0.0]
    for i, ki in enumerate(k):
        row = _P[i]
        for j in range(4):
            q[j] += ki * row[j]
    return q[0], q[1], q[2], q[3]


class RkMotion:
    """Adaptive Dormand-Prince motion along one mode's vector field, reusing f (FSAL)."""

    def __init__(self, rtol: float, atol: float, max_step: float) -> None:
        self.stepper = Dopri5(rtol=rtol, atol=atol, max_step=max_step)
        self._f0: Optional[tuple[float, float]] = None
        self._last: Optional[tuple[DenseStep, VectorField]] = None

    def forget(self) -> None:
        """The vector field or the state changed: do not reuse the last stage."""
        self._f0 = None
        self._last = None

    def piece(self, field: VectorField, t: float, x: float, y: float,
              t_bound: float) -> tuple[DenseStep, float]:
        """One accepted step from (t, x, y) towards `t_bound`: (dense step, its end)."""
        if self._f0 is None:
            self._f0 = field(t, x, y)
        step = self.stepper.step(field, t, x, y, t_bound, *self._f0)
        self._last = (step, field)
        return step, step.t_new

    def committed(self, t: float, x: float, y: float) -> None:
        """The engine kept the state (t, x, y): reuse the last stage if it is the step's end."""
        step, field = self._last
        self._f0 = step.f_new if t == step.t_new else field(t, x, y)
