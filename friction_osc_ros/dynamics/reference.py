"""A straightforward `scipy.integrate.solve_ivp` implementation of both models.

Independent of the engines (its own vector fields, terminal events restarted at each mode change);
it is the baseline of benchmarks/bench_dynamics.py and a cross-check in the tests. Slow by design:
solve_ivp's per-step overhead dominates for a 2-state system.
"""
from dataclasses import dataclass
import math
from typing import Callable, Optional

import numpy as np
from scipy.integrate import solve_ivp

from .constants import Mode
from .friction import make_law
from .laws import stribeck_curve
from .params import OscillatorParams

SLIP_POS, SLIP_NEG, STICK = Mode.SLIP_POS, Mode.SLIP_NEG, Mode.STICK
TRANS_POS, TRANS_NEG = Mode.TRANSITION_POS, Mode.TRANSITION_NEG


@dataclass
class ReferenceResult:
    """Stick/slip event times [s] and kinds, and the final state (x [m], x' [m/s])."""

    times: list[float]
    kinds: list[str]
    x: float
    v: float


def _terminal(fun: Callable, direction: int) -> Callable:
    """A terminal solve_ivp event of `fun` crossing zero in `direction`."""
    def event(t: float, s: np.ndarray) -> float:
        return fun(t, s)
    event.terminal, event.direction = True, direction  # type: ignore[attr-defined]
    return event


def _mode_events(mode: Mode, applied: Callable, V: float, b: float, vbar: float, band: bool
                 ) -> tuple[list[Callable], list[Optional[Mode]]]:
    """The boundaries of `mode` as solve_ivp events, and the mode each leads to (None: by F_a).

    Slip ends where v_rel reaches -+vbar; stick and trans+/- where F_a reaches +-mu_s u0
    (or, with the band, where v_rel leaves it).
    """
    if mode in (SLIP_POS, SLIP_NEG):
        sign = 1.0 if mode == SLIP_POS else -1.0
        return [_terminal(lambda t, s, c=sign: c * (V - s[1]) - vbar, -1)], [None]
    toward = {STICK: (1, -1), TRANS_POS: (-1, 0), TRANS_NEG: (0, 1)}[mode]
    events = [_terminal(lambda t, s: applied(t, s) - b, toward[0]),
              _terminal(lambda t, s: applied(t, s) + b, toward[1])]
    transitions: dict[Mode, list[Optional[Mode]]] = {
        STICK: [TRANS_POS, TRANS_NEG], TRANS_POS: [STICK, TRANS_POS],
        TRANS_NEG: [TRANS_NEG, STICK]}
    targets = transitions[mode]
    if mode != STICK:  # F_a crossing the other limit is not a boundary of trans+/-
        keep = 0 if mode == TRANS_POS else 1
        events, targets = [events[keep]], [targets[keep]]
    if band:
        events += [_terminal(lambda t, s: V - s[1] - vbar, 1),
                   _terminal(lambda t, s: V - s[1] + vbar, -1)]
        targets += [SLIP_POS, SLIP_NEG]
    return events, targets


