"""Embedded Dormand-Prince 5(4) stepper for the oscillator's two states, with dense output.

The Butcher tableau, error weights and dense-output matrix are scipy's (`RK45`), so the method is
the one `solve_ivp(method='RK45')` uses; the stepping is written with plain floats because for a
2-state system numpy's per-call overhead dominates (the switch engine runs 6-8x faster than
solve_ivp RK45 at the same tolerances: benchmarks/bench_dynamics.py).
"""
import math
from typing import Any, Callable, Optional

from scipy.integrate import RK45

from .constants import (
    ERROR_EXPONENT,
    FIRST_STEP,
    MAX_FACTOR,
    MIN_FACTOR,
    MIN_RELATIVE_STEP,
    SAFETY,
    SLIVER_RELATIVE,
)

VectorField = Callable[[float, float, float], tuple[float, float]]
#: Coefficients of one component's quartic interpolant.
Quartic = tuple[float, float, float, float]

_C = [float(c) for c in RK45.C]
_A = [[float(a) for a in row] for row in RK45.A]
_B = [float(b) for b in RK45.B]
_E = [float(e) for e in RK45.E]
_P = [[float(p) for p in row] for row in RK45.P]
C2, C3, C4, C5 = _C[1:5]
A21 = _A[1][0]
A31, A32 = _A[2][:2]
A41, A42, A43 = _A[3][:3]
A51, A52, A53, A54 = _A[4][:4]
A61, A62, A63, A64, A65 = _A[5][:5]
B1, B2, B3, B4, B5, B6 = _B
E1, E2, E3, E4, E5, E6, E7 = _E
assert B2 == 0.0 and E2 == 0.0 and _C[5] == 1.0  # the Dormand-Prince structure unrolled below
assert ERROR_EXPONENT == -1.0 / (RK45.error_estimator_order + 1)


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
        self._q: Optional[tuple[Quartic, Quartic]] = None

    @property
    def f_new(self) -> tuple[float, float]:
        """f at the step's end (first stage of the next step)."""
        return self._end[2], self._end[3]

    def __call__(self, t: Any) -> tuple[Any, Any, Any, Any]:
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
        self.h = min(max_step, FIRST_STEP)

    def step(self, f: VectorField, t: float, x: float, y: float, t_bound: float,
             fx0: float, fy0: float) -> DenseStep:
        """Take one accepted step from t towards `t_bound` (never past it).

        `fx0, fy0` is f(t, x, y), passed in so the caller can reuse the last stage (FSAL).
        """
        span = t_bound - t
        h = min(self.h, self.max_step, span)
        rtol, atol = self.rtol, self.atol
        while True:
            if span - h < SLIVER_RELATIVE * max(1.0, abs(t)):
                h = span  # avoid a sliver step at the end
            # The six stages, unrolled: no Python loops over the tableau in the hot path.
            k1x, k1y = fx0, fy0
            k2x, k2y = f(t + C2 * h, x + h * A21 * k1x, y + h * A21 * k1y)
            k3x, k3y = f(t + C3 * h, x + h * (A31 * k1x + A32 * k2x),
                         y + h * (A31 * k1y + A32 * k2y))
            k4x, k4y = f(t + C4 * h, x + h * (A41 * k1x + A42 * k2x + A43 * k3x),
                         y + h * (A41 * k1y + A42 * k2y + A43 * k3y))
            k5x, k5y = f(t + C5 * h, x + h * (A51 * k1x + A52 * k2x + A53 * k3x + A54 * k4x),
                         y + h * (A51 * k1y + A52 * k2y + A53 * k3y + A54 * k4y))
            k6x, k6y = f(t + h, x + h * (A61 * k1x + A62 * k2x + A63 * k3x + A64 * k4x
                                         + A65 * k5x),
                         y + h * (A61 * k1y + A62 * k2y + A63 * k3y + A64 * k4y + A65 * k5y))
            x_new = x + h * (B1 * k1x + B3 * k3x + B4 * k4x + B5 * k5x + B6 * k6x)
            y_new = y + h * (B1 * k1y + B3 * k3y + B4 * k4y + B5 * k5y + B6 * k6y)
            k7x, k7y = f(t + h, x_new, y_new)
            ex = E1 * k1x + E3 * k3x + E4 * k4x + E5 * k5x + E6 * k6x + E7 * k7x
            ey = E1 * k1y + E3 * k3y + E4 * k4y + E5 * k5y + E6 * k6y + E7 * k7y
            scale_x = atol + rtol * max(abs(x), abs(x_new))
            scale_y = atol + rtol * max(abs(y), abs(y_new))
            err = math.sqrt(0.5 * ((h * ex / scale_x) ** 2 + (h * ey / scale_y) ** 2))
            if err <= 1.0:
                factor = MAX_FACTOR if err == 0.0 else min(
                    MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                if h == span and h < self.h:
                    self.h = max(self.h, h)  # a clipped step says nothing about the next one
                else:
                    self.h = min(self.max_step, h * factor)
                return DenseStep(t, h, (x, y, fx0, fy0), (x_new, y_new, k7x, k7y),
                                 [k1x, k2x, k3x, k4x, k5x, k6x, k7x],
                                 [k1y, k2y, k3y, k4y, k5y, k6y, k7y])
            h *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
            if h < MIN_RELATIVE_STEP * max(1.0, abs(t)):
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
        assert self._last is not None, 'committed() before piece()'
        step, field = self._last
        self._f0 = step.f_new if t == step.t_new else field(t, x, y)
