"""The reference experiments of the LuGre paper (Canudas de Wit et al., IEEE TAC 40(3), 1995).

Each function runs one experiment with the package's engines (pure numpy/scipy) and returns the
quantities the paper reports; tests/test_lugre.py asserts them and `friction_osc_figures --only
lugre` draws them. The plant always has its spring; where the paper's mass has none, the spring
is made negligible (k = `FREE_STIFFNESS`: its force stays below 1e-6 N over a metre).
"""
from dataclasses import dataclass
import math
from typing import Optional
import warnings

import numpy as np

from ..dynamics import (
    DissipativityWarning,
    HybridEngine,
    make_engine,
    OscillatorParams,
    simulate,
    Status,
    Trajectory,
)
from ..dynamics.lugre import friction_for_velocity

#: A spring too weak to matter: the paper's free mass.
FREE_STIFFNESS = 1e-6
#: Table I of the LuGre paper: sigma_0 = 1e5 N/m, sigma_1 = sqrt(1e5) N s/m, sigma_2 = 0.4 N s/m,
#: F_C = 1 N, F_S = 1.5 N, v_s = 1e-3 m/s, m = 1 kg (F_C, F_S as mu_k, mu_s with Fn = 1 N).
TABLE_I = OscillatorParams(mass=1.0, stiffness=FREE_STIFFNESS, normal_force=1.0, mu_static=1.5,
                           mu_kinetic=1.0, friction_law='lugre', stribeck_velocity=1e-3,
                           stribeck_exponent=2.0, viscous_damping=0.4, bristle_stiffness=1e5,
                           bristle_damping=math.sqrt(1e5), base_velocity=0.0)


