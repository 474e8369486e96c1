"""The scenario's plant on its grid (pure: no ROS).

sim_node's scenario mode and the in-process runner both step it. The inputs' timeline is
applied exactly at its breakpoints (a step is split there), parameter changes continue the
engine's state, the sensors measure the true state, the actuator shapes the command, and the
disturbance force acts on the mass beside it.
"""
import math
from typing import Optional

import numpy as np

from ..dynamics import continue_engine, Event, make_engine, Status
from ..realism import Actuator, StateSensors
from .spec import Scenario


def reference_at(scenario: Scenario, t: float) -> tuple[float, float]:
    """(reference position [m], reference velocity [m/s]) at `t`; NaN where none is given."""
    position, velocity = scenario.reference_position, scenario.reference_velocity
    return (math.nan if position is None else position.value_at(t),
            math.nan if velocity is None else velocity.value_at(t))


def reference_signals(scenario: Scenario, t: np.ndarray, x: np.ndarray,
                      v: np.ndarray) -> dict[str, np.ndarray]:
    """The reference signals of a run on its grid; NaN where none is given.

    reference, reference_velocity, error (reference - x), velocity_error (reference_velocity - v).
    """
    position, velocity = (np.full(len(t), math.nan) if item is None else np.fromiter(
        (item.value_at(float(time)) for time in t), float, len(t))
        for item in (scenario.reference_position, scenario.reference_velocity))
    return {'reference': position, 'reference_velocity': velocity,
            'error': position - x, 'velocity_error': velocity - v}


class ScenarioPlant:
    """The engine with the scenario's inputs, parameter changes and realism, on its grid.

    Shared by `run_scenario` (a Python controller, in-process) and sim_node's scenario mode
    (a ROS controller over DDS), so both run the same plant.
    """

    def __init__(self, scenario: Scenario, seed: int) -> None:
        self.s = scenario
        self.params = scenario.params
        self.engine = make_engine(scenario.params, scenario.initial_position,
                                  scenario.initial_velocity, method=scenario.engine)
        self.sensors = StateSensors(scenario.sensors, seed)
        self.actuator = Actuator(scenario.actuator)
        self.breakpoints = sorted(set(scenario.base_velocity.breakpoints()
                                      + scenario.disturbance_force.breakpoints()
                                      + [at for at, _ in scenario.parameter_changes]))
        self._changes = list(scenario.parameter_changes)

    def _apply_changes(self, t: float) -> None:
        while self._changes and self._changes[0][0] <= t + 1e-12:
            _, updates = self._changes.pop(0)
            self.params = self.params.replace(**updates)
            self.engine = continue_engine(self.engine, self.params, self.s.engine)

    def measure(self, t: float) -> Optional[tuple[float, float]]:
        """The measurement message of step `t`: (position [m], velocity [m/s]), or None.

        Without a message the controller is not asked (its command is held), over DDS and
        in-process alike (`realism.StateSensors`).
        """
        return self.sensors.measure(t, self.engine.x, self.engine.v)

    def reference(self, t: float) -> tuple[float, float]:
        """The controller's reference at `t`: (position [m], velocity [m/s]); NaN: none."""
        return reference_at(self.s, t)

    def belt_speed(self, t: float) -> float:
        """The belt speed v0 [m/s] in effect from `t` on (the base_velocity input)."""
        return self.s.base_velocity.value_at(t)

    def advance(self, t0: float, t1: float, force: float) -> tuple[list[Event], Optional[str]]:
        """Advance from t0 to t1 with the actuator's force held: (events, error message or None).

        The step is split at the timeline's breakpoints; the disturbance acts beside the force.
        """
        cuts = [b for b in self.breakpoints if t0 < b < t1 - 1e-12] + [t1]
        start, events = t0, []
        for end in cuts:
            self._apply_changes(start)
            total = force + self.s.disturbance_force.value_at(start)
            step = self.engine.advance_to(end, base_velocity=self.s.base_velocity.value_at(start),
                                          external_force=total, samples=False)
            events += step.events
            if step.status == Status.FAILED:
                return events, step.message
            start = end
        return events, None
