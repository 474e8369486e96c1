"""The plant's three loops, run by its loop thread: realtime, lockstep and scenario.

Each serves the requests of the services between steps, keeps diagnostics and heartbeats going
(`Housekeeping`), and steps the shared `SteppingCore`. Realtime steps by the measured wall time
on a steady clock (`pacing.RealtimePacer`); lockstep steps the grid k * step_size, waiting for
the answer to each state with wait_for_command (PX4-style); scenario mode plays a scenario
against a controller and stops at its end.
"""
import math
import os
import time
from typing import Any, Callable, Iterator, Optional

from ..scenario import AnswerWatch, ControllerError, ControllerPort, Scenario, ScenarioStepper
from ..scenario.stepper import StepView
from ..wire import cdr
from ..wire.topics import ANSWER_AGE, CLOCK, FORCE_COMMAND, JOINT_STATES, TIMING
from .commands import CommandIntake, Rejected
from .health import Health
from .outputs import PlantOutputs
from .pacing import LatenessLog, LoopWindow, RealtimePacer, RequestQueue, STATUS_WINDOW
from .realtime import RealtimeSetup
from .settings import SettingsIntake
from .stepping import SteppingCore

#: While paused or halted, the unchanged state (and /clock) is republished this often [s].
HEARTBEAT_PERIOD = 0.1
#: Longest uninterrupted wait of the loop [s] (requests, heartbeats and diagnostics go on).
HOUSEKEEPING_PERIOD = 0.05
#: Work budget of one step, in engine pieces (an integration step or a scan piece costs
#: ~10-50 us): realtime gets about half of its period, lockstep this many per loop turn.
PIECE_COST = 50e-6
MIN_REALTIME_PIECES = 8
LOCKSTEP_PIECES = 200
#: A realtime tick runs at most this many commands a topic (the newest; older ones are dropped).
COMMANDS_PER_TICK = 4
#: Scenario mode: how long the plant waits for a controller to connect [s] (wall time), and how
#: long after the match it waits before state 0 (the other side of a reliable match).
CONTROLLER_DISCOVERY = 30.0
DISCOVERY_SETTLE = 0.5


class Housekeeping:
    """Diagnostics every DIAGNOSTICS_PERIOD; heartbeats while paused or halted."""

    def __init__(self, core: SteppingCore, outputs: PlantOutputs, health: Health) -> None:
        self._core, self._outputs, self._health = core, outputs, health
        self._next_heartbeat = 0.0
        self._diagnostics: Optional[Iterator[None]] = None  # the stages left to run

    def __call__(self, spread: bool = False) -> None:
        """Do what is due now; `spread`: one stage of the diagnostics a call (paced loops)."""
        core = self._core
        now = time.monotonic()
        if (core.paused or core.halted) and now >= self._next_heartbeat:
            # Consumers of the state (RViz, TF, controllers) must not go stale: the unchanged
            # state is republished, not recorded (the log holds each state once).
            self._next_heartbeat = now + HEARTBEAT_PERIOD
            core.publish_state([], record=False)
        if self._diagnostics is None and self._health.due():
            self._diagnostics = self._health.diagnostics(
                self._outputs, core.engine, core.tracker, core.state_stamp_ns(), core.halted,
                core.paused)
        if self._diagnostics is not None:
            for _ in self._diagnostics:
                if spread:
                    return
            self._diagnostics = None


class PlantLoop:
    """What every loop has: the core, the commands, the requests, the health, a stop flag."""

    def __init__(self, core: SteppingCore, commands: CommandIntake, requests: RequestQueue,
                 housekeeping: Housekeeping, health: Health, settings: SettingsIntake,
                 running: Callable[[], bool], outputs: PlantOutputs,
                 setup: Optional[RealtimeSetup] = None,
                 window: Optional[LoopWindow] = None) -> None:
        self.core, self.commands, self.requests = core, commands, requests
        self.housekeeping, self.health, self.settings = housekeeping, health, settings
        self.running, self.outputs, self.setup = running, outputs, setup
        #: Told when a paced loop sleeps (the recorder writes then), or None.
        self.window = window
        #: Why the plant must stop (the runner exits with it), or None.
        self.fatal: Optional[str] = None
        #: True once a scenario has played to its end.
        self.done = False

    def run(self) -> None:
        """The loop, until `running()` turns false."""
        raise NotImplementedError


