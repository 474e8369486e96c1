"""The per-step protocol of a scenario run, once: measure, sample, ask, actuate, advance.

`ScenarioStepper.step()` plays one step of a `ScenarioPlant` against a `ControllerPort` and
returns what happened as a `StepRecord`. The in-process runner is a loop around it with a port
that calls a Python controller; sim_node's scenario mode is a pacer (lockstep or realtime)
around the same stepper with a port fed by its command intake. `Trace` keeps a run's records
as the signals the verdicts judge. Pure: no ROS.
"""
import array
import collections
import math
from typing import NamedTuple, Optional, Protocol

import numpy as np

from ..dynamics import Event
from .plant import reference_signals, ScenarioPlant
from .spec import Scenario


class Observation(NamedTuple):
    """What a controller with a fourth parameter sees besides (t, x, v)."""

    reference_position: float  # [m], NaN if the scenario gives none
    reference_velocity: float  # [m/s], NaN if the scenario gives none
    base_velocity: float  # [m/s], the belt speed in effect


class ControllerError(Exception):
    """The controller failed (raised, answered with no force, went silent): the run stops."""


class StepView(NamedTuple):
    """What a controller port is shown at step `k`, before the actuator acts.

    `sampled` is the measurement the sensors delivered at the controller's period (None: none
    this step, the command is held); `asked` is True when the controller answers this step
    (a sample and not the last state); `events` are the transitions that led to this state.
    """

    k: int
    t: float
    sampled: Optional[tuple[float, float]]
    asked: bool
    observation: Observation
    events: list[Event]
    final: bool


class ControllerPort(Protocol):
    """Where the stepper asks for a force: None holds the command in effect.

    Called at every step (the last state too, with `asked` False), so that a port that
    publishes the state (sim_node's) sees each one. Raises ControllerError to stop the run.
    """

    def __call__(self, view: StepView) -> Optional[float]:
        """The new command [N] for `view`, or None to hold the one in effect."""


class StepRecord(NamedTuple):
    """What happened at one step: the state at `t`, what the controller got and answered.

    `measured` is the measurement the controller holds (x_measured, v_measured; NaN before
    the first sample), `command` the command in effect, `applied` the actuator's force (at
    the last state: the force that acted over the last step),
    `events` the transitions of the advance to the next step, `failure` why the run stops
    here (its state then is not part of the run).
    """

    view: StepView
    x: float
    v: float
    friction: float
    stick: bool
    bristle: float
    measured: tuple[float, float]
    command: float
    applied: float
    events: list[Event]
    failure: Optional[str]


_NO_EVENTS: list[Event] = []  # (shared, never appended to)


class ScenarioStepper:
    """Steps a scenario's plant against a controller port, one grid step per call."""

    def __init__(self, plant: ScenarioPlant, port: ControllerPort) -> None:
        self.plant, self.port = plant, port
        s = plant.s
        self._steps, self._dt, self._every = s.steps, s.step_size, s.steps_per_command
        #: The next step's index; the run is over once `done`.
        self.k = 0
        self.command = 0.0
        self._applied = 0.0
        self._measured = (math.nan, math.nan)
        self._arriving: list[Event] = []
        self.failure: Optional[str] = None

    @property
    def done(self) -> bool:
        """True once the last state was stepped or the run failed."""
        return self.failure is not None or self.k > self._steps

    def step(self) -> StepRecord:
        """Play step k: measure, sample at the controller period, ask, actuate, advance."""
        plant, k = self.plant, self.k
        t = k * self._dt
        sample = plant.measure(t)  # (every step: the sensors' streams advance alike)
        sampled = sample if k % self._every == 0 else None
        if sampled is not None:
            self._measured = sampled
        final = k == self._steps
        view = StepView(k, t, sampled, sampled is not None and not final,
                        Observation(*plant.reference(t), plant.belt_speed(t)),
                        self._arriving, final)
        failure: Optional[str] = None
        try:
            answer = self.port(view)
        except ControllerError as error:
            answer, failure = None, str(error)
        if answer is not None:
            self.command = answer
        engine, command = plant.engine, self.command  # the state at t, before the advance
        x, v, friction, stick, bristle = (engine.x, engine.v, engine.friction, engine.stick,
                                          engine.bristle)
        if failure is not None:
            applied = command
        elif final:  # the force that acted over the last step (none acts after the run)
            applied = self._applied
        else:
            applied = plant.actuator.apply(t, self._dt, command)
        self._applied = applied
        events = _NO_EVENTS
        if failure is None and not final:
            events, plant_failure = plant.advance(t, (k + 1) * self._dt, applied)
            if plant_failure is not None:
                failure = f'the plant failed at t = {t:.6g} s: {plant_failure}'
        record = StepRecord(view, x, v, friction, stick,
                            math.nan if bristle is None else bristle, self._measured, command,
                            applied, events, failure)
        self._arriving, self.k, self.failure = events, k + 1, failure
        return record


