"""The stepping core the realtime, lockstep and scenario loops share: one owner of the engine.

It holds one plant. Free (realtime or lockstep): it takes the commands in effect, lets the
actuator model shape the force, advances the engine within a work budget, publishes the state on
the step grid (lockstep) or at the engine's time (realtime), halts on an engine failure and swaps
in validated settings between steps. In scenario mode the plant is the `ScenarioPlant`, stepped
only by the scenario stepper (`scenario.ScenarioStepper`); the core publishes its states. No
physics here: `friction_osc_ros.dynamics`.
"""
from typing import Any, Optional

from ..analysis.cycles import CycleTracker
from ..dynamics import continue_engine, Event, HybridEngine, make_engine, Status
from ..realism import Actuator, StateSensors
from ..scenario import Realism, ScenarioPlant
from ..scenario.stepper import StepView
from . import parameters
from .commands import CommandIntake
from .health import Health
from .outputs import PlantOutputs
from .pacing import RealtimePacer, StepGrid
from .parameters import Settings
from .settings import SettingsIntake


class SteppingCore:
    """The engine, its step grid and inputs, the realism models, the cycle tracker.

    Parameters
    ----------
    settings : SettingsIntake
        The settings in effect and the validated changes waiting for the next step.
    commands : CommandIntake
        The belt speed and force in effect.
    outputs : PlantOutputs
        Where states and forces are published.
    health : Health
        Counters of steps, halts and lag.
    logger : rclpy logger
        For the halt message.
    realism : Realism, optional
        Sensor and actuator models (the `realism` parameter).
    lockstep : bool
        States on the grid k * step_size (else at the engine's time).
    plant : ScenarioPlant, optional
        The scenario's plant (scenario mode): then the core holds no engine of its own.
    """

    def __init__(self, settings: SettingsIntake, commands: CommandIntake,
                 outputs: PlantOutputs, health: Health, logger: Any,
                 realism: Optional[Realism], lockstep: bool,
                 plant: Optional[ScenarioPlant] = None) -> None:
        self._settings, self._commands, self._outputs = settings, commands, outputs
        self._health, self._logger, self._realism = health, logger, realism
        self.lockstep = lockstep
        s = settings.current
        self.grid = StepGrid(s.step_size)
        #: Why the plant stopped advancing (the engine failed), or None.
        self.halted: Optional[str] = None
        self.paused = s.start_paused
        #: The realtime loop's pacer (reset and resume resynchronise it), or None.
        self.pacer: Optional[RealtimePacer] = None
        #: The scenario's plant, which then owns the engine; None outside scenario mode.
        self.plant = plant
        self._engine = self._new_engine(s) if plant is None else None
        self.tracker = CycleTracker(self.engine.params)
        self._in_step = False  # a lockstep step stopped by its work budget, to be continued
        self._step_inputs = (s.base_velocity, 0.0)
        self._step_events: list[Event] = []
        self._new_realism()
        health.check_model(s)

    @property
    def engine(self) -> HybridEngine:
        """The engine in effect (the scenario plant's in scenario mode)."""
        if self.plant is not None:
            return self.plant.engine
        assert self._engine is not None
        return self._engine

    @property
    def in_step(self) -> bool:
        """True while a lockstep step waits to be finished (its work budget ran out)."""
        return self._in_step

    def _new_engine(self, s: Settings) -> HybridEngine:
        return make_engine(parameters.physics(parameters.settings_values(s)),
                           s.initial_position, s.initial_velocity, method=s.engine)

    def _new_realism(self) -> None:
        """Fresh sensor and actuator models (start, reset): the same seed, the same noise."""
        self._sensors: Optional[StateSensors] = None
        self._actuator: Optional[Actuator] = None
        self._last_measured: Optional[tuple[float, float]] = None
        #: False when the sensors delivered no sample of the last state (nothing to answer).
        self.state_sent = True
        r = self._realism
        if r is not None:
            seed = r.seed if self._settings.current.seed < 0 else self._settings.current.seed
            self._sensors = StateSensors(r.sensors, seed)
            self._actuator = Actuator(r.actuator)

    def reset(self, origin_ns: int) -> None:
        """The initial state at t = 0, stamped from `origin_ns`; published at once."""
        s = self._settings.current
        self._engine = self._new_engine(s)
        self.tracker.reset(self._engine.params)
        self._commands.reset()
        self.grid.index, self._in_step, self.halted = 0, False, None
        self._step_events = []
        self._new_realism()
        self._outputs.origin_ns = origin_ns
        self.resync()
        self.publish_state([])

    def resync(self) -> None:
        """Restart the realtime deadlines (after a reset, a pause, a resume)."""
        if self.pacer is not None:
            self.pacer.resync()

    # ----------------------------------------------------------------- stamps and states
    def state_stamp_ns(self) -> int:
        """Stamp of the current state: on the step grid in lockstep, from the engine else."""
        if self.lockstep:
            return self.grid.stamp_ns(self.grid.index)
        return self._outputs.origin_ns + round(self.engine.t * 1e9)

    def publish_state(self, events: list[Event], record: bool = True) -> None:
        """Publish the free plant's current state (`record` false: a heartbeat, not logged).

        The realism's sensors measure here (a heartbeat repeats the last sample), or the exact
        state is published.
        """
        engine, ns = self.engine, self.state_stamp_ns()
        measured: Optional[tuple[float, float]]
        if self._sensors is None:
            measured = (engine.x, engine.v)
        elif not record:
            measured = self._last_measured
        else:
            measured = self._sensors.measure(engine.t, engine.x, engine.v)
            self._last_measured = measured if measured is not None else self._last_measured
        self.state_sent = measured is not None
        self._outputs.state(ns, engine, events, measured, self._commands.belt_speed, record)

    def publish_scenario_state(self, view: StepView) -> None:
        """Publish a scenario step's state, on the grid point k (what the stepper shows)."""
        self.grid.index = view.k
        o = view.observation
        self._outputs.state(self.grid.stamp_ns(view.k), self.engine, view.events,
                            view.sampled, o.base_velocity,
                            reference=(o.reference_position, o.reference_velocity))

    # ----------------------------------------------------------------- steps
    def step_lockstep(self, budget: int) -> bool:
        """Advance to the next point k * step_size of the grid; False if the budget ran out."""
        if not self._in_step:
            self._apply_pending_settings()
            self._step_inputs = self._inputs(self.grid.step_ns * 1e-9)
            self._in_step = True
        if not self._advance(self.grid.time_of(self.grid.index + 1), budget):
            return False
        self._in_step = False
        return True

    def step_by(self, dt: float, budget: Optional[int] = None) -> None:
        """Realtime step of `dt` simulated seconds; the remainder is dropped if over budget."""
        self._apply_pending_settings()
        self._step_inputs = self._inputs(dt)
        complete = self._advance(self.engine.t + dt, budget)
        if not complete and not self.halted:
            self._health.lagging.add()
            self._health.warn('lag', 'the engine cannot keep up with real time: simulated '
                                     'time falls behind (see /diagnostics)')
            self._finish_step(self._step_events)

    def _inputs(self, dt: float) -> tuple[float, float]:
        """Belt speed and force for the step of `dt` s that starts now (takes an answer).

        With realism, the force is what the actuator model makes of the command.
        """
        belt, command = self._commands.now()
        if self._actuator is None:
            return belt, command
        applied = self._actuator.apply(self.engine.t, dt, command)
        self._outputs.forces(self.state_stamp_ns(), command, applied)
        return belt, applied

    def _advance(self, target: float, budget: Optional[int]) -> bool:
        """Advance the engine; publish when the target is reached. False if not reached."""
        belt, force = self._step_inputs
        try:
            advance = self.engine.advance_to(target, base_velocity=belt,
                                             external_force=force, max_pieces=budget,
                                             samples=False)  # the state and the events only
        except ValueError as error:  # a target the engine refuses: never retried
            self.halt(f'step to t = {target!r} s refused: {error}')
            return False
        self._step_events += advance.events
        if advance.status == Status.FAILED:
            self.halt(advance.message)
            return False
        if advance.status == Status.BUDGET:
            return False
        self._finish_step(self._step_events)
        return True

    def _finish_step(self, events: list[Event]) -> None:
        engine = self.engine
        if self.lockstep:
            self.grid.index += 1  # the state is at the next grid point: stamped there
        self._step_events = []
        self._health.stats['steps'] += 1
        belt, force = self._step_inputs
        self.tracker.update(engine.t, engine.x, engine.v, engine.friction, events, belt, force)
        self.publish_state(events)

    def halt(self, reason: str) -> None:
        """The engine failed: hold the last good state, report it, wait for ~/reset."""
        self._health.engine_errors.add()
        self._step_events, self._in_step = [], False
        self.halted = reason
        self._logger.error(f'plant halted at t = {self.engine.t:.9g} s: {reason}; '
                           'the state is held; call ~/reset')

    def _apply_pending_settings(self) -> None:
        pending = self._settings.take()
        if pending is None or self._engine is None:
            return
        old = self._settings.swap(pending)
        self._health.check_model(pending)
        if old.base_velocity != pending.base_velocity:
            self._commands.command_belt(pending.base_velocity)
        if any(getattr(old, n) != getattr(pending, n) for n in parameters.PHYSICS_FIELDS):
            self._engine = continue_engine(
                self._engine, parameters.physics(parameters.settings_values(pending)),
                pending.engine)
            self.tracker.reset(self._engine.params)