class RealtimeLoop(PlantLoop):
    """Steps of the measured wall time x real_time_factor at `rate`.

    Deadlines on a steady clock; the commands are taken at every tick.
    """

    def run(self) -> None:  # noqa: D102
        s, core = self.settings.current, self.core
        core.pacer = pacer = RealtimePacer(1.0 / s.rate, window=self.window)
        budget = max(MIN_REALTIME_PIECES, int(0.5 / (s.rate * PIECE_COST)))
        waiter = self.commands.waiter
        self.health.lateness = lateness = LatenessLog(int(STATUS_WINDOW * s.rate))
        outputs, setup = self.outputs, self.setup
        core.publish_state([])
        while self.running():
            if pacer.wait():
                self.health.overruns.add()
            lateness.add(pacer.lateness)
            outputs.publish(TIMING, cdr.float64(pacer.lateness), core.state_stamp_ns())
            if waiter is not None:  # (always, in realtime)
                # the commands that arrived during the wait; under a flood only the newest
                # (a tick's work stays bounded: the rest are dropped and counted)
                waiter.poll(latest=COMMANDS_PER_TICK)
                self.health.stats['dropped_commands'] = waiter.dropped
            self.requests.serve()  # before reading the elapsed time: reset/resume resync it
            elapsed = pacer.elapsed()
            if not (core.paused or core.halted):  # the state first, then the housekeeping
                core.step_by(elapsed * self.settings.current.real_time_factor, budget)
            self.housekeeping(spread=True)
            if setup is not None:
                setup.collect_if(pacer.slack(), pacer.period)


class LockstepLoop(PlantLoop):
    """Steps of step_size on the grid, as fast as the machine (or the controller) allows."""

    def run(self) -> None:  # noqa: D102
        core, answers = self.core, self.commands.answers
        core.publish_state([])
        wait_started: Optional[float] = None
        while self.running():
            self.requests.serve()
            self.housekeeping()
            if core.paused or core.halted:
                answers.idle(HOUSEKEEPING_PERIOD)  # not a busy loop with answers queued
                continue
            s = self.settings.current
            if s.wait_for_command and not core.in_step and core.state_sent:
                # PX4-style lockstep: hold until a command answers the state last published.
                if wait_started is None:
                    wait_started = time.monotonic()
                    self.health.stats['command_waits'] += 1
                remaining = wait_started + s.command_wait_timeout - time.monotonic()
                if remaining > 0 and not answers.wait(
                        min(remaining, HOUSEKEEPING_PERIOD),
                        lambda: self.requests.pending() or not self.running()):
                    continue
                if remaining <= 0:
                    self.health.wait_timeouts.add()
                wait_started = None
            # Free-running, the executor thread still gets the GIL: CPython hands it over
            # to a waiting thread within its switch interval (5 ms).
            core.step_lockstep(LOCKSTEP_PIECES)


class LockstepPort:
    """The controller port of a lockstep scenario: publish the state, wait for its answer.

    Each state the controller is asked at takes exactly one force_command (or joint_commands)
    within command_wait_timeout of wall time; a rejected command, a second answer or silence
    ends the run (a verdict on an open loop would be false).
    """

    def __init__(self, core: SteppingCore, commands: CommandIntake,
                 timeout: Callable[[], float], running: Callable[[], bool]) -> None:
        self._core, self._answers, self._waiter = core, commands.answers, commands.waiter
        self._timeout, self._running = timeout, running

    def __call__(self, view: StepView) -> Optional[float]:  # noqa: D102
        self._core.publish_scenario_state(view)
        if not view.asked:
            return None
        answers, t, timeout = self._answers, view.t, self._timeout()
        if not answers.wait(timeout, lambda: not self._running()):
            raise ControllerError(f'the controller did not answer the state at t = {t:.6g} s '
                                  f'within {timeout:g} s of wall time')
        answer = answers.pop()
        if isinstance(answer, Rejected):
            raise ControllerError(
                f"the controller's answer to the state at t = {t:.6g} s was rejected "
                f'({answer.kind}): {answer.reason}; the run stops at the first rejected '
                f'command (1 rejected, {answer.kind})')
        if self._waiter is not None:
            self._waiter.poll()  # take what else arrived: an honest controller sent nothing
        if answers.pending():  # a second answer to this state came before the next
            raise ControllerError(f'the controller answered the state at t = {t:.6g} s more '
                                  'than once: each state takes exactly one force_command '
                                  '(or joint_commands) message')
        return answer


class RealtimePort:
    """The controller port of a realtime scenario: publish the state, take the latest answer.

    The plant never waits (hardware-in-the-loop timing). Every step the age of the command in
    effect is accounted (`scenario.AnswerWatch`) and published on `~/answer_age`; a rejected
    command, a controller that never answers or stops for longer than the scenario's
    `controller.answer_timeout`, or one that floods, ends the run.
    """

    def __init__(self, core: SteppingCore, commands: CommandIntake, outputs: PlantOutputs,
                 watch: AnswerWatch) -> None:
        self._core, self._answers, self._waiter = core, commands.answers, commands.waiter
        self._outputs, self.watch = outputs, watch

    def __call__(self, view: StepView) -> Optional[float]:  # noqa: D102
        self._core.publish_scenario_state(view)
        if view.final:
            return None
        if self._waiter is not None:
            self._waiter.poll()  # what arrived since the last step; never waits
        command: Optional[float] = None
        count = 0
        while self._answers.pending():  # the latest accepted answer holds
            answer = self._answers.pop()
            if isinstance(answer, Rejected):
                raise ControllerError(
                    f'a command rejected at t = {view.t:.6g} s ({answer.kind}): '
                    f'{answer.reason}; the run stops at the first rejected command (1 '
                    f'rejected, {answer.kind})')
            if answer is not None:
                command, count = answer, count + 1
        failure = self.watch.observe(view.k, count)
        self._outputs.publish(ANSWER_AGE, cdr.float64(self.watch.ages[-1]),
                              self._core.grid.stamp_ns(view.k))
        if failure is not None:
            raise ControllerError(failure)
        return command


