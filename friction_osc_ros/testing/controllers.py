"""Reference controllers: callables `(t, x, v[, obs]) -> force [N]` for scenarios and tests.

`damping` is demo_controller's law; `pid` is the position controller whose integral action hunts
under Coulomb friction with mu_s > mu_k (Canudas de Wit et al. 1995, section on PID hunting);
`pid_coulomb` is a PID on the scenario's reference with Coulomb feed-forward, the usual friction
compensation. Each is `vectorized`: called with numbers it answers a number, called with arrays
(one entry per plant of a batch: x[N], v[N], the fields of `obs` [N]) it answers forces[N], by
the same formula (a non-finite measurement gives 0 N for that plant alone).
"""
import math
from typing import Any, Callable, Union

import numpy as np

Controller = Callable[..., Any]
Number = Union[float, np.ndarray]


def _finite(value: Number) -> Any:
    """math.isfinite of a number, np.isfinite of an array (one formula for both)."""
    return math.isfinite(value) if isinstance(value, (int, float)) else np.isfinite(value)


def _where(condition: Any, value: Number, otherwise: Number) -> Number:
    """`value` where `condition` holds, else `otherwise` (a number, or element-wise)."""
    if isinstance(condition, (bool, np.bool_)):
        return value if condition else otherwise
    return np.where(condition, value, otherwise)


class Damping:
    """F = -gain x' (active damping; demo_controller's law)."""

    vectorized = True

    def __init__(self, gain: float = 0.8):
        self.gain = gain

    def __repr__(self) -> str:
        return f'damping(gain={self.gain!r})'

    def __call__(self, t: float, x: Number, v: Number) -> Number:
        """The force [N] for x [m] and x' [m/s] (numbers, or arrays of a batch)."""
        finite = _finite(v)
        return _where(finite, -self.gain * _where(finite, v, 0.0), 0.0)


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

    def __call__(self, t: float, x: Number, v: Number) -> Number:
        """The force [N] for x [m] and x' [m/s] (numbers, or arrays of a batch)."""
        finite = _finite(x) & _finite(v)
        error = _where(finite, self.target - x, 0.0)
        self.integral = self.integral + error * self.period
        return _where(finite, self.kp * error + self.ki * self.integral
                      - self.kd * _where(finite, v, 0.0), 0.0)


class PIDCoulomb:
    """A PID on the reference with Coulomb feed-forward (friction compensation).

    e = r - x with r the scenario's reference position (else `target`); the damping acts on
    v - v_r (v_r the reference velocity, else 0); the feed-forward cancels the kinetic friction
    the belt exerts on a mass moving as planned, F_C sgn(v_belt - v_r) (eq. 2's Coulomb term):

        F = kp e + ki integral(e) - kd (v - v_r) - coulomb sgn(v_belt - v_r)
    """

    vectorized = True

    def __init__(self, kp: float, ki: float, kd: float, period: float, coulomb: float,
                 target: float = 0.0):
        self.kp, self.ki, self.kd, self.period = kp, ki, kd, period
        self.coulomb, self.target = coulomb, target
        self.integral: Number = 0.0

    def __repr__(self) -> str:
        return (f'pid_coulomb(kp={self.kp!r}, ki={self.ki!r}, kd={self.kd!r}, '
                f'period={self.period!r}, coulomb={self.coulomb!r}, target={self.target!r})')

    def __call__(self, t: float, x: Number, v: Number, obs: Any) -> Number:
        """The force [N] for x [m], x' [m/s] and the observation (numbers, or arrays)."""
        finite = _finite(x) & _finite(v)
        reference = _where(_finite(obs.reference_position), obs.reference_position,
                           self.target)
        planned = _where(_finite(obs.reference_velocity), obs.reference_velocity, 0.0)
        error = _where(finite, reference - x, 0.0)
        self.integral = self.integral + error * self.period
        relative = obs.base_velocity - planned
        feed_forward = self.coulomb * _where(_finite(relative), np.sign(relative), 0.0)
        return _where(finite, self.kp * error + self.ki * self.integral
                      - self.kd * (_where(finite, v, 0.0) - planned) - feed_forward, 0.0)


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
