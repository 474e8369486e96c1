"""N variants of a scenario stepped together: the scenario stepper's protocol on arrays.

`BatchStepper.step()` plays grid step k for every variant still running, as N
`ScenarioStepper`s would: measure (`realism_batch.StateSensorBank`), sample at the controller
period, ask a `BatchPort` once for every variant asked this step, actuate
(`realism_batch.ActuatorBank`) and advance. Variants on the compiled switch engine whose
timeline changes only on the grid advance in one compiled call (`dynamics.PlantBatch`); the
others (another engine, a breakpoint between grid points, a parameter change) advance their
own `ScenarioPlant`. Each variant's numbers are its single run's (tests/test_batch.py).
Pure: no ROS.
"""
import math
from typing import Any, NamedTuple, Optional, Protocol, Sequence

import numpy as np

from ..dynamics.batch_kernel import batchable, PlantBatch
from ..realism_batch import ActuatorBank, StateSensorBank
from .inputs import Input, Profile, Table
from .plant import ScenarioPlant
from .spec import Scenario
from .stepper import Trace


class BatchObservation(NamedTuple):
    """What a vectorised controller sees besides (t, x[M], v[M]) for the M plants it is asked.

    `plants` are their indices in the batch of `size` plants (a controller keeps its state per
    plant by them); the other fields as `Observation`, one entry per plant asked.
    """

    reference_position: np.ndarray  # [m], NaN where the scenario gives none
    reference_velocity: np.ndarray  # [m/s], NaN where the scenario gives none
    base_velocity: np.ndarray  # [m/s]
    plants: np.ndarray
    size: int


class BatchPort(Protocol):
    """Where the batch stepper asks for forces: the forces [M] of the plants asked.

    Returns (forces, failures): a failure (plant index -> why) stops that variant alone;
    `forces` is a new array (the stepper keeps it).
    """

    def __call__(self, t: float, x: np.ndarray, v: np.ndarray,
                 obs: BatchObservation) -> tuple[np.ndarray, dict[int, str]]:
        """Forces [N] for the asked plants' measurements (x [m], x' [m/s])."""


def same_grid(scenarios: Sequence[Scenario]) -> bool:
    """True if the scenarios share one grid (steps, step size, controller period)."""
    grids = {(s.steps, s.step_size, s.steps_per_command) for s in scenarios}
    return len(grids) == 1


class GridInputs:
    """Inputs of N variants evaluated on the grid, once per distinct input."""

    def __init__(self, inputs: Sequence[Optional[Input]], times: np.ndarray) -> None:
        columns: dict[object, int] = {}
        distinct: list[Optional[Input]] = []
        index = []
        for item in inputs:
            key = item if item is None or isinstance(item, Profile) else id(item)
            if key not in columns:
                columns[key] = len(distinct)
                distinct.append(item)
            index.append(columns[key])
        self.table = np.empty((len(times), len(distinct)))
        for column, item in enumerate(distinct):
            if item is None:
                self.table[:, column] = math.nan
            elif isinstance(item, Table):
                self.table[:, column] = np.interp(times, item.times, item.values)
            else:
                self.table[:, column] = [item.value_at(t) for t in times.tolist()]
        self.index = np.array(index, dtype=np.int64)

    def at(self, k: int) -> np.ndarray:
        """Every variant's value at step k."""
        return self.table[k][self.index]

    def column(self, i: int, length: int) -> np.ndarray:
        """Variant i's values over the first `length` steps."""
        return self.table[:length, self.index[i]]


def _on_grid(scenario: Scenario, plant: ScenarioPlant) -> bool:
    """True if the plant's timeline changes only at grid times and no parameter changes."""
    if scenario.parameter_changes:
        return False
    dt, steps = scenario.step_size, scenario.steps
    for b in plant.breakpoints:
        k = math.floor(b / dt)
        if any(k0 * dt < b < (k0 + 1) * dt - 1e-12 for k0 in (k - 1, k, k + 1) if 0 <= k0 < steps):
            return False
    return True