class ScenarioLoop(PlantLoop):
    """Play the scenario against the controller on joint_states/force_command, then stop.

    A pacer around the scenario stepper (`scenario.ScenarioStepper`, the same per-step protocol
    as the in-process runner). Lockstep timing (the default): each controller period the plant
    publishes what the sensors deliver and waits for one force_command (`LockstepPort`).
    Realtime timing (`controller.timing: realtime`): the steps start on the wall clock, one a
    step_size, each timed on `~/timing`; the plant never waits and holds the latest answer
    (`RealtimePort`). `ground_truth/joint_states`, `actuator/command` and `actuator/force`
    carry the exact state and the forces.
    """

    def __init__(self, *args: Any, scenario: Scenario, logger: Any) -> None:
        super().__init__(*args)
        self._scenario, self._logger = scenario, logger
        #: Realtime timing: the age of every step's command in effect (None in lockstep).
        self.answers: Optional[AnswerWatch] = None
        #: The wall time the scenario took [s] (NaN until it is done).
        self.wall_time = math.nan

    def run(self) -> None:  # noqa: D102
        sc, core, outputs = self._scenario, self.core, self.outputs
        assert core.plant is not None
        if not self._controller_connected():
            return
        realtime = sc.controller_timing == 'realtime'
        port: ControllerPort
        if realtime:
            self.answers = AnswerWatch(sc.step_size, sc.controller_period, sc.answer_bound)
            port = RealtimePort(core, self.commands, outputs, self.answers)
        else:
            port = LockstepPort(core, self.commands,
                                lambda: self.settings.current.command_wait_timeout, self.running)
        stepper = ScenarioStepper(core.plant, port)
        pacer = RealtimePacer(sc.step_size, window=self.window) if realtime else None
        lateness = LatenessLog(int(STATUS_WINDOW / sc.step_size))
        if pacer is not None:
            self.health.lateness = lateness
        started = time.monotonic()
        while not stepper.done:
            if not self.running():
                return
            if pacer is not None and stepper.k > 0:
                if pacer.wait():
                    self.health.overruns.add()
                lateness.add(pacer.lateness)
                outputs.publish(TIMING, cdr.float64(pacer.lateness),
                                core.grid.stamp_ns(stepper.k))
            self.requests.serve()
            self.housekeeping(spread=pacer is not None)
            record = stepper.step()
            if record.failure is not None:
                if self.running():
                    self.fatal = record.failure
                return
            if not record.view.final:
                outputs.forces(core.grid.stamp_ns(record.view.k), record.command,
                               record.applied)
                self.health.stats['steps'] += 1
        wall = self.wall_time = max(time.monotonic() - started, 1e-9)
        self._logger.info(f'scenario {sc.name} done: {sc.duration:g} s simulated in '
                          f'{wall:.2f} s of wall time ({sc.duration / wall:.2f}x real time)')
        self.done = True

    def _controller_connected(self) -> bool:
        """Wait for a controller matched on joint_states and a command topic before state 0."""
        deadline = time.monotonic() + CONTROLLER_DISCOVERY
        states = self.outputs.publishers[JOINT_STATES]
        commands = self.commands.subscription_name(FORCE_COMMAND)
        while self.running() and time.monotonic() < deadline:
            if states.get_subscription_count() > 0 and self.commands.matched_publishers():
                time.sleep(DISCOVERY_SETTLE)  # the other side of the match completes later
                return True
            time.sleep(HOUSEKEEPING_PERIOD)
        if self.running():
            self.fatal = (f'no controller subscribed to {states.topic_name} and publishing '
                          f'{commands} within {CONTROLLER_DISCOVERY:g} s')
        return False


def other_clock(node: Any, timeout: float, running: Callable[[], bool]) -> Optional[str]:
    """Why this lockstep plant must not start: another /clock on the domain, or None.

    A second lockstep clock would make simulated time jump back.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and running():
        if node.count_publishers(CLOCK.name) > 1:
            others = [f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                      for i in node.get_publishers_info_by_topic(CLOCK.name)
                      if not (i.node_name == node.get_name()
                              and i.node_namespace == node.get_namespace())
                      and 'UNKNOWN' not in i.node_name]
            domain = os.environ.get('ROS_DOMAIN_ID', '0')
            return (f'another node publishes /clock on ROS_DOMAIN_ID {domain} '
                    f'({", ".join(others) or "not yet named"}): a second lockstep clock '
                    'would make simulated time jump back; use another ROS_DOMAIN_ID or '
                    'time_mode:=realtime')
        time.sleep(HOUSEKEEPING_PERIOD)
    return None
