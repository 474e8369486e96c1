"""Reference controllers as Python callables `(t, x, v) -> force [N]` (for scenarios and tests).

`damping` is demo_controller's law; `pid` is the position controller whose integral action hunts
under Coulomb friction with mu_s > mu_k (Canudas de Wit et al. 1995, section on PID hunting).
"""
import math
from typing import Callable

Controller = Callable[[float, float, float], float]


def damping(gain: float = 0.8) -> Controller:
    """F = -gain x' (active damping; demo_controller's law)."""

    def control(t: float, x: float, v: float) -> float:
        return -gain * v if math.isfinite(v) else 0.0

    return control


def pid(target: float, kp: float, ki: float, kd: float, period: float) -> Controller:
    """F = kp e + ki integral(e) + kd de/dt on the measured position, e = target - x.

    The derivative acts on -x' (no kick on target changes); the integral is a rectangle rule
    over the controller `period` [s].
    """
    state = {'integral': 0.0}

    def control(t: float, x: float, v: float) -> float:
        if not (math.isfinite(x) and math.isfinite(v)):
            return 0.0
        error = target - x
        state['integral'] += error * period
        return kp * error + ki * state['integral'] - kd * v

    return control