class BatchStepper:
    """Steps N variants of one grid against a batch port, one grid step per call."""

    def __init__(self, scenarios: Sequence[Scenario], seeds: Sequence[int],
                 port: Optional[BatchPort], parallel: bool = False) -> None:
        if not scenarios or not same_grid(scenarios):
            raise ValueError('a batch needs one or more scenarios on one grid')
        self.scenarios, self.port = list(scenarios), port
        first = scenarios[0]
        self.steps, self.dt, self.every = first.steps, first.step_size, first.steps_per_command
        n = self.n = len(scenarios)
        self.times = np.arange(self.steps + 1) * self.dt
        self.plants = [ScenarioPlant(s, seed) for s, seed in zip(scenarios, seeds, strict=True)]
        self.sensors = StateSensorBank([p.sensors for p in self.plants], self.dt)
        self.actuators = ActuatorBank([s.actuator for s in scenarios], self.dt, self.steps)
        self.belt = GridInputs([s.base_velocity for s in scenarios], self.times)
        self.disturbance = GridInputs([s.disturbance_force for s in scenarios], self.times)
        self.reference = GridInputs([s.reference_position for s in scenarios], self.times)
        self.reference_velocity = GridInputs([s.reference_velocity for s in scenarios],
                                             self.times)
        compiled = [batchable(p.engine) and _on_grid(s, p)
                    for s, p in zip(scenarios, self.plants, strict=True)]
        self._compiled: Any = np.flatnonzero(compiled)
        self._own = [int(i) for i in np.flatnonzero(~np.array(compiled, bool))]
        if not self._own:
            self._compiled = slice(None)  # every variant: views, no gathers
        self._batched = np.flatnonzero(compiled)  # the batch's plants' variants
        engines = [self.plants[i].engine for i in self._batched]
        self.batch = PlantBatch(engines, parallel) if engines else None  # type: ignore[arg-type]
        #: The next step's index; where each variant still runs, its length and its failure.
        self.k = 0
        self.alive = np.ones(n, dtype=bool)
        self.length = np.full(n, self.steps + 1)
        self.failures: dict[int, str] = {}
        self.command = np.zeros(n)
        self._applied = np.zeros(n)
        self._measured = (np.full(n, math.nan), np.full(n, math.nan))
        shape = (self.steps + 1, n)  # a step's values contiguous; transposed once at the end
        # (every step writes each row of a running variant; a step a failure ends is not read)
        self.rows = {name: np.empty(shape) for name in Trace.NAMES if name != 't'}
        self.rows['bristle'][:] = math.nan  # (a compiled plant has none)
        self.stick = np.empty(shape, dtype=bool)
        self._by_variant: Optional[dict[str, np.ndarray]] = None
        self._everyone = np.arange(n)

    @property
    def done(self) -> bool:
        """True once the last state was stepped or every variant failed."""
        return self.k > self.steps or not self.alive.any()

    def _fail(self, i: int, k: int, why: str) -> None:
        if self.alive[i]:
            self.alive[i], self.length[i], self.failures[i] = False, k, why

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        """Every variant's true (x [m], x' [m/s]) now."""
        if not self._own and self.batch is not None:
            return self.batch.x.copy(), self.batch.v
        x, v = np.empty(self.n), np.empty(self.n)
        if self.batch is not None:
            x[self._compiled], v[self._compiled] = self.batch.x, self.batch.v
        for i in self._own:
            engine = self.plants[i].engine
            x[i], v[i] = engine.x, engine.v
        return x, v

    def _ask(self, k: int, t: float, asked: np.ndarray, position: np.ndarray,
             velocity: np.ndarray) -> None:
        if self.port is None:
            return
        if asked.all():  # (the common case: no gathers)
            obs = BatchObservation(self.reference.at(k), self.reference_velocity.at(k),
                                   self.belt.at(k), self._everyone, self.n)
            forces, failures = self.port(t, position, velocity, obs)
            self.command = forces  # (the port's own array)
        else:
            plants = np.flatnonzero(asked)
            if not len(plants):
                return
            obs = BatchObservation(self.reference.at(k)[plants],
                                   self.reference_velocity.at(k)[plants],
                                   self.belt.at(k)[plants], plants, self.n)
            forces, failures = self.port(t, position[plants], velocity[plants], obs)
            self.command[plants] = forces
        for i, why in failures.items():
            self._fail(i, k, why)

    def step(self) -> None:
        """Play step k of every running variant: measure, sample, ask, actuate, advance."""
        k, t, final = self.k, self.k * self.dt, self.k == self.steps
        x, v = self._state()
        position, velocity, delivered = self.sensors.measure(k, x, v)
        if k % self.every == 0:
            if delivered.all():
                self._measured = (position, velocity)
            else:
                mx, mv = self._measured
                self._measured = (np.where(delivered, position, mx),
                                  np.where(delivered, velocity, mv))
            if not final:
                self._ask(k, t, delivered & self.alive, position, velocity)
        belt = self.belt.at(k)
        # at the last state: the force that acted over the last step (as `ScenarioStepper`)
        applied = self._applied if final else self.actuators.apply(k, self.command)
        self._applied = applied
        self._advance(k, None if final else (k + 1) * self.dt, belt, applied)
        rows = self.rows
        rows['x'][k], rows['v'][k] = x, v
        rows['force_command'][k], rows['force_applied'][k] = self.command, applied
        rows['x_measured'][k], rows['v_measured'][k] = self._measured
        rows['base_velocity'][k] = belt
        self.k = k + 1

    def _advance(self, k: int, t1: Optional[float], belt: np.ndarray,
                 applied: np.ndarray) -> None:
        """Record each variant's friction, stick and bristle at step k; advance to t1.

        The disturbance acts beside the actuator's force (as `ScenarioPlant.advance`).
        """
        rows, t = self.rows, k * self.dt
        if self.batch is not None:
            c = self._compiled
            total = applied[c] + self.disturbance.at(k)[c]
            self.stick[k, c] = self.batch.stick  # (the state at k dt, before the advance)
            failed = self.batch.step(self.alive[c], t1, belt[c], total)
            rows['friction'][k, c] = self.batch.friction
            for j in np.flatnonzero(failed) if failed.any() else ():
                self._fail(int(self._batched[j]), k, f'the plant failed at t = {t:.6g} s: '
                                                     f'{self.batch.failure(int(j))}')
        for i in self._own:
            if not self.alive[i]:
                continue
            plant = self.plants[i]
            engine = plant.engine
            rows['friction'][k, i], self.stick[k, i] = engine.friction, engine.stick
            rows['bristle'][k, i] = math.nan if engine.bristle is None else engine.bristle
            if t1 is not None:
                _, failure = plant.advance(t, t1, float(applied[i]))
                if failure is not None:
                    self._fail(i, k, f'the plant failed at t = {t:.6g} s: {failure}')

    def signals(self, i: int) -> dict[str, np.ndarray]:
        """Variant i's signals over the steps it kept (as `Trace.signals`)."""
        end = int(self.length[i])
        if self._by_variant is None:  # one transpose per signal, after the last step
            self.rows['stick'] = self.stick
            self._by_variant = {name: np.ascontiguousarray(self.rows.pop(name).T)
                                for name in list(self.rows)}
        out = {'t': self.times[:end]}
        out.update((name, rows[i, :end]) for name, rows in self._by_variant.items())
        position = self.reference.column(i, end)
        velocity = self.reference_velocity.column(i, end)
        out.update(reference=position.copy(), reference_velocity=velocity.copy(),
                   error=position - out['x'], velocity_error=velocity - out['v'])
        return out
