"""sim_node: the friction oscillator as a real-time ROS 2 plant (node `friction_oscillator`).

Subscriptions: base_velocity (std_msgs/Float64, m/s), force_command (std_msgs/Float64, N),
joint_commands (sensor_msgs/JointState: the effort of joint_name, as ros2_control's topic-based
hardware interface writes it).
Publications (simulation stamps): joint_states (sensor_msgs/JointState: position x [m],
velocity x' [m/s], effort friction [N]; what the sensors measure with realism),
ground_truth/joint_states (the exact state), friction (geometry_msgs/WrenchStamped, force.x [N]),
stick (std_msgs/Bool), events (sensor_msgs/JointState, one per transition: name = ['stick'] or
['slip'], position = [x], velocity = [x'], effort = [friction], stamp = transition time),
/diagnostics (~1 Hz, diagnostic_updater's convention), /clock in lockstep mode, and with
realism or a scenario actuator/command and actuator/force (WrenchStamped, force.x [N]), and
with the lugre law bristle_deflection (std_msgs/Float64, the mean bristle deflection z [m]).
Services: ~/reset (Trigger), ~/pause (SetBool), ~/step (Trigger).

The loop runs in its own thread on a steady clock (`pacing`); the executor thread only receives
commands, parameters and service calls and hands them over. No physics here:
`friction_osc_ros.dynamics`.
"""
import datetime
import math
import os
import threading
import time
from typing import Any, Optional

from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from .. import __version__
from ..analysis.cycles import CycleTracker
from ..dynamics import continue_engine, Event, HybridEngine, make_engine
from ..wire import cdr
from . import messages, msgdefs, parameters
from .pacing import CommandQueue, RealtimePacer, RecentCounter, RequestQueue, StepGrid
from .qos import clock_qos, topic_qos
from .recorder import McapRecorder, parameters_metadata
from .waitset import LoopThreadGroup, SubscriptionWaiter, WaitingCommandQueue

#: How long a service call waits for the loop thread [s].
REQUEST_TIMEOUT = 5.0
#: Throttle period of repeated warnings [s].
WARN_PERIOD = 2.0
#: Wall time between diagnostics [s] (published from the loop, on the steady clock, so that a
#: paused lockstep plant or a use_sim_time plant still reports).
DIAGNOSTICS_PERIOD = 1.0
#: While paused or halted, the unchanged state (and /clock) is republished this often [s].
HEARTBEAT_PERIOD = 0.1
#: Longest uninterrupted wait of the loop [s] (requests, heartbeats and diagnostics go on).
HOUSEKEEPING_PERIOD = 0.05
#: Work budget of one step, in engine pieces (an integration step or a scan piece costs
#: ~10-50 us): realtime gets about half of its period, lockstep this many per loop turn.
PIECE_COST = 50e-6
MIN_REALTIME_PIECES = 8
LOCKSTEP_PIECES = 200
#: Scenario mode: how long the plant waits for a controller to connect [s] (wall time), and how
#: long after the match it waits before state 0 (the other side of a reliable match).
CONTROLLER_DISCOVERY = 30.0
DISCOVERY_SETTLE = 0.5


class StartupError(Exception):
    """A bad start-up configuration: one line naming the parameter and the reason."""