class AnswerWatch:
    """How old the command in effect is at each step of a realtime run (the plant never waits).

    `observe(k, answers)` takes how many answers arrived for step k. The age of the command in
    effect is the simulated time since the step that took its answer (inf before the first).
    It returns why the run must end: the controller never answered or stopped answering for
    longer than `bound` [s], or it floods (more than `FLOOD` answers a controller period over
    the last `FLOOD_WINDOW` periods).
    """

    FLOOD, FLOOD_WINDOW = 2, 100

    def __init__(self, step_size: float, period: float, bound: float) -> None:
        self.step_size, self.period, self.bound = step_size, period, bound
        self.ages = array.array('d')
        self.fresh_steps = 0
        self.answers = 0
        self._last: Optional[int] = None
        every = max(1, round(period / step_size))
        self._recent: collections.deque[int] = collections.deque(maxlen=every * self.FLOOD_WINDOW)
        self._limit = self.FLOOD * self.FLOOD_WINDOW

    def observe(self, k: int, answers: int) -> Optional[str]:
        """Account step k with `answers` new answers; the reason the run ends, or None."""
        h, t = self.step_size, k * self.step_size
        if answers:
            self._last, self.fresh_steps, self.answers = k, self.fresh_steps + 1, \
                self.answers + answers
        age = math.inf if self._last is None else (k - self._last) * h
        self.ages.append(age)
        waited = (k - (0 if self._last is None else self._last)) * h
        if waited > self.bound + h / 2:
            if self._last is None:
                return (f'the controller never answered: no command within {self.bound:g} s '
                        f'(controller.answer_timeout) of the first state, at t = {t:.6g} s')
            return (f'the controller stopped answering: its last command came at '
                    f't = {self._last * h:.6g} s, {waited:.6g} s before t = {t:.6g} s '
                    f'(controller.answer_timeout {self.bound:g} s)')
        self._recent.append(answers)
        if len(self._recent) == self._recent.maxlen and sum(self._recent) > self._limit:
            return (f'the controller floods: {sum(self._recent)} answers in the '
                    f'{self.FLOOD_WINDOW} controller periods before t = {t:.6g} s (one a period '
                    f'is expected, at most {self.FLOOD} a period accepted)')
        return None

    def summary(self) -> dict[str, float]:
        """`answers_summary` of the steps so far, with the count of answers."""
        ages = np.frombuffer(self.ages, dtype=float) if len(self.ages) else np.empty(0)
        return dict(answers_summary(ages), answers=float(self.answers))


def answers_summary(ages: np.ndarray) -> dict[str, float]:
    """The answers' age over a run [s] (p50, p99, max), its steps and those without a fresh one.

    `ages` is every step's age of the command in effect (0: a fresh answer that step).
    """
    p50, p99, worst = (np.percentile(ages, [50, 99, 100], method='higher') if len(ages)
                       else (math.nan,) * 3)  # (not interpolated: an age may be inf)
    return {'age_p50_s': float(p50), 'age_p99_s': float(p99), 'age_max_s': float(worst),
            'steps': float(len(ages)), 'stale_steps': float(np.count_nonzero(ages != 0))}


def describe_answers(summary: dict[str, float]) -> str:
    """One line of an answers summary (`AnswerWatch.summary`)."""
    return (f'answers: age p50 {summary["age_p50_s"] * 1e3:.3g} ms, p99 '
            f'{summary["age_p99_s"] * 1e3:.3g} ms, max {summary["age_max_s"] * 1e3:.3g} ms; '
            f'{summary["stale_steps"]:.0f} of {summary["steps"]:.0f} steps without a fresh '
            'answer')


class Trace:
    """A run's step records as the signals on its grid (what the verdicts and the log read)."""

    NAMES = ('t', 'x', 'v', 'friction', 'force_command', 'force_applied', 'x_measured',
             'v_measured', 'base_velocity', 'bristle')

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        n = scenario.steps + 1
        self._rows = {name: np.full(n, np.nan) for name in self.NAMES}
        (self._t, self._x, self._v, self._friction, self._command, self._applied,
         self._x_measured, self._v_measured, self._belt, self._bristle) = (
            self._rows[name] for name in self.NAMES)
        self._stick = np.zeros(n, dtype=bool)
        #: Per step: whether a sample was delivered to the controller and whether it was
        #: asked; the transitions that led to the step's state.
        self.delivered: list[bool] = []
        self.asked: list[bool] = []
        self.arriving: list[list[Event]] = []
        self.length = 0

    def add(self, r: StepRecord) -> None:
        """Keep a completed step (a step whose record has a failure is not part of the run)."""
        view = r.view
        k = view.k
        self._t[k], self._x[k], self._v[k], self._friction[k] = view.t, r.x, r.v, r.friction
        self._command[k], self._applied[k] = r.command, r.applied
        self._x_measured[k], self._v_measured[k] = r.measured
        self._belt[k], self._bristle[k] = view.observation.base_velocity, r.bristle
        self._stick[k] = r.stick
        self.delivered.append(view.sampled is not None)
        self.asked.append(view.asked)
        self.arriving.append(view.events)
        self.length = k + 1

    @property
    def events(self) -> list[Event]:
        """The engine's transitions at their exact times, over the steps kept."""
        return [e for step in self.arriving[1:self.length] for e in step]

    def signals(self) -> dict[str, np.ndarray]:
        """Every signal of the steps kept, the reference and the errors included."""
        end = self.length
        out = {name: values[:end] for name, values in self._rows.items()}
        out['stick'] = self._stick[:end]
        out.update(reference_signals(self.scenario, out['t'], out['x'], out['v']))
        return out
