"""Live per-cycle analytics of a stick-slip motion, beside the closed forms where they exist.

A cycle runs from one breakaway (stick -> slip) to the next. Per cycle: period, stick duration,
maximum displacement and the energy dissipated by friction, the integral of lambda v_rel dt
(the belt's work that friction turns into heat; zero in stick). The motion counts as periodic
once `needed` consecutive cycles agree within `tolerance`.
"""
from dataclasses import dataclass
import math
from typing import Optional

from ..dynamics import closed_form, Event, OscillatorParams


@dataclass(frozen=True)
class Cycle:
    """One stick-slip cycle: start [s], period [s], stick duration [s], x_max [m], energy [J]."""

    start: float
    period: float
    stick_duration: float
    x_max: float
    dissipated_energy: float


class CycleTracker:
    """Accumulates samples and events; `report()` gives the latest figures."""

    def __init__(self, params: OscillatorParams, tolerance: float = 1e-3,
                 needed: int = 3) -> None:
        self.tolerance = tolerance
        self.needed = needed
        self.reset(params)

    def reset(self, params: OscillatorParams) -> None:
        """Start over (new parameters, reset)."""
        self.params = params
        self.cycles: list[Cycle] = []
        self._start: Optional[float] = None
        self._stick_start: Optional[float] = None
        self._stick_time = 0.0
        self._x_max = -math.inf
        self._energy = 0.0
        self._last: Optional[tuple[float, float]] = None  # (t, power)
        self._inputs: Optional[tuple[float, float]] = None
        self._inputs_constant_since = 0.0

    def update(self, t: float, x: float, v: float, friction: float, events: list[Event],
               base_velocity: float, external_force: float) -> None:
        """Add the sample at time `t` [s] and the events that led to it."""
        inputs = (base_velocity, external_force)
        if inputs != self._inputs:
            self._inputs = inputs
            self._inputs_constant_since = t
        for event in events:
            if event.kind == 'stick':
                self._stick_start = event.t
            else:
                if self._stick_start is not None:
                    self._stick_time += event.t - self._stick_start
                    self._stick_start = None
                if self._start is not None:
                    self.cycles.append(Cycle(self._start, event.t - self._start,
                                             self._stick_time, self._x_max, self._energy))
                    del self.cycles[:-100]
                self._start, self._stick_time = event.t, 0.0
                self._x_max, self._energy = -math.inf, 0.0
        power = friction * (base_velocity - v)
        if self._last is not None:
            self._energy += 0.5 * (power + self._last[1]) * (t - self._last[0])
        self._last = (t, power)
        self._x_max = max(self._x_max, x)

    @property
    def periodic(self) -> bool:
        """True once the last `needed` cycles agree within `tolerance`."""
        if len(self.cycles) < self.needed:
            return False
        recent = self.cycles[-self.needed:]
        for field in ('period', 'stick_duration', 'x_max'):
            values = [getattr(c, field) for c in recent]
            scale = max(abs(v) for v in values) or 1.0
            if (max(values) - min(values)) / scale > self.tolerance:
                return False
        return True

    def report(self, x: float, v: float) -> dict[str, float]:
        """Measured figures of the last cycle (when periodic) and the closed forms."""
        out: dict[str, float] = {'cycles': float(len(self.cycles)),
                                 'periodic': float(self.periodic)}
        if self.periodic:
            last = self.cycles[-1]
            out.update(period=last.period, stick_duration=last.stick_duration,
                       x_max=last.x_max, dissipated_energy=last.dissipated_energy)
        out.update(self._closed_forms(x, v))
        return out

    def _closed_forms(self, x: float, v: float) -> dict[str, float]:
        if self._inputs is None or not self.params.law_traits.closed_form:
            return {}
        base_velocity, external_force = self._inputs
        p = self.params.replace(base_velocity=base_velocity)
        out: dict[str, float] = {}
        if p.drive_amplitude != 0.0:
            if p.drive_frequency > 0:
                out['critical_base_velocity_eq30'] = closed_form.forced_critical_base_velocity(p)
            return out
        # Eq. 14 for the current state (shifted by a constant force command).
        shift = external_force / p.stiffness
        out['critical_base_velocity_eq14'] = closed_form.critical_base_velocity(p, x - shift, v)
        if base_velocity > 0 and external_force == 0.0:
            cycle = closed_form.limit_cycle(p)
            out.update(closed_form_period=closed_form.steady_stick_duration(p)
                       + closed_form.steady_slip_duration(p),
                       closed_form_stick_duration=closed_form.steady_stick_duration(p),
                       closed_form_x_max=cycle.centre[0] + cycle.radius,
                       closed_form_dissipated_energy=closed_form.steady_dissipated_energy(p))
        return out
