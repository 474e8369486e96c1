"""Event-driven engine without a stick band (the reference the switch model converges to).

Stick (v_rel = 0) is solved exactly: the mass rides the belt. Slip is solved in closed form for
Coulomb's law (eq. 3 with eq. 4, harmonic drive and resonance eta = 1 included) and integrated
with adaptive Dormand-Prince 5(4) for the exponential law (eq. 8) and the Stribeck law.
Transition times are roots of the guards (v_rel = 0, |F_a| = mu_s u0, eqs. 5-6), bracketed on
pieces short against the fastest oscillation, grazing contacts included.
"""
import math
from typing import Any, Optional

import numpy as np

from .constants import Mode, RATE_TOLERANCE_FACTOR, SCALE_FLOOR, Status
from .engine import cos, Dense, Guard, HybridEngine, sin
from .params import OscillatorParams
from .rk import RkMotion

#: Piece length (non-dimensional time) is this over max(1, eta): at most one extremum of a
#: guard per piece, so sign changes and grazing minima are bracketed.
SCAN_FRACTION = 0.5
#: Without a drive, slip is a sinusoid of period 2 pi whose guard extrema are pi apart: pieces
#: of this length (< pi) still hold at most one.
UNFORCED_SCAN = 1.5
#: Below this |1 - eta^2| the drive is treated as exactly resonant (t sin t particular solution).
RESONANCE_EPS = 1e-9
TWO_PI = 2.0 * math.pi


