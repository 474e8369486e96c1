"""Quantities of a sampled motion (a `dynamics.Trajectory`: simulated or read from a log).

Pure numpy: the plots and the figure report use them; nothing here draws.
"""
import math
from typing import Optional

import numpy as np

from ..dynamics import Trajectory


def is_forced(data: Trajectory) -> bool:
    """True if the motion has a harmonic drive (F0 != 0, Omega > 0; unknown: False)."""
    p = data.params
    return p is not None and p.drive_amplitude != 0 and p.drive_frequency > 0


def cycle_window(data: Trajectory) -> Optional[tuple[float, float]]:
    """The last full cycle [s]: a forcing period if driven, else between the last two slips."""
    if data.params is not None and is_forced(data):
        period = 2 * math.pi / data.params.drive_frequency
        if data.t[-1] - data.t[0] >= period:
            return data.t[-1] - period, data.t[-1]
    slips = [e.t for e in data.events if e.kind == 'slip']
    if len(slips) >= 2:
        return slips[-2], slips[-1]
    return None


def dissipated_energy(data: Trajectory, window: tuple[float, float]) -> float:
    """Energy dissipated by friction in `window` [J]: the integral of lambda (v0 - x') dt.

    v0 is the belt speed in effect at each sample (`Trajectory.belt_speed`: a log's recorded
    one), not only the model's constant.
    """
    v0 = data.belt_speed()
    m = (data.t >= window[0]) & (data.t <= window[1])
    return float(np.trapezoid(data.friction[m] * (v0[m] - data.v[m]), data.t[m]))


def transition_phases(data: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(phase Omega t mod 2 pi [rad], x [m]) at the stick -> slip transitions (section 4.1)."""
    omega_drive = data.params.drive_frequency if data.params is not None else 0.0
    slips = [e for e in data.events if e.kind == 'slip']
    t = np.array([e.t for e in slips])
    return np.mod(omega_drive * t, 2 * math.pi), np.array([e.x for e in slips])
