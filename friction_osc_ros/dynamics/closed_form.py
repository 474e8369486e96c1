"""The paper's closed forms in SI units (sections 3.1 and 4.3, as docs/model.md corrects them).

Section 3.1 (moving base, Coulomb's law, no drive) assumes v0 > 0; the formulas use
V = v0/omega, a = mu_k u0 and b = mu_s u0. Velocities passed in and returned are physical
(m/s); the phase plane of the paper is (x, x'/omega).
"""
from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from .params import OscillatorParams


@dataclass(frozen=True)
class LimitCycle:
    """The steady stick-slip orbit chi_ss of eq. (11).

    The slip arc is the circle (x - a)^2 + (x'/omega)^2 = radius^2, i.e. an ellipse in the SI
    phase plane (x, x') with semi-axes `radius` [m] and `velocity_radius` [m/s]; the stick
    segment is x' = `stick_velocity`, `stick_start` <= x <= `stick_end`.
    """

    centre: tuple[float, float]
    radius: float
    velocity_radius: float
    stick_velocity: float
    stick_start: float
    stick_end: float

    def points(self, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
        """(x [m], x' [m/s]) along the closed orbit: slip arc, then the stick segment."""
        a = self.centre[0]
        omega = self.velocity_radius / self.radius if self.radius > 0 else 1.0
        V = self.stick_velocity / omega
        start = math.atan2(V, self.stick_end - a)      # breakaway point P_b
        end = math.atan2(V, self.stick_start - a)      # arrival on the belt, P_a
        sweep = (start - end) % (2 * math.pi) or 2 * math.pi
        theta = start - np.linspace(0.0, sweep, n)     # clockwise in (x, x'/omega)
        x = a + self.radius * np.cos(theta)
        v = omega * self.radius * np.sin(theta)
        return (np.concatenate((x, [self.stick_end])),
                np.concatenate((v, [self.stick_velocity])))


def _section3(p: OscillatorParams) -> tuple[float, float, float, float]:
    """Check that section 3.1 applies and return (omega, V, a, b)."""
    if not p.law_traits.closed_form:
        raise ValueError('closed forms of section 3.1 need `friction_law` = coulomb, '
                         f'got {p.friction_law!r}.')
    if p.drive_amplitude != 0.0:
        raise ValueError('closed forms of section 3.1 need `drive_amplitude` = 0, '
                         f'got {p.drive_amplitude!r}.')
    if not p.base_velocity > 0:
        raise ValueError(f'closed forms of section 3.1 need `base_velocity` > 0, '
                         f'got {p.base_velocity!r}.')
    return p.omega, p.base_velocity / p.omega, p.kinetic_deflection, p.static_deflection


def critical_base_velocity(p: OscillatorParams, x0: float, xdot0: float) -> float:
    """v0* [m/s] of eq. (14): the belt speed whose Gamma_s boundary passes through P0."""
    omega, a = p.omega, p.kinetic_deflection
    return math.hypot(omega * (x0 - a), xdot0)


def in_pure_slip_region(p: OscillatorParams, x0: float, xdot0: float) -> bool:
    """True if P0 lies in Gamma_s (eq. 9): the motion is pure slip on the circle (10)."""
    omega, V, a, _ = _section3(p)
    return (x0 - a) ** 2 + (xdot0 / omega) ** 2 < V ** 2


def steady_stick_duration(p: OscillatorParams) -> float:
    """Stick duration of the limit cycle [s], eq. (12): 2 u0 (mu_s - mu_k) / v0."""
    _section3(p)
    return 2.0 * p.u0 * (p.mu_static - p.mu_kinetic) / p.base_velocity


def steady_slip_duration(p: OscillatorParams) -> float:
    """Slip duration of the limit cycle [s], eq. (13) corrected: (2 pi - arccos q) / omega."""
    omega, V, a, b = _section3(p)
    d2 = (b - a) ** 2
    return (2.0 * math.pi - math.acos((V * V - d2) / (V * V + d2))) / omega


def steady_period(p: OscillatorParams, x0: float, xdot0: float) -> float:
    """Period of the steady motion from P0 [s]: 2 pi/omega in pure slip, else eq. (12) + (13)."""
    omega, *_ = _section3(p)
    if in_pure_slip_region(p, x0, xdot0) or p.mu_static == p.mu_kinetic:
        return 2.0 * math.pi / omega
    return steady_stick_duration(p) + steady_slip_duration(p)


def limit_cycle(p: OscillatorParams) -> LimitCycle:
    """The limit curve chi_ss of eq. (11): centre (a, 0), radius, and the stick segment."""
    omega, V, a, b = _section3(p)
    radius = math.hypot(V, b - a)
    return LimitCycle(centre=(a, 0.0), radius=radius, velocity_radius=omega * radius,
                      stick_velocity=p.base_velocity, stick_start=2.0 * a - b, stick_end=b)


def max_displacement(p: OscillatorParams, x0: float, xdot0: float) -> float:
    """Steady maximum displacement [m] (section 3.1.2).

    x_max = a + sqrt(V^2 + u0^2 (mu_s - mu_k)^2) for v0 < v0* (stick-slip), x_b (the same at
    V = V*) for v0 = v0*, and x_c = a + sqrt((x0 - a)^2 + xdot0^2/omega^2) in pure slip.
    """
    omega, V, a, b = _section3(p)
    if in_pure_slip_region(p, x0, xdot0):
        return a + math.hypot(x0 - a, xdot0 / omega)
    return a + math.hypot(V, b - a)


def transient_slip_modes(p: OscillatorParams, x0: float, xdot0: float) -> Optional[int]:
    """Number n of slip modes before the first stick (eqs. 15-18, as docs/model.md corrects them).

    n = 0 on Gamma_ts (eq. 15); on the belt line x' = v0 the n-th segment is
    u0 (mu_s + 2 (n - 1) mu_k) < abs(x0) <= u0 (mu_s + 2 n mu_k); off it, the discs of radius^2
    V^2 + u0^2 [mu_s + (2n - 1) mu_k]^2 about (+a, 0) below the line and (-a, 0) above it.
    Returns None where the mass never sticks (P0 in Gamma_s, or mu_k = 0 outside Gamma_ts).
    """
    omega, V, a, b = _section3(p)
    y0 = xdot0 / omega

    def from_belt_line(x: float) -> Optional[int]:
        if abs(x) <= b:
            return 0
        if a == 0.0:
            return None
        return math.ceil((abs(x) - b) / (2.0 * a))

    if y0 == V:
        return from_belt_line(x0)
    centre = a if y0 < V else -a
    r2 = (x0 - centre) ** 2 + y0 ** 2
    if y0 < V and r2 < V * V:
        return None
    # First arrival on the belt line: left of the disc from below, right of it from above.
    d = math.sqrt(max(r2 - V * V, 0.0))
    arrival = centre - d if y0 < V else centre + d
    later = from_belt_line(arrival)
    return None if later is None else 1 + later


def steady_dissipated_energy(p: OscillatorParams) -> float:
    """Energy dissipated by friction per limit cycle [J]: integral of lambda v_rel dt.

    Zero in stick; on the slip arc lambda = mu_k Fn and the integral is
    mu_k Fn (v0 dt_sl + 2 u0 (mu_s - mu_k)) (eqs. 11 and 13).
    """
    _section3(p)
    return p.mu_kinetic * p.normal_force * (
        p.base_velocity * steady_slip_duration(p) + 2.0 * p.u0 * (p.mu_static - p.mu_kinetic))


def pure_slip_radius(p: OscillatorParams, x0: float, xdot0: float) -> float:
    """Radius [m] of the pure-slip circle chi_s (eq. 10) through P0, in (x, x'/omega)."""
    return math.hypot(x0 - p.kinetic_deflection, xdot0 / p.omega)


def forced_initial_condition(p: OscillatorParams) -> tuple[float, float]:
    """(x0 [m], xdot0 [m/s]) of eq. (26): a + u_s/(1 - eta^2), 0 (eta != 1)."""
    eta = p.eta
    if eta == 1.0:
        raise ValueError('eq. (26) has no finite initial condition at resonance (eta = 1).')
    return p.kinetic_deflection + p.u_s / (1.0 - eta * eta), 0.0


def forced_slip_velocity(p: OscillatorParams, t: np.ndarray) -> np.ndarray:
    """x'(t) [m/s] of eq. (27) from the initial condition (26) while v_rel > 0.

    x' = -omega u_s eta sin(Omega t) / (1 - eta^2).
    """
    eta = p.eta
    return -p.omega * p.u_s * eta * np.sin(p.drive_frequency * np.asarray(t)) / (1.0 - eta ** 2)


def forced_critical_base_velocity(p: OscillatorParams) -> float:
    """v0* [m/s] of eq. (30): omega u_s eta / abs(1 - eta^2), for the initial condition (26).

    Above it the relative velocity never vanishes and the response is independent of v0
    (Coulomb's law). Infinite at resonance.
    """
    if not p.law_traits.closed_form:
        raise ValueError('eq. (30) holds for `friction_law` = coulomb; use '
                         'analysis.critical_base_velocity_numeric for the exponential law.')
    eta = p.eta
    if eta == 1.0:
        return math.inf
    return p.omega * abs(p.u_s) * eta / abs(1.0 - eta * eta)