class EventEngine(HybridEngine):
    """Event-driven engine: exact for Coulomb's law, `rtol`-accurate for the other laws.

    Parameters
    ----------
    params, x0, xdot0, t0
        As `HybridEngine`.
    rtol : float
        Relative tolerance of the slip integration (exponential and Stribeck laws).
    """

    def __init__(self, params: OscillatorParams, x0: float = 0.0, xdot0: float = 0.0,
                 t0: float = 0.0, rtol: float = 1e-12) -> None:
        rk_step = SCAN_FRACTION / max(1.0, params.eta)
        self._h_scan = UNFORCED_SCAN if params.drive_amplitude == 0.0 else rk_step
        self._rk = RkMotion(rtol=rtol, atol=rtol * max(params.u0, SCALE_FLOOR), max_step=rk_step)
        self._segment: Optional[Dense] = None
        super().__init__(params, x0, xdot0, t0)
        self._guard_table = {
            Mode.SLIP_POS: (Guard('v_rel=0', lambda t, x, y, dx, dy: self._inputs.V - y,
                                  lambda t, x, y, dx, dy: -dy, self._at_zero_velocity),),
            Mode.SLIP_NEG: (Guard('v_rel=0', lambda t, x, y, dx, dy: y - self._inputs.V,
                                  lambda t, x, y, dx, dy: dy, self._at_zero_velocity),),
            Mode.STICK: (
                Guard('F_a=+mu_s u0', lambda t, x, y, dx, dy: self._b - self._applied(t, x),
                      lambda t, x, y, dx, dy: -self._applied_rate(t, dx),
                      lambda t, x, y: Mode.SLIP_NEG),
                Guard('F_a=-mu_s u0', lambda t, x, y, dx, dy: self._b + self._applied(t, x),
                      lambda t, x, y, dx, dy: self._applied_rate(t, dx),
                      lambda t, x, y: Mode.SLIP_POS)),
        }

    def _classify_state(self, t: float, x: float, y: float) -> Mode:
        w = self._inputs.V - y
        if abs(w) <= self._graze:
            return self._at_zero_velocity(t, x, y)
        return Mode.SLIP_POS if w > 0 else Mode.SLIP_NEG

    def _at_zero_velocity(self, t: float, x: float, y: float) -> Mode:
        """v_rel = 0: stick if the applied force is within the static limit (eq. 5-6)."""
        force = self._applied(t, x)
        if abs(force) <= self._b:
            return Mode.STICK
        return Mode.SLIP_NEG if force > 0 else Mode.SLIP_POS

    def _guards(self, mode: Mode) -> tuple[Guard, ...]:
        return self._guard_table[mode]

    def _enter(self, mode: Mode) -> None:
        self._segment = None
        self._rk.forget()
        if mode is Mode.STICK:
            self._y = self._inputs.V  # exactly on the belt

    def _friction_over_k(self, mode: Mode, t: Any, x: Any, y: Any) -> Any:
        if mode is Mode.STICK:
            return -self._applied(t, x)  # eq. 5: static friction balances the applied force
        return self._slip_friction(1 if mode is Mode.SLIP_POS else -1, y)

    def _collect(self, out: Any, dense: Dense, t_stop: float) -> None:
        """Grid samples of a closed-form piece are evaluated later, all pieces at once.

        Per piece, a handful of numpy calls cost more than its few hundred samples; the
        batch (`_sample_arcs`) evaluates the same expressions over every pending piece.
        """
        if not out.keep:
            return
        arc = getattr(dense, 'arc', None)
        if out.dt is None or arc is None:
            self._sample_arcs(out)  # in order: the pending pieces come first
            super()._collect(out, dense, t_stop)
            return
        last = math.floor(t_stop / out.dt + 1e-9)  # as HybridEngine._collect
        if last >= out.next_index:
            out.arcs.append((out.next_index, last, t_stop, arc))
            out.next_index = last + 1

    def _end_advance(self, out: Any, events: list, status: Status, message: str) -> Any:
        self._sample_arcs(out)
        return super()._end_advance(out, events, status, message)

    def _sample_arcs(self, out: Any) -> None:
        """One chunk of grid samples for the pending closed-form pieces (stick, Coulomb slip).

        `_coulomb_arc` and `_stick_motion`'s expression, over arrays of pieces.
        """
        arcs, out.arcs = out.arcs, []
        if not arcs:
            return
        counts = [last - first + 1 for first, last, _, _ in arcs]
        piece = np.repeat(np.arange(len(arcs)), counts)
        ts = np.arange(arcs[0][0], arcs[-1][1] + 1) * out.dt
        t = np.minimum(ts, np.array([stop for _, _, stop, _ in arcs])[piece])
        columns = np.array([arc for _, _, _, arc in arcs]).T.copy()  # rows contiguous
        t0, c, A, B, sign = columns[:, piece]
        tau = t - t0
        stick = sign == 0.0
        all_stick = bool(stick.all())
        if all_stick:
            x, y = c + A * tau, A  # stick: x0 + V (t - t0), y = V (c = x0, A = V)
        else:  # whole-array expressions and a select: cheaper than boolean gathers here
            x, y = _coulomb_arc(t, t0, c, A, B, self._u_s, self._eta)
            x = np.where(stick, c + A * tau, x)
            y = np.where(stick, A, y)
        # _applied, without the drive's cos over every sample when there is no drive
        applied = -x + self._inputs.f_c if self._u_s == 0.0 else self._applied(ts, x)
        lam = -applied if all_stick else np.where(stick, -applied,
                                                  sign * self._slip_friction(1, y))
        out.chunks.append((ts, x, y, lam, stick))

    def _commit(self, t: float, x: float, y: float) -> None:
        super()._commit(t, x, y)
        if self._mode is not Mode.STICK and not self.params.law_traits.closed_form:
            self._rk.committed(t, x, y)

    def _next_piece(self, target: float) -> tuple[Dense, float]:
        if self._mode is Mode.STICK:
            if self._segment is None:
                self._segment = _stick_motion(self._t, self._x, self._inputs.V)
            span = math.inf if self._u_s == 0.0 else self._h_scan
            return self._segment, min(target, self._t + span)
        sign = 1 if self._mode is Mode.SLIP_POS else -1
        if not self.params.law_traits.closed_form:  # no closed form: Dormand-Prince
            return self._rk.piece(self._slip_field(sign), self._t, self._x, self._y, target)
        if self._segment is None:
            self._segment = self._coulomb_slip(sign)
        return self._segment, min(target, self._t + self._h_scan)

    def _piece_with_event(self, target: float
                          ) -> tuple[Dense, float, Optional[tuple[float, Guard]]]:
        """Without a drive, stick (either law) and Coulomb slip have closed-form event times.

        Near-tangent and on-boundary starts that are not clearly inward fall back to the
        bracketing search, which holds the grazing rules.
        """
        if self._u_s == 0.0:
            if self._mode is Mode.STICK:
                return self._stick_piece(target)
            if self.params.law_traits.closed_form:
                exact = self._unforced_slip_piece(target)
                if exact is not None:
                    return exact
        return super()._piece_with_event(target)

    def _stick_piece(self, target: float) -> tuple[Dense, float, Optional[tuple[float, Guard]]]:
        """Undriven stick: F_a = f_c - x0 - V (t - t0) reaches the static limit at a known t."""
        if self._segment is None:
            self._segment = _stick_motion(self._t, self._x, self._inputs.V)
        V = self._inputs.V
        if V == 0.0:
            return self._segment, target, None
        force = self._inputs.f_c - self._x
        upper, lower = self._guard_table[Mode.STICK]
        # V > 0 lowers F_a towards -mu_s u0 (slip+), V < 0 raises it towards +mu_s u0.
        tau, guard = ((force + self._b) / V, lower) if V > 0 else ((force - self._b) / V, upper)
        t_hit = self._t + max(tau, 0.0)
        if t_hit > target:
            return self._segment, target, None
        return self._segment, t_hit, (t_hit, guard)

    def _unforced_slip_piece(self, target: float
                             ) -> Optional[tuple[Dense, float, Optional[tuple[float, Guard]]]]:
        """Undriven Coulomb slip: y = B cos(tau) - A sin(tau) = R cos(tau + phi) meets V.

        Returns None where the bracketing search must decide (grazing, unclear start).
        """
        sign = 1 if self._mode is Mode.SLIP_POS else -1
        if self._segment is None:
            self._segment = self._coulomb_slip(sign)
        V = self._inputs.V
        A, B = self._x - (sign * self._a + self._inputs.f_c), self._y
        radius = math.hypot(A, B)
        tol = self._graze * max(1.0, abs(self._t))
        if abs(radius - abs(V)) <= RATE_TOLERANCE_FACTOR * tol:
            return None  # the velocity's extremum grazes the belt speed
        if radius < abs(V):
            return self._segment, target, None  # slips for ever at these inputs
        gap = sign * (V - B)            # the guard v_rel sign(mode) at the start
        inward = sign * A               # its rate at the start
        phi = math.atan2(A, B)
        alpha = math.acos(V / radius)
        roots = sorted(((alpha - phi) % TWO_PI, (-alpha - phi) % TWO_PI))
        if gap > tol:
            tau = roots[0]
        elif abs(gap) <= tol and inward > RATE_TOLERANCE_FACTOR * tol:
            # The mode starts on its boundary: the other root is where it ends.
            tau = roots[1] if roots[0] < TWO_PI - roots[1] else roots[0]
        else:
            return None
        # One Newton step on the closed form polishes the rounding of acos and of the modulo.
        rate = -A * math.cos(tau) - B * math.sin(tau)
        if rate != 0.0:
            tau -= (B * math.cos(tau) - A * math.sin(tau) - V) / rate
        t_hit = self._t + tau
        if not tau > 0.0:
            return None
        if t_hit > target:
            return self._segment, target, None
        return self._segment, t_hit, (t_hit, self._guard_table[self._mode][0])

    def _coulomb_slip(self, sign: int) -> Dense:
        """Closed-form slip of eq. (3)-(4) from the current state (resonance included).

        The returned motion carries its coefficients (`arc`: t0, c, A, B, sign) for the batch
        evaluation of samples (`_sample_arcs`).
        """
        t0, x0, y0 = self._t, self._x, self._y
        c = sign * self._a + self._inputs.f_c
        u_s, eta = self._u_s, self._eta
        p0, dp0 = _coulomb_arc(t0, t0, 0.0, 0.0, 0.0, u_s, eta)  # the drive's part at t0
        A, B = x0 - c - p0, y0 - dp0

        def motion(t: float) -> tuple[float, float, float, float]:
            x, y = _coulomb_arc(t, t0, c, A, B, u_s, eta)
            return x, y, y, (-x + c if u_s == 0.0 else -x + c + u_s * cos(eta * t))

        motion.arc = (t0, c, A, B, float(sign))  # type: ignore[attr-defined]
        return motion


