"""Steppable hybrid engine: modes, guards, event location, sampling (shared by both engines).

Time inside an engine is the paper's non-dimensional t = omega tau; states are x [m] and
y = dx/dt [m] (physical velocity x' = omega y). Everything that crosses the public API is SI.
"""
from abc import ABC, abstractmethod
from dataclasses import dataclass
import math
from typing import Any, Callable, Optional

import numpy as np

from .constants import (
    ARGMAX_SAMPLES,
    GRAZE_RELATIVE,
    MAX_INSTANT_SWITCHES,
    Mode,
    RATE_TOLERANCE_FACTOR,
    ROOT_RTOL,
    ROOT_XTOL,
    SCALE_FLOOR,
    Status,
)
from .friction import FrictionLaw, make_law
from .params import OscillatorParams
from .records import Advance, BUDGET, Collector, Event, FAILED, FINISHED


def state_scale(p: OscillatorParams) -> float:
    """The state's scale for tolerances (non-dimensional).

    The largest of the static deflection u0, the belt's v0/omega and the drive's u_s, at least
    `SCALE_FLOOR`.
    """
    return max(p.u0, abs(p.base_velocity) / p.omega, abs(p.u_s), SCALE_FLOOR)


#: Motion of one piece: t (float or array) -> (x, y, dx/dt, dy/dt).
Dense = Callable[[Any], tuple[Any, Any, Any, Any]]


@dataclass(frozen=True)
class Guard:
    """A mode-boundary crossing, declared as an object (scipy's event semantics).

    `value(t, x, y, dx, dy)` is positive inside the current mode; the event is its first zero
    (a crossing, or a grazing touch). `rate` is d(value)/dt. `target` gives the next mode.
    """

    name: str
    value: Callable[[float, float, float, float, float], float]
    rate: Callable[[float, float, float, float, float], float]
    target: Callable[[float, float, float], Mode]


def slip_side(w: float, band: float) -> Optional[Mode]:
    """The slip mode of w = v_rel/omega outside the band abs(w) <= band, or None inside."""
    if w > band:
        return Mode.SLIP_POS
    if w < -band:
        return Mode.SLIP_NEG
    return None


def band_guards(engine: 'HybridEngine', band: float,
                enter: Callable[[float, float, float], Mode]) -> tuple[Guard, ...]:
    """The guards of the band abs(v_rel) <= vbar, w = V - y (non-dimensional).

    (leave upwards -> slip+, leave downwards -> slip-, enter from slip+, enter from slip-);
    `enter` gives the mode inside the band. V is the engine's input when a guard is evaluated.
    """

    def w(y: float) -> float:
        return engine._inputs.V - y

    return (Guard('v_rel=+vbar', lambda t, x, y, dx, dy: band - w(y),
                  lambda t, x, y, dx, dy: dy, lambda t, x, y: Mode.SLIP_POS),
            Guard('v_rel=-vbar', lambda t, x, y, dx, dy: w(y) + band,
                  lambda t, x, y, dx, dy: -dy, lambda t, x, y: Mode.SLIP_NEG),
            Guard('v_rel=+vbar', lambda t, x, y, dx, dy: w(y) - band,
                  lambda t, x, y, dx, dy: -dy, enter),
            Guard('v_rel=-vbar', lambda t, x, y, dx, dy: -w(y) - band,
                  lambda t, x, y, dx, dy: dy, enter))


@dataclass
class _Inputs:
    V: float    # base velocity / omega [m]
    f_c: float  # external force / k [m]


def _column(value: Any, n: int) -> np.ndarray:
    """`value` as n samples: an array as it is, a constant (a piece's y in stick) repeated."""
    return value if isinstance(value, np.ndarray) else np.full(n, value)


def cos(value):
    """cos for a float (math, fast) or an array (numpy)."""
    return math.cos(value) if type(value) is float else np.cos(value)