class FrictionOscillatorNode(Node):
    """The plant: a thin adapter from ROS interfaces to a steppable engine."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('friction_oscillator', **kwargs)
        for spec in parameters.SPECS:
            self.declare_parameter(spec.name, spec.default, spec.descriptor())
        values = self._read_values()
        self._scenario: Optional[Any] = None  # a testing.Scenario in scenario mode
        if values['scenario']:
            values = self._scenario_values(values)
        reason = parameters.check(values)
        if reason is not None:
            raise StartupError(f'invalid parameters: {reason}')
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._parameters_changed)
        self._settings = s = parameters.settings(values)
        self._settings_lock = threading.Lock()
        self._pending: Optional[Any] = None

        qos = topic_qos()
        self._lockstep = s.time_mode == 'lockstep'
        self._name = self.get_fully_qualified_name()
        self._pub_joint = self.create_publisher(messages.JointState, 'joint_states', qos)
        self._pub_friction = self.create_publisher(messages.WrenchStamped, 'friction', qos)
        self._pub_stick = self.create_publisher(messages.Bool, 'stick', qos)
        self._pub_events = self.create_publisher(messages.JointState, 'events', qos)
        self._pub_diag = self.create_publisher(messages.DiagnosticArray, '/diagnostics', qos)
        self._pub_clock = (self.create_publisher(messages.Clock, '/clock', clock_qos())
                           if self._lockstep else None)
        # The exact state and the forces (the sensor and actuator models in between).
        self._pub_truth = self.create_publisher(messages.JointState, 'ground_truth/joint_states',
                                                qos)
        self._pub_command = self.create_publisher(messages.WrenchStamped, 'actuator/command', qos)
        self._pub_actuator = self.create_publisher(messages.WrenchStamped, 'actuator/force', qos)
        self._pub_bristle = self.create_publisher(Float64, 'bristle_deflection', qos)
        # Each publisher's topic name and rcl handle, looked up once (both are rclpy calls).
        self._sinks = {publisher: (publisher.topic_name, publisher.handle)
                       for publisher, _ in self._published()}
        self._closing = False
        lost = SubscriptionEventCallbacks(message_lost=self._on_message_lost)
        self._sub_base = self.create_subscription(Float64, 'base_velocity',
                                                  self._on_base_velocity, qos,
                                                  event_callbacks=lost)
        # The loop thread takes the controller's commands itself (waitset.py): it waits on
        # them in wait_for_command lockstep and polls them at every realtime tick (no executor
        # pass and no GIL hand-over per command: bench_node's latency and CPU rows). Such
        # subscriptions have no QoS event handlers (with Fast DDS they wake the executor on
        # every message). In free-running lockstep they are ordinary callbacks.
        loop_takes = s.wait_for_command or not self._lockstep
        waiter = SubscriptionWaiter(self.context) if loop_takes else None
        commands = LoopThreadGroup() if waiter is not None else None
        command_events = (lost if waiter is None
                          else SubscriptionEventCallbacks(use_default_callbacks=False))
        # force_command arrives as its CDR bytes (raw): decoded once here and recorded as
        # received, with no message object and no second serialisation in the writer.
        self._sub_force = self.create_subscription(Float64, 'force_command', self._on_force_cdr,
                                                   qos, event_callbacks=command_events,
                                                   callback_group=commands, raw=True)
        # ros2_control's topic-based hardware interface (JointStateTopicSystem) commands the
        # joint's effort as a JointState: the same command path as force_command.
        self._sub_joint_commands = self.create_subscription(
            messages.JointState, 'joint_commands', self._on_joint_commands, qos,
            event_callbacks=command_events, callback_group=commands)
        # Their topic names, looked up once (rclpy asks rcl at every `topic_name`).
        self._topics = {subscription: subscription.topic_name for subscription in
                        (self._sub_base, self._sub_force, self._sub_joint_commands)}
        self.create_service(Trigger, '~/reset', self._srv_reset)
        self.create_service(SetBool, '~/pause', self._srv_pause)
        self.create_service(Trigger, '~/step', self._srv_step)

        # Shared between the executor thread (writers) and the loop thread (reader).
        self._command_lock = threading.Lock()
        self._base_velocity = s.base_velocity
        self._force = 0.0
        self._force_time = 0.0
        self._answers: CommandQueue[Optional[float]] = CommandQueue()  # wait_for_command
        self._waiter = waiter  # realtime: polled at every tick; wait_for_command: waited on
        if waiter is not None:
            waiter.add(self._sub_force)
            waiter.add(self._sub_joint_commands)
            if s.wait_for_command:
                self._answers = WaitingCommandQueue(waiter)
        self._requests = RequestQueue(self._answers.wake)
        self._paused = s.start_paused
        self._running = True
        #: Why the plant stopped advancing (the engine failed), or None.
        self.halted: Optional[str] = None
        #: A reason the node must exit (found by the loop thread), or None; the runner checks it.
        self.fatal: Optional[str] = None
        self.stats = {'steps': 0, 'rejected_commands': 0, 'lost_commands': 0,
                      'command_waits': 0, 'ignored_joint_commands': 0}
        self._overruns = RecentCounter()
        self._engine_errors = RecentCounter()
        self._lagging = RecentCounter()
        self._wait_timeouts = RecentCounter()
        self._last_warning: dict[str, float] = {}
        self._recording_error_reported = False

        self._grid = StepGrid(s.step_size)
        self._in_step = False  # a lockstep step stopped by its work budget, to be continued
        self._step_inputs = (s.base_velocity, 0.0)
        self._step_events: list[Event] = []
        self._pacer: Optional[RealtimePacer] = None
        self._engine = self._new_engine(s, s.initial_position, s.initial_velocity, 0.0)
        self._realism = self._load_realism(s) if s.realism and self._scenario is None else None
        self._new_realism()
        self._tracker = CycleTracker(self._engine.params)
        self._origin_ns = 0 if self._lockstep else self.get_clock().now().nanoseconds
        self._recorder = self._open_recorder(s) if s.record else None
        self._foxglove = self._open_foxglove(s) if s.foxglove_port else None
        self._diag_window = (time.monotonic(), 0, 0.0)
        self._next_diagnostics = time.monotonic() + DIAGNOSTICS_PERIOD
        self._next_heartbeat = 0.0
        self._loop = threading.Thread(target=self._run, name='plant-loop', daemon=True)
        self.get_logger().info(
            f'{s.time_mode} plant, {s.engine} engine, {s.friction_law} friction'
            + (f', {s.rate:g} Hz' if not self._lockstep else f', step {s.step_size:g} s')
            + (f', recording to {self._recorder.path}' if self._recorder else '')
            + (f', Foxglove on ws://{s.foxglove_address}:{self._foxglove.port}'
               if self._foxglove else ''))
        self._loop.start()

    # ------------------------------------------------------------------ parameters
    def _scenario_values(self, values: dict[str, Any]) -> dict[str, Any]:
        """The parameters a scenario sets: its plant, lockstep, one command per period."""
        from ..testing.scenario import Scenario, ScenarioError
        try:
            self._scenario = sc = Scenario.load(values['scenario'])
        except ScenarioError as error:
            raise StartupError(str(error)) from None
        return dict(values, **sc.params.as_dict(), initial_position=sc.initial_position,
                    initial_velocity=sc.initial_velocity, engine=sc.engine,
                    step_size=sc.step_size, time_mode='lockstep', wait_for_command=True,
                    command_timeout=0.0, start_paused=False,
                    max_base_velocity=max(values['max_base_velocity'],
                                          abs(sc.params.base_velocity)))

    def _load_realism(self, s: Any) -> Any:
        """The realism file's sensors and actuator (a testing.scenario.Realism)."""
        from ..testing.scenario import load_realism, ScenarioError
        try:
            return load_realism(s.realism)
        except ScenarioError as error:
            raise StartupError(f'parameter `realism`: {error}') from None

    def _new_realism(self) -> None:
        """Fresh sensor and actuator models (start, reset): the same seed, the same noise."""
        from ..realism import Actuator, StateSensors
        self._sensors: Optional[StateSensors] = None
        self._actuator: Optional[Actuator] = None
        self._last_measured: Optional[bytes] = None
        self._state_sent = True
        r = self._realism
        if r is None:
            return
        seed = r.seed if self._settings.seed < 0 else self._settings.seed
        self._sensors = StateSensors(r.sensors, seed)
        self._actuator = Actuator(r.actuator)

    def _read_values(self) -> dict[str, Any]:
        return {spec.name: self.get_parameter(spec.name).value for spec in parameters.SPECS}

    def _check_parameters(self, changed: list) -> SetParametersResult:
        values = self._read_values()
        values.update({p.name: p.value for p in changed})
        reason = parameters.check(values)
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _parameters_changed(self, changed: list) -> None:
        with self._settings_lock:  # the loop takes it under the same lock: no update is lost
            self._pending = parameters.settings(self._read_values())

    # ------------------------------------------------------------------ commands
    def _accept(self, value: float, limit: float, what: str) -> bool:
        if math.isfinite(value) and abs(value) <= limit:
            return True
        self.stats['rejected_commands'] += 1
        self._warn(what, f'rejected {what} command {value!r}: must be finite and within '
                         f'+-{limit:g}')
        return False

    def _on_base_velocity(self, msg: Float64) -> None:
        self._record(self._topics[self._sub_base], msg)
        if self._accept(msg.data, self._settings.max_base_velocity, 'base_velocity'):
            with self._command_lock:
                self._base_velocity = float(msg.data)

    def _on_force(self, msg: Float64) -> None:
        """A force_command message object (from Foxglove): the path of the subscription's bytes."""
        self._on_force_cdr(cdr.float64(msg.data))

    def _on_force_cdr(self, data: bytes) -> None:
        """force_command as its CDR bytes (the subscription is raw).

        Little-endian plain CDR (what Fast DDS sends) is decoded here and recorded as
        received; any other encoding is decoded by rclpy and recorded re-encoded, so that the
        log holds one layout. Bytes that are no std_msgs/Float64 (a raw publisher can send
        any) are rejected, not recorded; they still answer a waiting state.
        """
        value = cdr.float64_value(data)
        if value is None:
            try:
                value = deserialize_message(data, Float64).data
            except Exception as error:  # rclpy raises its RMWError
                self._reject_command('force_command', f'rejected a force_command of {len(data)} '
                                                      f'bytes that is not a std_msgs/Float64 '
                                                      f'({error})')
                return
            data = cdr.float64(value)
        self._record(self._topics[self._sub_force], data)
        self._command(value, 'force_command')

    def _on_joint_commands(self, msg: Any) -> None:
        """A JointState command: the effort of our joint is the force [N].

        Messages for other joints only are ignored (and counted); position or velocity commands
        for our joint are rejected: the plant is force-controlled.
        """
        self._record(self._topics[self._sub_joint_commands], msg)
        name = self._settings.joint_name
        if name not in msg.name:
            self.stats['ignored_joint_commands'] += 1
            return
        i = list(msg.name).index(name)
        reason = None
        if len(msg.position) > i or len(msg.velocity) > i:
            reason = ('carries a position or velocity command: the plant is force-controlled '
                      '(command the effort interface)')
        elif len(msg.effort) <= i:
            reason = 'has no effort for the joint'
        if reason is not None:
            self._reject_command('joint_commands',
                                 f'rejected joint_commands for {name!r}: it {reason}')
            return
        self._command(msg.effort[i], 'joint_commands')

    def _reject_command(self, what: str, text: str) -> None:
        """Count and warn of a command that carries no usable force.

        In wait_for_command it still answers the state (the force is kept).
        """
        self.stats['rejected_commands'] += 1
        self._warn(what, text)
        if self._settings.wait_for_command:
            self._answers.put(None)

    def _command(self, value: float, what: str) -> None:
        """A force command from either topic: limits, counting, the lockstep handshake."""
        accepted = self._accept(value, self._settings.max_force, what)
        if self._settings.wait_for_command:
            # Each command answers one state, in order (a rejected one keeps the force).
            self._answers.put(float(value) if accepted else None)
        elif accepted:
            with self._command_lock:
                self._force, self._force_time = float(value), self._engine.t

    def _on_message_lost(self, info: Any) -> None:
        self.stats['lost_commands'] += info.total_count_change
        self._warn('lost', f'DDS reported {info.total_count_change} lost command(s)')

    # ------------------------------------------------------------------ services
    def _srv_reset(self, request: Trigger.Request, response: Trigger.Response):
        response.success, response.message = self._requests.submit(self._reset,
                                                                   REQUEST_TIMEOUT)
        return response

    def _srv_pause(self, request: SetBool.Request, response: SetBool.Response):
        def action() -> tuple[bool, str]:
            self._paused = bool(request.data)
            self._resync()
            return True, 'paused' if self._paused else 'running'

        response.success, response.message = self._requests.submit(action, REQUEST_TIMEOUT)
        return response

    def _srv_step(self, request: Trigger.Request, response: Trigger.Response):
        def action() -> tuple[bool, str]:
            if not self._paused:
                return False, 'not paused: ~/step advances a paused plant (see ~/pause)'
            if self.halted:
                return False, f'halted: {self.halted} (call ~/reset)'
            if self._lockstep:
                while not self._step_lockstep() and not self.halted:
                    pass  # a step over the loop's work budget: finish it here
            else:
                self._step_by(self._settings.step_size)
            if self.halted:
                return False, f'halted: {self.halted} (call ~/reset)'
            return True, f't = {self._engine.t:.9f} s'

        response.success, response.message = self._requests.submit(action, REQUEST_TIMEOUT)
        return response

    def _reset(self) -> tuple[bool, str]:
        s = self._settings
        self._engine = self._new_engine(s, s.initial_position, s.initial_velocity, 0.0)
        self._tracker.reset(self._engine.params)
        self._answers.clear()
        with self._command_lock:
            self._base_velocity, self._force, self._force_time = s.base_velocity, 0.0, 0.0
        self._grid.index, self._in_step, self.halted = 0, False, None
        self._new_realism()
        if not self._lockstep:
            self._origin_ns = self.get_clock().now().nanoseconds
        self._resync()
        self._publish_state([], self._engine.friction)
        return True, 'reset to the initial state at t = 0'

    # ------------------------------------------------------------------ the loop
    def _new_engine(self, s: Any, x: float, v: float, t: float) -> HybridEngine:
        return make_engine(parameters.physics(parameters.settings_values(s)), x, v,
                           method=s.engine, t0=t)

    def _resync(self) -> None:
        if self._pacer is not None:
            self._pacer.resync()

    def _run(self) -> None:
        try:
            if self._lockstep and self._settings.clock_check_timeout > 0 \
                    and not self._single_clock():
                return
            if self._scenario is not None:
                self._run_scenario()
                return
            self._publish_state([], self._engine.friction)
            if self._lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
        except Exception as error:  # the loop must never die silently
            if not self._running or not self.context.ok():
                return  # shutting down (SIGINT/SIGTERM): publishers are already gone
            self.get_logger().fatal(f'plant loop stopped: {error!r}')
            self.fatal = f'plant loop stopped: {error!r}'
        finally:
            if self._waiter is not None:
                self._waiter.close()  # before the node's subscriptions are destroyed

    # ------------------------------------------------------------------ scenario mode
    def _run_scenario(self) -> None:
        """Play the scenario against the controller on joint_states/force_command, then stop.

        Each controller period the plant publishes what the sensors deliver and waits for one
        force_command (at most command_wait_timeout of wall time: a controller that does not
        answer ends the run); the actuator shapes it; `ground_truth/joint_states`,
        `actuator/command` and `actuator/force` carry the exact state and the forces.
        """
        from ..testing.run import ScenarioPlant
        sc = self._scenario
        assert sc is not None
        seed = sc.seed if self._settings.seed < 0 else self._settings.seed
        plant = ScenarioPlant(sc, seed)
        if not self._controller_connected():
            return
        every, dt, command, steps = sc.steps_per_command, sc.step_size, 0.0, sc.steps
        events: list[Event] = []
        started = time.monotonic()
        for k in range(steps + 1):
            if not self._running:
                return
            self._requests.serve()
            self._housekeeping()
            t = k * dt
            self._engine, self._grid.index = plant.engine, k
            ns = self._grid.stamp_ns(k)
            measured = plant.measure(t)
            self._publish_scenario_state(ns, events, measured)
            if k == steps:
                break
            if k % every == 0 and measured is not None:
                timeout = self._settings.command_wait_timeout
                if not self._answers.wait(timeout, lambda: not self._running):
                    if self._running:
                        self.fatal = (f'the controller did not answer the state at t = {t:.6g} s '
                                      f'within {timeout:g} s of wall time')
                    return
                answer = self._answers.pop()
                if answer is not None:
                    command = answer
            applied = plant.actuator.apply(t, dt, command)
            self._publish_forces(ns, command, applied)
            events, failure = plant.advance(t, (k + 1) * dt, applied)  # as run_scenario
            self.stats['steps'] += 1
            if failure is not None:
                self.fatal = f'the plant failed at t = {t:.6g} s: {failure}'
                return
        wall = max(time.monotonic() - started, 1e-9)
        self.get_logger().info(f'scenario {sc.name} done: {sc.duration:g} s simulated in '
                               f'{wall:.2f} s of wall time ({sc.duration / wall:.2f}x real time)')
        self.done = True

    def _controller_connected(self) -> bool:
        """Wait for a controller on joint_states and force_command before state 0."""
        deadline = time.monotonic() + CONTROLLER_DISCOVERY
        while self._running and time.monotonic() < deadline:
            if self._pub_joint.get_subscription_count() > 0 and self.count_publishers(
                    self._sub_force.topic_name) > 0:
                time.sleep(DISCOVERY_SETTLE)  # the other side of the match completes later
                return True
            time.sleep(HOUSEKEEPING_PERIOD)
        if self._running:
            self.fatal = (f'no controller subscribed to {self._pub_joint.topic_name} and '
                          f'publishing {self._sub_force.topic_name} within '
                          f'{CONTROLLER_DISCOVERY:g} s')
        return False

    def _publish_scenario_state(self, ns: int, events: list[Event],
                                measured: Optional[tuple[float, float]]) -> None:
        engine, name = self._engine, self._settings.joint_name
        friction = engine.friction
        self._publish(self._pub_clock, cdr.clock(ns), ns)
        for event in events:
            event_ns = self._stamp_ns(event.t)
            self._publish(self._pub_events, cdr.joint_state(
                event_ns, event.kind, event.x, event.v, friction, frame_id=name), event_ns)
        self._publish(self._pub_truth, cdr.joint_state(ns, name, engine.x, engine.v,
                                                            friction), ns)
        if measured is not None:
            x, v = measured
            self._publish(self._pub_joint, cdr.joint_state(ns, name, x, v, friction), ns)
        self._publish(self._pub_friction, cdr.wrench_x(ns, name, friction), ns)
        self._publish(self._pub_stick, cdr.boolean(engine.stick), ns)
        if engine.bristle is not None:
            self._publish(self._pub_bristle, cdr.float64(engine.bristle), ns)

    def _publish_forces(self, ns: int, command: float, applied: float) -> None:
        name = self._settings.joint_name
        self._publish(self._pub_command, cdr.wrench_x(ns, name, command), ns)
        self._publish(self._pub_actuator, cdr.wrench_x(ns, name, applied), ns)

    def _single_clock(self) -> bool:
        """Refuse to be a second lockstep /clock on this domain (sim time would jump back)."""
        deadline = time.monotonic() + self._settings.clock_check_timeout
        while time.monotonic() < deadline and self._running:
            others = [f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                      for i in self.get_publishers_info_by_topic('/clock')
                      if not (i.node_name == self.get_name()
                              and i.node_namespace == self.get_namespace())
                      and 'UNKNOWN' not in i.node_name]
            if self.count_publishers('/clock') > 1:
                domain = os.environ.get('ROS_DOMAIN_ID', '0')
                self.fatal = (f'another node publishes /clock on ROS_DOMAIN_ID {domain} '
                              f'({", ".join(others) or "not yet named"}): a second lockstep clock '
                              'would make simulated time jump back; use another '
                              'ROS_DOMAIN_ID or time_mode:=realtime')
                self.get_logger().fatal(self.fatal)
                return False
            time.sleep(HOUSEKEEPING_PERIOD)
        return True

    def _run_realtime(self) -> None:
        s = self._settings
        self._pacer = RealtimePacer(1.0 / s.rate)
        budget = max(MIN_REALTIME_PIECES, int(0.5 / (s.rate * PIECE_COST)))
        while self._running:
            if self._pacer.wait():
                self._overruns.add()
            if self._waiter is not None:  # (always, in realtime)
                self._waiter.poll()  # the commands that arrived during the wait
            self._requests.serve()  # before reading the elapsed time: reset/resume resync it
            elapsed = self._pacer.elapsed()
            self._housekeeping()
            if self._paused or self.halted:
                continue
            self._step_by(elapsed * self._settings.real_time_factor, budget)

    def _run_lockstep(self) -> None:
        wait_started: Optional[float] = None
        while self._running:
            self._requests.serve()
            self._housekeeping()
            if self._paused or self.halted:
                self._answers.idle(HOUSEKEEPING_PERIOD)  # not a busy loop with answers queued
                continue
            if self._settings.wait_for_command and not self._in_step and self._state_sent:
                # PX4-style lockstep: hold until a command answers the state last published.
                if wait_started is None:
                    wait_started = time.monotonic()
                    self.stats['command_waits'] += 1
                timeout = self._settings.command_wait_timeout
                remaining = wait_started + timeout - time.monotonic()
                if remaining > 0 and not self._answers.wait(
                        min(remaining, HOUSEKEEPING_PERIOD),
                        lambda: self._requests.pending() or not self._running):
                    continue
                if remaining <= 0:
                    self._wait_timeouts.add()
                wait_started = None
            # Free-running, the executor thread still gets the GIL: CPython hands it over
            # to a waiting thread within its switch interval (5 ms).
            self._step_lockstep()

    def _inputs(self, dt: float) -> tuple[float, float]:
        """Base velocity and force for the step of `dt` s that starts now (consumes an answer).

        With realism, the force is what the actuator model makes of the command.
        """
        base_velocity, command = self._command_now()
        if self._actuator is None:
            return base_velocity, command
        applied = self._actuator.apply(self._engine.t, dt, command)
        ns = self._state_stamp_ns()
        self._publish_forces(ns, command, applied)
        return base_velocity, applied

    def _command_now(self) -> tuple[float, float]:
        engine, s = self._engine, self._settings
        answer = self._answers.pop() if s.wait_for_command else None
        with self._command_lock:
            if answer is not None:
                self._force, self._force_time = answer, engine.t
            force = self._force
            if s.command_timeout > 0 and engine.t - self._force_time > s.command_timeout:
                force = 0.0
            return self._base_velocity, force

    def _step_lockstep(self) -> bool:
        """Advance to the next point k * step_size of the grid; False if the budget ran out."""
        if not self._in_step:
            self._apply_pending_settings()
            self._step_inputs = self._inputs(self._grid.step_ns * 1e-9)
            self._in_step = True
        if not self._advance(self._grid.time_of(self._grid.index + 1), LOCKSTEP_PIECES):
            return False
        self._in_step = False
        return True

    def _step_by(self, dt: float, budget: Optional[int] = None) -> bool:
        """Realtime step of `dt` simulated seconds; the remainder is dropped if over budget."""
        self._apply_pending_settings()
        self._step_inputs = self._inputs(dt)
        complete = self._advance(self._engine.t + dt, budget)
        if not complete and not self.halted:
            self._lagging.add()
            self._warn('lag', 'the engine cannot keep up with real time: simulated time '
                              'falls behind (see /diagnostics)')
            self._finish_step(self._step_events)
        return True

    def _advance(self, target: float, budget: Optional[int]) -> bool:
        """Advance the engine; publish when the target is reached. False if not reached."""
        base_velocity, force = self._step_inputs
        engine = self._engine
        try:
            advance = engine.advance_to(target, base_velocity=base_velocity,
                                        external_force=force, max_pieces=budget,
                                        samples=False)  # the state and the events only
        except ValueError as error:  # a target the engine refuses: never retried
            self._halt(f'step to t = {target!r} s refused: {error}')
            return False
        self._step_events += advance.events
        if advance.status == 'failed':
            self._halt(advance.message)
            return False
        if advance.status == 'budget':
            return False
        self._finish_step(self._step_events)
        return True

    def _finish_step(self, events: list[Event]) -> None:
        engine = self._engine
        if self._lockstep:
            self._grid.index += 1  # the state is at the next grid point: stamped there
        self._step_events = []
        self.stats['steps'] += 1
        friction = engine.friction
        base_velocity, force = self._step_inputs
        self._tracker.update(engine.t, engine.x, engine.v, friction, events, base_velocity,
                             force)
        self._publish_state(events, friction)

    def _halt(self, reason: str) -> None:
        """The engine failed: hold the last good state, report it, wait for ~/reset."""
        self._engine_errors.add()
        self._step_events, self._in_step = [], False
        self.halted = reason
        self.get_logger().error(f'plant halted at t = {self._engine.t:.9g} s: {reason}; '
                                'the state is held; call ~/reset')

    def _apply_pending_settings(self) -> None:
        if self._pending is None:  # every step: no lock unless a change waits (read next step)
            return
        with self._settings_lock:
            pending, self._pending = self._pending, None
        if pending is None:
            return
        old, self._settings = self._settings, pending
        physics_changed = any(getattr(old, n) != getattr(pending, n)
                              for n in parameters.PHYSICS_FIELDS)
        if old.base_velocity != pending.base_velocity:
            with self._command_lock:
                self._base_velocity = pending.base_velocity
        if physics_changed:
            self._engine = continue_engine(
                self._engine, parameters.physics(parameters.settings_values(pending)),
                pending.engine)
            self._tracker.reset(self._engine.params)

    # ------------------------------------------------------------------ output
    def _stamp_ns(self, t: float) -> int:
        return self._origin_ns + round(t * 1e9)

    def _state_stamp_ns(self) -> int:
        """Stamp of the current state: on the step grid in lockstep, from the engine else."""
        if self._lockstep:
            return self._grid.stamp_ns(self._grid.index)
        return self._stamp_ns(self._engine.t)

    def _publish_state(self, events: list[Event], friction: float,
                       record: bool = True) -> None:
        engine, name = self._engine, self._settings.joint_name
        ns = self._state_stamp_ns()
        def publish(publisher: Any, msg: Any, stamp_ns: int) -> None:
            self._publish(publisher, msg, stamp_ns, record)

        if self._pub_clock is not None:
            publish(self._pub_clock, cdr.clock(ns), ns)
        for event in events:
            event_ns = self._stamp_ns(event.t)
            publish(self._pub_events, cdr.joint_state(
                event_ns, event.kind, event.x, event.v, friction, frame_id=name), event_ns)
        truth = cdr.joint_state(ns, name, engine.x, engine.v, friction)
        publish(self._pub_truth, truth, ns)
        measured = truth if self._sensors is None else (
            self._last_measured if not record else self._measure(ns, friction))
        self._state_sent = measured is not None
        if measured is not None:  # a sensor sample that did not arrive: no message
            publish(self._pub_joint, measured, ns)
        publish(self._pub_friction, cdr.wrench_x(ns, name, friction), ns)
        publish(self._pub_stick, cdr.boolean(engine.stick), ns)
        if engine.bristle is not None:
            publish(self._pub_bristle, cdr.float64(engine.bristle), ns)

    def _measure(self, ns: int, friction: float) -> Optional[bytes]:
        """joint_states as the sensors deliver it now, or None (ScenarioPlant's rule)."""
        assert self._sensors is not None
        engine = self._engine
        sample = self._sensors.measure(engine.t, engine.x, engine.v)
        if sample is None:
            return None
        self._last_measured = cdr.joint_state(ns, self._settings.joint_name, *sample,
                                                   friction)
        return self._last_measured

    def _publish(self, publisher: Any, msg: Any, stamp_ns: int, record: bool = True) -> None:
        """Publish a message, or its CDR bytes (cdr.py), serialised once for every sink.

        The same bytes go to the log (unless `record` is false: heartbeats, the log holds each
        state once) and to Foxglove. Bytes go straight to the rcl handle: `Publisher.publish`
        enters the handle's context (a guard against a destroy from another thread) and
        type-checks on every call (2.21 against 1.13 us, bench_node); this loop thread is joined
        before the node is destroyed (`shutdown`), and publishes nothing once it is closing.
        """
        if self._closing:
            return
        recorder = self._recorder if record else None
        topic, handle = self._sinks[publisher]
        if isinstance(msg, bytes):
            data = msg
            handle.publish_raw(data)
        elif recorder is None and self._foxglove is None:
            publisher.publish(msg)
            return
        else:
            data = serialize_message(msg)  # serialised once
            handle.publish_raw(data)
        if recorder is not None:
            recorder.write(topic, data, stamp_ns)
        if self._foxglove is not None:
            self._foxglove.log(topic, data, stamp_ns)
            if publisher is self._pub_truth:  # the state's time is the plant's
                self._foxglove.time(stamp_ns)

    def _record(self, topic: str, msg: Any) -> None:
        if self._recorder is not None:
            self._recorder.write(topic, msg, self._state_stamp_ns())

    def _housekeeping(self) -> None:
        """Diagnostics every DIAGNOSTICS_PERIOD; heartbeats while paused or halted."""
        now = time.monotonic()
        if (self._paused or self.halted) and now >= self._next_heartbeat:
            # Consumers of the state (RViz, TF, controllers) must not go stale: the unchanged
            # state is republished, not recorded (the log holds each state once).
            self._next_heartbeat = now + HEARTBEAT_PERIOD
            self._publish_state([], self._engine.friction, record=False)
        if now >= self._next_diagnostics:
            self._next_diagnostics = now + DIAGNOSTICS_PERIOD
            self._publish_diagnostics()

    def _loop_status(self) -> tuple[bytes, str]:
        """Level and message of the loop, judged on the last STATUS_WINDOW seconds."""
        if self.halted:
            return messages.ERROR, f'halted: {self.halted} (call ~/reset)'
        if self._recorder is not None and self._recorder.error:
            return messages.ERROR, f'recording stopped: {self._recorder.error}'
        if self._pub_clock is not None and self.count_publishers('/clock') > 1:
            return messages.ERROR, 'another node publishes /clock: simulated time is ambiguous'
        if self._lagging.recent():
            return messages.ERROR, 'the engine cannot keep up with real time'
        recent = []
        for counter, what in ((self._overruns, 'overruns'),
                              (self._engine_errors, 'refused steps'),
                              (self._wait_timeouts, 'command wait time-outs')):
            if counter.recent():
                recent.append(f'{counter.recent()} {what}')
        if recent:
            return messages.WARN, ', '.join(recent) + ' in the last 5 s'
        return messages.OK, 'paused' if self._paused else 'running'

    def _publish_diagnostics(self) -> None:
        engine = self._engine
        now, steps, sim_t = time.monotonic(), self.stats['steps'], engine.t
        t0, steps0, sim0 = self._diag_window
        self._diag_window = (now, steps, sim_t)
        wall = max(now - t0, 1e-9)
        level, text = self._loop_status()
        loop = {'achieved_rate_hz': (steps - steps0) / wall,
                'real_time_factor': (sim_t - sim0) / wall, 'sim_time_s': sim_t,
                'paused': float(self._paused), 'halted': self.halted or '', **self.stats,
                'overruns': self._overruns.total, 'engine_errors': self._engine_errors.total,
                'lagging_steps': self._lagging.total,
                'command_wait_timeouts': self._wait_timeouts.total}
        if self._recorder is not None:
            loop['record_dropped'] = self._recorder.dropped
            loop['record_error'] = self._recorder.error or ''
            if self._recorder.error and not self._recording_error_reported:
                self._recording_error_reported = True
                self.get_logger().error(f'recording stopped: {self._recorder.error}; the '
                                        'plant keeps running, messages are counted as dropped')
        analytics = self._tracker.report(engine.x, engine.v)
        prefix = self._name.lstrip('/')
        msg = messages.diagnostics(self._state_stamp_ns(), [
            messages.status(f'{prefix}: loop', level, text, loop),
            messages.status(f'{prefix}: cycle analytics', messages.OK,
                            'periodic' if analytics.get('periodic') else 'not periodic yet',
                            analytics)])
        self._publish(self._pub_diag, msg, self._state_stamp_ns())

    def _warn(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last_warning.get(key, -math.inf) >= WARN_PERIOD:
            self._last_warning[key] = now
            self.get_logger().warning(text)

    # ------------------------------------------------------------------ recording
    def _published(self) -> list[tuple[Any, type]]:
        """Every publisher of the node with its message class."""
        publishers = [(self._pub_joint, messages.JointState),
                      (self._pub_truth, messages.JointState),
                      (self._pub_command, messages.WrenchStamped),
                      (self._pub_actuator, messages.WrenchStamped),
                      (self._pub_friction, messages.WrenchStamped),
                      (self._pub_stick, messages.Bool), (self._pub_events, messages.JointState),
                      (self._pub_diag, messages.DiagnosticArray), (self._pub_bristle, Float64)]
        if self._pub_clock is not None:
            publishers.append((self._pub_clock, messages.Clock))
        return publishers

    def _open_foxglove(self, s: Any) -> Any:
        """The Foxglove WebSocket server (foxglove_bridge.py), or a StartupError."""
        from .foxglove_bridge import FoxgloveBridge
        name = self.get_fully_qualified_name()
        try:
            return FoxgloveBridge(
                self, s.foxglove_address, s.foxglove_port,
                [(publisher.topic_name, msgdefs.type_name_of(cls))
                 for publisher, cls in self._published()],
                {f'{name}/reset': (Trigger, self._srv_reset),
                 f'{name}/pause': (SetBool, self._srv_pause),
                 f'{name}/step': (Trigger, self._srv_step)},
                {self._sub_base.topic_name: self._on_base_velocity,
                 self._sub_force.topic_name: self._on_force})
        except RuntimeError as error:
            raise StartupError(f'parameter `foxglove_port`: {error}') from None

    def _open_recorder(self, s: Any) -> McapRecorder:
        path = s.record_path or _default_bag_path()
        extra = {'package_version': __version__, 'time_mode': s.time_mode,
                 'engine': s.engine, 'time_origin_ns': str(self._origin_ns),
                 'joint_name': s.joint_name, 'node': self._name}
        realism = self._scenario or self._realism
        if realism is not None:  # the seed the random streams really use
            extra['seed'] = str(realism.seed if s.seed < 0 else s.seed)
        recorder = McapRecorder(path, {'friction_osc_ros': parameters_metadata(
            parameters.settings_values(s), parameters.units(), extra)})
        for publisher, message_class in self._published():
            recorder.add_topic(publisher.topic_name, message_class, publisher.qos_profile)
        for subscription in (self._sub_base, self._sub_force):
            recorder.add_topic(subscription.topic_name, Float64, subscription.qos_profile)
        recorder.add_topic(self._sub_joint_commands.topic_name, messages.JointState,
                           self._sub_joint_commands.qos_profile)
        return recorder

    def shutdown(self) -> None:
        """Stop the loop and finalise the recording (everything published is in it)."""
        self._running = False
        self._answers.wake()
        if self._loop.is_alive():
            self._loop.join(timeout=2.0)
        self._closing = True  # a loop that did not stop in time publishes nothing more
        if self._foxglove is not None:
            self._foxglove.close()
        if self._recorder is not None:
            self._recorder.close()
            text = f'recorded {self._recorder.recorded} messages to {self._recorder.path}'
            if self._recorder.error:
                text += (f' before the recording stopped ({self._recorder.error}; '
                         f'{self._recorder.dropped} dropped)')
            if self.context.ok():
                self.get_logger().info(text)
            else:  # after a signal the logger's rosout publisher is gone
                print(f'[friction_oscillator] {text}', flush=True)


def _default_bag_path() -> str:
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    base = os.path.join(os.getcwd(), 'bags', f'friction_oscillator_{stamp}')
    path, n = base + '.mcap', 1
    while os.path.exists(path):
        path, n = f'{base}_{n}.mcap', n + 1
    return path


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of `ros2 run friction_osc_ros sim_node`."""
    from .runner import spin
    spin(FrictionOscillatorNode, args, 'sim_node', fatal=(StartupError, ValueError, OSError))


if __name__ == '__main__':
    main()