def _engine(params: OscillatorParams) -> HybridEngine:
    """The engine, without the warning that Table I is not dissipative (known and stated)."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', DissipativityWarning)
        return make_engine(params)


@dataclass
class Presliding:
    """Force ramped to `peak` and back: time [s], force [N], displacement x [m], velocity."""

    t: np.ndarray
    force: np.ndarray
    x: np.ndarray
    v: np.ndarray
    peak: float

    def quasi_static(self, force: np.ndarray, params: OscillatorParams = TABLE_I) -> np.ndarray:
        """x = -(F_S / sigma_0) ln(1 - F / F_S): steady bristles (dz/dx = 1 - sigma_0 z / F_S)."""
        f_s = params.mu_static * params.normal_force
        return -(f_s / params.bristle_stiffness) * np.log1p(-np.asarray(force) / f_s)


def presliding(params: OscillatorParams = TABLE_I, peak_fraction: float = 0.95,
               duration: float = 20.0, sample_dt: float = 0.01) -> Presliding:
    """LuGre Fig. 3: a force F = (peak/2)(1 - cos(2 pi t / duration)) on a mass at rest.

    The force rises smoothly to ``peak_fraction F_S`` at duration/2 and returns to 0, through the
    plant's harmonic drive (amplitude -peak/2) and a constant command (+peak/2).
    """
    peak = peak_fraction * params.mu_static * params.normal_force
    p = params.replace(drive_amplitude=-peak / 2, drive_frequency=2 * math.pi / duration,
                       base_velocity=0.0)
    engine = _engine(p)
    advance = engine.advance_to(duration, external_force=peak / 2, sample_dt=sample_dt)
    s = advance.samples
    force = peak / 2 * (1.0 - np.cos(2 * math.pi * s.t / duration))
    return Presliding(t=s.t, force=force, x=s.x, v=s.v, peak=peak)


@dataclass
class FrictionalLag:
    """Friction along v = 1e-3 (cos(omega t) + 1.5) m/s: the last cycle per frequency."""

    omegas: tuple[float, ...]
    velocity: list[np.ndarray]
    friction: list[np.ndarray]

    def loop_widths(self) -> np.ndarray:
        """Largest gap [N] between the accelerating and decelerating branches at equal v."""
        widths = []
        for v, f in zip(self.velocity, self.friction, strict=True):
            turn = int(np.argmin(v))  # v falls first (cos from its maximum), then rises
            down_v, down_f = v[:turn + 1][::-1], f[:turn + 1][::-1]  # increasing v
            up_v, up_f = v[turn:], f[turn:]
            grid = np.linspace(max(down_v[0], up_v[0]), min(down_v[-1], up_v[-1]), 200)
            widths.append(float(np.max(np.abs(np.interp(grid, down_v, down_f)
                                              - np.interp(grid, up_v, up_f)))))
        return np.array(widths)


def frictional_lag(params: OscillatorParams = TABLE_I,
                   omegas: tuple[float, ...] = (1.0, 10.0, 25.0), cycles: int = 4,
                   points: int = 400) -> FrictionalLag:
    """LuGre Fig. 4: friction against a prescribed velocity 1e-3 (cos(omega t) + 1.5) m/s."""
    velocities, frictions = [], []
    for omega in omegas:
        period = 2 * math.pi / omega
        t = np.linspace(0.0, cycles * period, cycles * points + 1)

        def v_rel(tau: float, omega: float = omega) -> float:
            return 1e-3 * (math.cos(omega * tau) + 1.5)

        force, _ = friction_for_velocity(params, t, v_rel)
        last = slice((cycles - 1) * points, None)
        velocities.append(np.array([v_rel(tau) for tau in t[last]]))
        frictions.append(force[last])
    return FrictionalLag(omegas=tuple(omegas), velocity=velocities, friction=frictions)


def breakaway_force(rate: float, params: OscillatorParams = TABLE_I,
                    slide_velocity: Optional[float] = None) -> float:
    """LuGre Fig. 6: the applied force [N] at which a mass under F = rate t starts to slide.

    Sliding starts when the velocity first exceeds `slide_velocity` (default v_s). The ramp is
    the command in steps of at most 1e-4 s and 1e-4 N (a staircase within 1e-4 N of the ramp).
    """
    threshold = params.stribeck_velocity if slide_velocity is None else slide_velocity
    dt = min(1e-4, 1e-4 / rate)
    engine = _engine(params.replace(base_velocity=0.0))
    limit = 4.0 * params.mu_static * params.normal_force / rate
    k = 0
    while k * dt < limit:
        k += 1
        advance = engine.advance_to(k * dt, external_force=rate * (k - 0.5) * dt,
                                    sample_dt=None)
        if advance.status == Status.FAILED:
            raise FloatingPointError(advance.message)
        fast = np.flatnonzero(np.abs(advance.samples.v) > threshold)
        if fast.size:
            return rate * (k - 0.5) * dt
    raise RuntimeError(f'no break-away within {limit:g} s at {rate:g} N/s')


def passivity_margin(params: OscillatorParams = TABLE_I) -> float:
    """Where non-dissipative LuGre friction shows: the least energy the contact has taken [J].

    Bristles are loaded near F_S at v_rel = 1e-5 m/s, then v_rel jumps to 1 m/s; the work done
    on the contact minus the change of its stored energy sigma_0 z^2 / 2 is never negative for
    dissipative friction (docs/model.md section 9). With Table I as published (sigma_1 above the
    bound sigma_2 F_C / (F_S - F_C)) it goes negative: the contact gives back energy it never
    stored; at the bound it stays >= 0.
    """
    _, loaded = friction_for_velocity(params, np.linspace(0.0, 2.0, 3), lambda tau: 1e-5)
    t = np.concatenate(([0.0], np.geomspace(1e-10, 1e-3, 4000)))
    force, z = friction_for_velocity(params, t, lambda tau: 1.0, z0=loaded[-1])
    work = np.concatenate(([0.0], np.cumsum(0.5 * (force[1:] + force[:-1]) * np.diff(t))))
    storage = 0.5 * params.bristle_stiffness * z ** 2
    return float(np.min(work - (storage - storage[0])))


def stick_slip(params: Optional[OscillatorParams] = None, duration: float = 40.0,
               sample_dt: float = 1e-3) -> Trajectory:
    """LuGre Fig. 7: a mass pulled through a spring k = 2 N/m at 0.1 m/s.

    In the plant's frame: the belt at v0 = 0.1 m/s under the mass on a fixed spring; x is the
    spring's extension and the paper's position is v0 t - x. The paper's mass starts at rest
    with the spring relaxed: x = 0, x' = v0 (no relative velocity), z = 0.
    """
    p = params or TABLE_I.replace(stiffness=2.0, base_velocity=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', DissipativityWarning)
        return simulate(p, duration, xdot0=p.base_velocity, sample_dt=sample_dt)


@dataclass
class Hunting:
    """PID position control of a mass with LuGre friction: time [s], x [m], v [m/s], force."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    friction: np.ndarray
    stick: np.ndarray
    setpoint: float


def pid_hunting(params: OscillatorParams = TABLE_I, kv: float = 6.0, kp: float = 3.0,
                ki: float = 4.0, setpoint: float = 1.0, duration: float = 40.0,
                period: float = 1e-3) -> Hunting:
    """LuGre Fig. 9: u = -Kv v + Kp e + Ki int e, e = setpoint - x, at a `period` [s] sampling.

    The controller is a zero-order hold at 1 kHz (the paper's is continuous).
    """
    engine = _engine(params.replace(base_velocity=0.0))
    steps = int(round(duration / period))
    out = np.empty((steps + 1, 4))
    stick = np.empty(steps + 1, dtype=bool)
    integral = 0.0
    out[0] = engine.t, engine.x, engine.v, engine.friction
    stick[0] = engine.stick
    for k in range(1, steps + 1):
        error = setpoint - engine.x
        command = -kv * engine.v + kp * error + ki * integral
        integral += error * period
        advance = engine.advance_to(k * period, external_force=command, samples=False)
        if advance.status == Status.FAILED:
            raise FloatingPointError(advance.message)
        out[k] = engine.t, engine.x, engine.v, engine.friction
        stick[k] = engine.stick
    return Hunting(t=out[:, 0], x=out[:, 1], v=out[:, 2], friction=out[:, 3], stick=stick,
                   setpoint=setpoint)