def sin(value):
    """sin for a float (math, fast) or an array (numpy)."""
    return math.sin(value) if type(value) is float else np.sin(value)


class HybridEngine(ABC):
    """Holds the state and advances it to any target time under piecewise-constant inputs.

    Parameters
    ----------
    params : OscillatorParams
        The model. Its `base_velocity` is the initial belt speed.
    x0 : float
        Initial position [m].
    xdot0 : float
        Initial velocity x' [m/s].
    t0 : float
        Initial time [s].
    """

    def __init__(self, params: OscillatorParams, x0: float = 0.0, xdot0: float = 0.0,
                 t0: float = 0.0) -> None:
        for name, value in (('x0', x0), ('xdot0', xdot0), ('t0', t0)):
            if not math.isfinite(value):
                raise ValueError(f'`{name}` must be finite, got {value!r}.')
        self.params = params
        self.law: FrictionLaw = make_law(params)
        p = params
        self._omega = p.omega
        self._k = p.stiffness
        self._a = p.kinetic_deflection
        self._b = p.static_deflection
        self._u_s = p.u_s
        self._eta = p.eta
        self._scale = state_scale(p)
        self._graze = GRAZE_RELATIVE * self._scale
        self._inputs = _Inputs(V=p.base_velocity / p.omega, f_c=0.0)
        self._t = t0 * self._omega
        self._x = float(x0)
        self._y = xdot0 / self._omega
        self._mode = self._classify()
        self._enter(self._mode)
        self.status, self.message = Status.RUNNING, ''

    # ----------------------------------------------------------------- public state
    @property
    def t(self) -> float:
        """Current time [s]."""
        return self._t / self._omega

    @property
    def x(self) -> float:
        """Current position [m]."""
        return self._x

    @property
    def v(self) -> float:
        """Current velocity x' [m/s]."""
        return self._y * self._omega

    @property
    def mode(self) -> Mode:
        """Current regular path of motion."""
        return self._mode

    @property
    def stick(self) -> bool:
        """True while the mass sticks to the belt."""
        return self._mode is Mode.STICK

    @property
    def friction(self) -> float:
        """Current friction force [N], positive along the belt's motion."""
        return self._k * self._friction_over_k(self._mode, self._t, self._x, self._y)

    @property
    def bristle(self) -> Optional[float]:
        """Mean bristle deflection z [m] of the LuGre law; None for the other laws."""
        return None

    @property
    def base_velocity(self) -> float:
        """Current belt speed v0 [m/s]."""
        return self._inputs.V * self._omega

    @property
    def external_force(self) -> float:
        """Current external force command F_c [N]."""
        return self._inputs.f_c * self._k

    def applied_force(self) -> float:
        """Spring, drive and command force on the mass [N] (F_a k of docs/model.md)."""
        return self._k * self._applied(self._t, self._x)

    def advance_to(self, t: float, base_velocity: Optional[float] = None,
                   external_force: Optional[float] = None,
                   sample_dt: Optional[float] = None,
                   max_pieces: Optional[int] = None, *, samples: bool = True) -> Advance:
        """Advance to time `t` [s] with inputs held constant from now on.

        Parameters
        ----------
        t : float
            Target time [s], not before the current time.
        base_velocity : float, optional
            Belt speed v0 [m/s] from now on; None keeps the current one.
        external_force : float, optional
            Force command F_c [N] added to the harmonic drive; None keeps the current one.
        sample_dt : float, optional
            Sample on the grid k * sample_dt [s]; None returns the solver's own points.
        max_pieces : int, optional
            Work budget: at most this many smooth pieces (integration steps or scan pieces);
            the advance then stops early with status 'budget' (a real-time caller bounds its
            work per step with it). None: no limit.
        samples : bool
            False: collect no samples (`Advance.samples` is empty), for a caller that reads
            only the state and the events (a plant stepping every millisecond); not with
            `sample_dt`.

        Returns
        -------
        Advance
            Samples in (current time, t], the stick/slip events, and the status: a failure of
            the method (step-size underflow, chattering) is returned as data, as scipy's
            `OdeSolver` does, and leaves `status` 'failed'.

        Raises
        ------
        ValueError
            For non-finite or backward arguments (the state is left unchanged).
        RuntimeError
            If the engine failed before (build a new one).
        """
        target, events, out = self._begin_advance(t, base_velocity, external_force, sample_dt,
                                                  max_pieces, samples)
        instant = pieces = 0
        status, message = FINISHED, ''
        while self._t < target:
            if max_pieces is not None and pieces >= max_pieces:
                status = BUDGET
                message = f'work budget of {max_pieces} pieces used up at t = {self.t!r} s'
                break
            pieces += 1
            try:
                dense, t_end, hit = self._piece_with_event(target)
            except (ArithmeticError, ValueError) as error:  # underflow, brentq without a root
                status, message = FAILED, f'{error} (at t = {self.t!r} s, {self._mode.label})'
                break
            t_stop = t_end if hit is None else hit[0]
            self._collect(out, dense, t_stop)
            instant = instant + 1 if t_stop == self._t else 0
            if instant > MAX_INSTANT_SWITCHES:
                status, message = FAILED, (f'mode chattering at t = {self.t!r} s: more than '
                                           f'{MAX_INSTANT_SWITCHES} mode changes without '
                                           'advancing')
                break
            x, y, _, _ = dense(t_stop)
            self._commit(t_stop, x, y)
            if hit is not None:
                self._switch(hit[1].target(t_stop, x, y), events)
        return self._end_advance(out, events, status, message)

    def _begin_advance(self, t: float, base_velocity: Optional[float],
                       external_force: Optional[float], sample_dt: Optional[float],
                       max_pieces: Optional[int], samples: bool = True
                       ) -> tuple[float, list[Event], 'Collector']:
        """Check `advance_to`'s arguments and apply the inputs: (target, events, collector)."""
        if self.status == FAILED:
            raise RuntimeError(f'the engine failed earlier ({self.message}): build a new one')
        if max_pieces is not None and max_pieces < 1:
            raise ValueError(f'`max_pieces` must be at least 1, got {max_pieces!r}.')
        for name, value in (('t', t), ('base_velocity', base_velocity),
                            ('external_force', external_force), ('sample_dt', sample_dt)):
            if value is not None and not math.isfinite(value):
                raise ValueError(f'`{name}` must be finite, got {value!r}.')
        if sample_dt is not None and not samples:
            raise ValueError('`sample_dt` asks for samples: not with `samples=False`.')
        if sample_dt is not None and sample_dt <= 0:
            raise ValueError(f'`sample_dt` must be positive, got {sample_dt!r}.')
        target = t * self._omega
        if target < self._t - 1e-12 * max(1.0, abs(self._t)):
            raise ValueError(f'`t` ({t!r} s) lies before the current time ({self.t!r} s).')
        events: list[Event] = []
        self._set_inputs(base_velocity, external_force, events)
        dt = None if sample_dt is None else sample_dt * self._omega
        first = None if dt is None else math.floor(self._t / dt + 1e-9) + 1
        return target, events, Collector(dt, first, keep=samples)

    def _end_advance(self, out: 'Collector', events: list[Event], status: Status,
                     message: str) -> Advance:
        if status == FAILED:
            self.status, self.message = FAILED, message
        if out.dt is None and out.keep:
            self._collect_point(out, self._t)
        return Advance(out, events, self._omega, self._k, status, message)

    # ----------------------------------------------------------------- model terms
    def _applied(self, t: float, x: float) -> float:
        """Applied force over k: spring, drive and command, F_a = -x + u_s cos(eta t) + f_c."""
        return -x + self._u_s * cos(self._eta * t) + self._inputs.f_c

    def _applied_rate(self, t: float, dx: float) -> float:
        """d F_a / dt, with dx the rate of x of the current mode's field."""
        return -dx - self._u_s * self._eta * sin(self._eta * t)

    def _slip_friction(self, sign: int, y: float) -> float:
        """Slip friction over k with the sign of the mode (eq. 4 / eq. 8)."""
        speed = abs(self._inputs.V - y) * self._omega
        return sign * self.law.slip_magnitude(speed)  # numpy-broadcast when y is an array

    def _slip_field(self, sign: int) -> Callable[[float, float, float], tuple[float, float]]:
        """Vector field of slip with the sign of v_rel fixed (eq. 3 with eq. 4 or 8)."""
        V, f_c, u_s, eta, w = self._inputs.V, self._inputs.f_c, self._u_s, self._eta, self._omega
        law = self.law

        def field(t: float, x: float, y: float) -> tuple[float, float]:
            lam = sign * law.slip_magnitude(abs(V - y) * w)
            return y, -x + lam + u_s * math.cos(eta * t) + f_c

        return field

    def _classify(self) -> Mode:
        """Mode of the current state from the state alone (start, reset, input change)."""
        return self._classify_state(self._t, self._x, self._y)

    # ----------------------------------------------------------------- engine specifics
    @abstractmethod
    def _classify_state(self, t: float, x: float, y: float) -> Mode:
        """Mode that the state (t, x, y) starts in."""

    @abstractmethod
    def _next_piece(self, target: float) -> tuple[Dense, float]:
        """Smooth motion in the current mode from now to at most `target`: (dense, t_end)."""

    @abstractmethod
    def _guards(self, mode: Mode) -> tuple[Guard, ...]:
        """Boundaries of `mode`."""

    @abstractmethod
    def _friction_over_k(self, mode: Mode, t: Any, x: Any, y: Any) -> Any:
        """Friction force over k in `mode` at (t, x, y)."""

    def _commit(self, t: float, x: float, y: float) -> None:
        self._t, self._x, self._y = t, x, y

    @abstractmethod
    def _enter(self, mode: Mode) -> None:
        """`mode` begins at the current state (engines drop cached motion here)."""

    # ----------------------------------------------------------------- mechanics
    def _set_inputs(self, base_velocity: Optional[float], external_force: Optional[float],
                    events: list[Event]) -> None:
        V = self._inputs.V if base_velocity is None else base_velocity / self._omega
        f_c = self._inputs.f_c if external_force is None else external_force / self._k
        if V == self._inputs.V and f_c == self._inputs.f_c:
            return
        self._inputs = _Inputs(V, f_c)
        self._switch(self._classify(), events, force=True)

    def _switch(self, mode: Mode, events: list[Event], force: bool = False) -> None:
        was_stick = self._mode is Mode.STICK
        if mode is not self._mode or force:
            self._enter(mode)
        self._mode = mode
        if was_stick != (mode is Mode.STICK):
            events.append(Event(self.t, 'stick' if mode is Mode.STICK else 'slip',
                                self._x, self.v))

    def _piece_with_event(self, target: float
                          ) -> tuple[Dense, float, Optional[tuple[float, Guard]]]:
        """The next smooth piece and its first guard zero: (dense, t_end, hit or None).

        Engines override it where a piece's events have closed forms.
        """
        dense, t_end = self._next_piece(target)
        return dense, t_end, self._first_event(dense, self._t, t_end)

    def _first_event(self, dense: Dense, ta: float, tb: float
                     ) -> Optional[tuple[float, Guard]]:
        """Earliest guard zero in [ta, tb]: sign change, or a grazing extremum."""
        if tb <= ta:
            return None
        best: Optional[tuple[float, Guard]] = None
        sa = (ta,) + dense(ta)
        sb = (tb,) + dense(tb)
        for guard in self._guards(self._mode):
            root = self._guard_root(guard, dense, sa, sb)
            if root is not None and (best is None or root < best[0]):
                best = (root, guard)
        return best

    def _guard_root(self, guard: Guard, dense: Dense, sa: tuple, sb: tuple
                    ) -> Optional[float]:
        """Time of the guard's first zero in [ta, tb], or None.

        A guard that starts on its boundary (a mode just begun) fires at once only if the motion
        heads out of the mode; one that leaves inward and returns within the piece fires at its
        return. A local minimum within `GRAZE_RELATIVE` of zero is a grazing contact.
        """
        ta, tb = sa[0], sb[0]
        va, vb = guard.value(*sa), guard.value(*sb)
        ra, rb = guard.rate(*sa), guard.rate(*sb)
        # Event times carry a rounding error ~ eps |t|: so do guard values at a mode's start.
        tol = self._graze * max(1.0, abs(ta))
        rate_tol = RATE_TOLERANCE_FACTOR * tol

        from scipy.optimize import brentq  # (here: a plant's start-up needs no optimiser)

        def value(t: float) -> float:
            return guard.value(t, *dense(t))

        def rate(t: float) -> float:
            return guard.rate(t, *dense(t))

        if va <= tol:
            if ra < -rate_tol:
                return ta
            if vb > 0:
                return None
            # Left inward and came back within the piece: the root after the maximum.
            if ra > 0 > rb:
                tm = brentq(rate, ta, tb, xtol=ROOT_XTOL, rtol=ROOT_RTOL)
            else:  # flat start (zero rate, e.g. breakaway under the exponential law)
                ts = np.linspace(ta, tb, ARGMAX_SAMPLES)[1:-1]
                tm = ts[int(np.argmax([value(t) for t in ts]))]
            if value(tm) > 0:
                return brentq(value, tm, tb, xtol=ROOT_XTOL, rtol=ROOT_RTOL)
            return ta
        if vb <= 0:
            return brentq(value, ta, tb, xtol=ROOT_XTOL, rtol=ROOT_RTOL)
        if vb <= tol and rb <= tol:
            return tb
        if not (ra < 0 < rb):
            return None
        tm = brentq(rate, ta, tb, xtol=ROOT_XTOL, rtol=ROOT_RTOL)
        vm = value(tm)
        if vm > tol:
            return None
        if vm < 0:
            return brentq(value, ta, tm, xtol=ROOT_XTOL, rtol=ROOT_RTOL)
        return tm

    # ----------------------------------------------------------------- sampling
    def _collect(self, out: Collector, dense: Dense, t_stop: float) -> None:
        if not out.keep:
            return
        if out.dt is None:
            if t_stop > self._t:
                x, y, _, _ = dense(t_stop)
                self._append_row(out, t_stop, x, y)
            return
        assert out.next_index is not None  # set with the grid
        # A grid time within rounding past t_stop (k dt > t_stop by an ulp) is sampled at t_stop.
        last = math.floor(t_stop / out.dt + 1e-9)
        if last >= out.next_index:
            ts = np.arange(out.next_index, last + 1) * out.dt
            x, y, _, _ = dense(np.minimum(ts, t_stop))
            n = len(ts)
            x, y = _column(x, n), _column(y, n)
            lam = _column(self._friction_over_k(self._mode, ts, x, y), n)
            out.chunks.append((ts, x, y, lam, np.full(n, self._mode is Mode.STICK)))
            out.next_index = last + 1

    def _collect_point(self, out: Collector, t: float) -> None:
        if out.rows:
            last = out.rows[-1][0]
        else:  # a compiled engine hands its solver points over as chunks
            last = out.chunks[-1][0][-1] if out.chunks and len(out.chunks[-1][0]) else None
        if last != t:
            self._append_row(out, t, self._x, self._y)

    def _append_row(self, out: Collector, t: float, x: float, y: float) -> None:
        out.rows.append((t, x, y, self._friction_over_k(self._mode, t, x, y),
                         self._mode is Mode.STICK))
