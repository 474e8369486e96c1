"""Switch model (Leine et al. 1998, as the paper's section 2.3 uses it; docs/model.md section 2).

|v_rel| <= vbar counts as stick. Modes and vector fields (non-dimensional time, w = v_rel/omega):
slip+/- : x' = y, y' = -x + lambda(v_rel)/k + u_s cos(eta t) + f_c
stick   : x' = v0/omega, y' = w                (eq. 19: the mass rides the belt, and y relaxes
                                                onto it, holding the state on the band)
transition+/-: x' = y, y' = F_a -+ mu_s u0      (static friction opposing F_a)
Mode boundaries are located as signed events w = +vbar, w = -vbar, F_a = +-mu_s u0, on the dense
output of an adaptive Dormand-Prince 5(4) integration whose tolerance is far below vbar.
"""
import math
from typing import Any, Optional

from .constants import BAND_TOLERANCE_FRACTION, MAX_STEP_FRACTION, Mode, SWITCH_RTOL
from .engine import band_guards, Dense, Guard, HybridEngine, slip_side, state_scale
from .params import OscillatorParams
from .rk import RkMotion, VectorField


class SwitchEngine(HybridEngine):
    """Switch-model engine (the paper's method and the node's default).

    Parameters
    ----------
    params, x0, xdot0, t0
        As `HybridEngine`.
    rtol : float
        Relative tolerance of the integration; the absolute tolerance is the smaller of
        ``rtol * scale`` and ``1e-3 * vbar / omega``.
    """

    def __init__(self, params: OscillatorParams, x0: float = 0.0, xdot0: float = 0.0,
                 t0: float = 0.0, rtol: float = SWITCH_RTOL) -> None:
        band = params.stick_band / params.omega
        atol = min(rtol * state_scale(params), BAND_TOLERANCE_FRACTION * band)
        self._band = band
        self._rk = RkMotion(rtol=rtol, atol=atol,
                            max_step=MAX_STEP_FRACTION / max(1.0, params.eta))
        self._field: Optional[VectorField] = None
        super().__init__(params, x0, xdot0, t0)
        exit_up, exit_down, enter_pos, enter_neg = band_guards(self, band, self._in_band)
        self._guard_table = {
            Mode.SLIP_POS: (enter_pos,),
            Mode.SLIP_NEG: (enter_neg,),
            Mode.STICK: (
                exit_up, exit_down,
                Guard('F_a=+mu_s u0', lambda t, x, y, dx, dy: self._b - self._applied(t, x),
                      lambda t, x, y, dx, dy: -self._applied_rate(t, dx),
                      lambda t, x, y: Mode.TRANSITION_POS),
                Guard('F_a=-mu_s u0', lambda t, x, y, dx, dy: self._b + self._applied(t, x),
                      lambda t, x, y, dx, dy: self._applied_rate(t, dx),
                      lambda t, x, y: Mode.TRANSITION_NEG)),
            Mode.TRANSITION_POS: (
                exit_up, exit_down,
                Guard('F_a=+mu_s u0', lambda t, x, y, dx, dy: self._applied(t, x) - self._b,
                      lambda t, x, y, dx, dy: self._applied_rate(t, dx),
                      lambda t, x, y: Mode.STICK)),
            Mode.TRANSITION_NEG: (
                exit_up, exit_down,
                Guard('F_a=-mu_s u0', lambda t, x, y, dx, dy: -self._applied(t, x) - self._b,
                      lambda t, x, y, dx, dy: -self._applied_rate(t, dx),
                      lambda t, x, y: Mode.STICK)),
        }

    def _classify_state(self, t: float, x: float, y: float) -> Mode:
        side = slip_side(self._inputs.V - y, self._band)
        return self._in_band(t, x, y) if side is None else side

    def _in_band(self, t: float, x: float, y: float) -> Mode:
        force = self._applied(t, x)
        if abs(force) <= self._b:
            return Mode.STICK
        return Mode.TRANSITION_POS if force > 0 else Mode.TRANSITION_NEG

    def _guards(self, mode: Mode) -> tuple[Guard, ...]:
        return self._guard_table[mode]

    def _enter(self, mode: Mode) -> None:
        self._rk.forget()
        self._field = None

    def _commit(self, t: float, x: float, y: float) -> None:
        super()._commit(t, x, y)
        self._rk.committed(t, x, y)

    def _friction_over_k(self, mode: Mode, t: Any, x: Any, y: Any) -> Any:
        if mode is Mode.SLIP_POS:
            return self._slip_friction(1, y)
        if mode is Mode.SLIP_NEG:
            return self._slip_friction(-1, y)
        if mode is Mode.STICK:
            return (self._inputs.V - y) - self._applied(t, x)  # y' - F_a of the stick field
        return -self._b if mode is Mode.TRANSITION_POS else self._b

    def _next_piece(self, target: float) -> tuple[Dense, float]:
        if self._field is None:
            self._field = self._vector_field(self._mode)
        return self._rk.piece(self._field, self._t, self._x, self._y, target)

    def _vector_field(self, mode: Mode) -> VectorField:
        V, f_c, u_s, eta, b = self._inputs.V, self._inputs.f_c, self._u_s, self._eta, self._b
        if mode in (Mode.SLIP_POS, Mode.SLIP_NEG):
            return self._slip_field(1 if mode is Mode.SLIP_POS else -1)
        if mode is Mode.STICK:

            def stick(t: float, x: float, y: float) -> tuple[float, float]:
                return V, V - y  # eq. 19: x1' = v0/omega, not x2

            return stick
        limit = b if mode is Mode.TRANSITION_POS else -b

        def transition(t: float, x: float, y: float) -> tuple[float, float]:
            return y, -x + u_s * math.cos(eta * t) + f_c - limit

        return transition
