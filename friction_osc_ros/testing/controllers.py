"""Reference controllers: callables `(t, x, v[, obs]) -> force [N]` for scenarios and tests.

`damping` is demo_controller's law; `pid` is the position controller whose integral action hunts
under Coulomb friction with mu_s > mu_k (Canudas de Wit et al. 1995, section on PID hunting);
`pid_coulomb` is a PID on the scenario's reference with Coulomb feed-forward, the usual friction
compensation. Each is `vectorized`: called with numbers it answers a number, called with arrays
(one entry per plant asked: x[M], v[M], the fields of `obs` [M], `obs.plants` their indices in
the batch) it answers forces[M], by the same formula, its state kept per plant (a non-finite
measurement gives 0 N for that plant alone).
"""
import math
from typing import Any, Union

import numpy as np

Number = Union[float, np.ndarray]


def _batch(*values: Any) -> bool:
    """True if any value is an array (a batch of plants), False for one plant's numbers."""
    return any(isinstance(value, np.ndarray) for value in values)


class Damping:
    """F = -gain x' (active damping; demo_controller's law)."""

    vectorized = True

    def __init__(self, gain: float = 0.8):
        self.gain = gain

    def __repr__(self) -> str:
        return f'damping(gain={self.gain!r})'

    def __call__(self, t: float, x: Number, v: Number, obs: Any = None) -> Number:
        """The force [N] for x [m] and x' [m/s] (numbers, or arrays of a batch)."""
        if not isinstance(v, np.ndarray):  # one plant
            return -self.gain * v if math.isfinite(v) else 0.0
        finite = np.isfinite(v)
        return np.where(finite, -self.gain * np.where(finite, v, 0.0), 0.0)


class PID:
    """F = kp e + ki integral(e) + kd de/dt on the measured position, e = target - x.

    The derivative acts on -x' (no kick on target changes); the integral is a rectangle rule
    over the controller `period` [s], one per plant when called with arrays.
    """

    vectorized = True

    def __init__(self, target: float, kp: float, ki: float, kd: float, period: float):
        self.target, self.kp, self.ki, self.kd, self.period = target, kp, ki, kd, period
        self.integral: Number = 0.0

    def __repr__(self) -> str:
        return (f'pid(target={self.target!r}, kp={self.kp!r}, ki={self.ki!r}, kd={self.kd!r}, '
                f'period={self.period!r})')

    def law(self, error: Number, integral: Number, v: Number) -> Number:
        """kp e + ki integral(e) - kd x' (for numbers and arrays alike)."""
        return self.kp * error + self.ki * integral - self.kd * v

    def integrate(self, errors: np.ndarray, obs: Any) -> np.ndarray:
        """The integrals of the plants asked, after adding errors * period.

        `obs.plants` are their indices in a batch of `obs.size`; without them, the whole arrays.
        """
        plants = getattr(obs, 'plants', None)
        if plants is None:
            self.integral = self.integral + errors * self.period
            return np.asarray(self.integral)
        if not isinstance(self.integral, np.ndarray) or len(self.integral) != obs.size:
            self.integral = np.zeros(obs.size)
        self.integral[plants] = self.integral[plants] + errors * self.period
        return self.integral[plants]

    def __call__(self, t: float, x: Number, v: Number, obs: Any = None) -> Number:
        """The force [N] for x [m] and x' [m/s] (numbers, or arrays of a batch)."""
        if not (isinstance(x, np.ndarray) or isinstance(v, np.ndarray)):  # one plant
            if not (math.isfinite(x) and math.isfinite(v)):
                return 0.0
            error = self.target - x
            self.integral += error * self.period
            return self.law(error, self.integral, v)
        finite = np.isfinite(x) & np.isfinite(v)
        errors = np.where(finite, self.target - x, 0.0)
        integral = self.integrate(errors, obs)
        return np.where(finite, self.law(errors, integral, np.where(finite, v, 0.0)), 0.0)


class PIDCoulomb(PID):
    """A PID on the reference with Coulomb feed-forward (friction compensation).

    e = r - x with r the scenario's reference position (else `target`); the damping acts on
    v - v_r (v_r the reference velocity, else 0); the feed-forward cancels the kinetic friction
    the belt exerts on a mass moving as planned, F_C sgn(v_belt - v_r) (eq. 2's Coulomb term):

        F = kp e + ki integral(e) - kd (v - v_r) - coulomb sgn(v_belt - v_r)
    """

    def __init__(self, kp: float, ki: float, kd: float, period: float, coulomb: float,
                 target: float = 0.0):
        super().__init__(target, kp, ki, kd, period)
        self.coulomb = coulomb

    def __repr__(self) -> str:
        return (f'pid_coulomb(kp={self.kp!r}, ki={self.ki!r}, kd={self.kd!r}, '
                f'period={self.period!r}, coulomb={self.coulomb!r}, target={self.target!r})')

    def __call__(self, t: float, x: Number, v: Number, obs: Any) -> Number:  # type: ignore[override]
        """The force [N] for x [m], x' [m/s] and the observation (numbers, or arrays)."""
        r, vr, belt = obs.reference_position, obs.reference_velocity, obs.base_velocity
        if not _batch(x, v, r, vr, belt):  # one plant
            if not (math.isfinite(x) and math.isfinite(v)):
                return 0.0
            r = r if math.isfinite(r) else self.target
            vr = vr if math.isfinite(vr) else 0.0
            error = r - x
            self.integral += error * self.period
            relative = belt - vr
            sign = math.copysign(1.0, relative) if relative else 0.0
            return self.law(error, self.integral, v - vr) - self.coulomb * (
                sign if math.isfinite(relative) else 0.0)
        finite = np.isfinite(x) & np.isfinite(v)
        reference = np.where(np.isfinite(r), r, self.target)
        planned = np.where(np.isfinite(vr), vr, 0.0)
        errors = np.where(finite, reference - x, 0.0)
        integral = self.integrate(errors, obs)
        drift = belt - planned
        signs = np.where(np.isfinite(drift), np.sign(drift), 0.0)
        return np.where(finite, self.law(errors, integral,
                                         np.where(finite, v, 0.0) - planned)
                        - self.coulomb * signs, 0.0)


def damping(gain: float = 0.8) -> Damping:
    """F = -gain x' (active damping; demo_controller's law)."""
    return Damping(gain)


def pid(target: float, kp: float, ki: float, kd: float, period: float) -> PID:
    """The PID of `PID` on a fixed target [m]."""
    return PID(target, kp, ki, kd, period)


def pid_coulomb(kp: float, ki: float, kd: float, period: float, coulomb: float,
                target: float = 0.0) -> PIDCoulomb:
    """The PID with Coulomb feed-forward of `PIDCoulomb` (coulomb = mu_k N [N])."""
    return PIDCoulomb(kp, ki, kd, period, coulomb, target)