def _coulomb_arc(t: Any, t0: float, c: Any, A: Any, B: Any, u_s: float, eta: float
                 ) -> tuple[Any, Any]:
    """(x, y) of Coulomb slip (eqs. 3-4) at t, from the constants c, A, B fixed at t0.

    x = c + A cos(t - t0) + B sin(t - t0) + the drive's particular solution (resonant at
    eta = 1: (u_s / 2) (t - t0) sin t). Floats or arrays (one piece's motion, or the batch of
    `EventEngine._sample_arcs`).
    """
    tau = t - t0
    ct, st = cos(tau), sin(tau)
    x = c + A * ct + B * st
    y = -A * st + B * ct
    if u_s != 0.0:
        if abs(1.0 - eta * eta) < RESONANCE_EPS:
            half = 0.5 * u_s
            sn, cn = sin(t), cos(t)
            x = x + half * tau * sn
            y = y + half * (sn + tau * cn)
        else:
            gain = u_s / (1.0 - eta * eta)
            x = x + gain * cos(eta * t)
            y = y + -gain * eta * sin(eta * t)
    return x, y


def _stick_motion(t0: float, x0: float, V: float) -> Dense:
    """Exact stick: the mass moves with the belt, x = x0 + V (t - t0), y = V."""

    def motion(t: float) -> tuple[float, float, float, float]:
        return x0 + V * (t - t0), V, V, 0.0

    motion.arc = (t0, x0, V, 0.0, 0.0)  # type: ignore[attr-defined]  # sign 0: stick
    return motion