def simulate_solve_ivp(p: OscillatorParams, duration: float, x0: float = 0.0,
                       xdot0: float = 0.0, band: bool = True, method: str = 'RK45',
                       rtol: float = 1e-10, atol: float = 1e-12) -> ReferenceResult:
    """Integrate the switch model (`band=True`) or the band-free model with solve_ivp.

    Non-dimensional time as in the paper; events are signed (v_rel -+ vbar, F_a -+ mu_s u0).
    """
    omega, law = p.omega, make_law(p)
    V, b, u_s, eta = p.base_velocity / omega, p.static_deflection, p.u_s, p.eta
    vbar = p.stick_band / omega if band else 0.0
    t, state, t_end = 0.0, np.array([x0, xdot0 / omega]), duration * omega
    times: list[float] = []
    kinds: list[str] = []

    def applied(t, s):
        return -s[0] + u_s * math.cos(eta * t)

    def mode_of(t, s):
        w = V - s[1]
        if w > vbar and (band or w > 0):
            return SLIP_POS
        if w < -vbar and (band or w < 0):
            return SLIP_NEG
        f = applied(t, s)
        return STICK if abs(f) <= b else (TRANS_POS if f > 0 else TRANS_NEG)

    def field(mode):
        if mode in (SLIP_POS, SLIP_NEG):
            sign = 1.0 if mode == SLIP_POS else -1.0
            return lambda t, s: [s[1], applied(t, s)
                                 + sign * law.slip_magnitude(abs(V - s[1]) * omega)]
        if mode == STICK:
            return (lambda t, s: [V, V - s[1]]) if band else (lambda t, s: [V, 0.0])  # eq. 19
        limit = b if mode == TRANS_POS else -b
        return lambda t, s: [s[1], applied(t, s) - limit]

    mode = mode_of(t, state)
    if not band and mode in (TRANS_POS, TRANS_NEG):
        mode = SLIP_NEG if mode == TRANS_POS else SLIP_POS
    while t < t_end:
        events, targets = _mode_events(mode, applied, V, b, vbar, band)
        sol = solve_ivp(field(mode), (t, t_end), state, method=method, rtol=rtol, atol=atol,
                        events=events, max_step=0.5 / max(1.0, eta))
        fired = [i for i, te in enumerate(sol.t_events) if len(te)]
        if not fired:
            t, state = t_end, sol.y[:, -1]
            break
        i = min(fired, key=lambda i: sol.t_events[i][0])
        t, state = sol.t_events[i][0], sol.y_events[i][0].copy()
        was_stick = mode == STICK
        if mode in (SLIP_POS, SLIP_NEG):
            f = applied(t, state)
            mode = STICK if abs(f) <= b else ((TRANS_POS if f > 0 else TRANS_NEG) if band
                                                else (SLIP_NEG if f > 0 else SLIP_POS))
            if not band and mode == STICK:
                state[1] = V
        else:
            mode = targets[i]
            if not band and mode in (TRANS_POS, TRANS_NEG):
                mode = SLIP_NEG if mode == TRANS_POS else SLIP_POS
        if was_stick != (mode == STICK):
            times.append(t / omega)
            kinds.append('stick' if mode == STICK else 'slip')
    return ReferenceResult(times, kinds, float(state[0]), float(state[1] * omega))


def lugre_solve_ivp(p: OscillatorParams, t_eval: np.ndarray, x0: float = 0.0,
                    xdot0: float = 0.0, z0: float = 0.0, method: str = 'Radau',
                    rtol: float = 1e-10, atol: float = 1e-13) -> np.ndarray:
    """Integrate the oscillator with LuGre friction in SI time with solve_ivp.

    Its own statement of the model (LuGre eq. 1-4 with the paper's eq. 3), independent of
    `lugre.LuGreEngine`. Returns the states (x [m], x' [m/s], z [m]) at `t_eval`, shape (3, n).
    """
    f_c, f_s = p.mu_kinetic * p.normal_force, p.mu_static * p.normal_force
    s0, s1, s2, v0 = p.bristle_stiffness, p.bristle_damping, p.viscous_damping, p.base_velocity

    def field(t: float, state: np.ndarray) -> list[float]:
        x, v, z = state
        v_rel = v0 - v
        g = stribeck_curve(abs(v_rel), f_c, f_s - f_c, p.stribeck_velocity, p.stribeck_exponent)
        dz = v_rel - s0 * abs(v_rel) * z / g
        force = s0 * z + s1 * dz + s2 * v_rel
        drive = p.drive_amplitude * math.cos(p.drive_frequency * t)
        return [v, (-p.stiffness * x + drive + force) / p.mass, dz]

    solution = solve_ivp(field, (0.0, float(t_eval[-1])), [x0, xdot0, z0], method=method,
                         t_eval=t_eval, rtol=rtol, atol=atol)
    if not solution.success:
        raise FloatingPointError(solution.message)
    return solution.y
