"""sim_node: the friction oscillator as a real-time ROS 2 plant (node `friction_oscillator`).

Subscriptions: base_velocity (std_msgs/Float64, m/s), force_command (std_msgs/Float64, N).
Publications (simulation stamps): joint_states (sensor_msgs/JointState: position x [m],
velocity x' [m/s], effort friction [N]), friction (geometry_msgs/WrenchStamped, force.x [N]),
stick (std_msgs/Bool), events (sensor_msgs/JointState, one per transition: name = ['stick'] or
['slip'], position = [x], velocity = [x'], effort = [friction], stamp = transition time),
diagnostics (~1 Hz), /clock in lockstep mode.
Services: ~/reset (Trigger), ~/pause (SetBool), ~/step (Trigger).

The loop runs in its own thread on a steady clock; the executor thread only receives commands,
parameters and service calls and hands them over. No physics here: `friction_osc_ros.dynamics`.
"""
import collections
from dataclasses import dataclass
import datetime
import math
import os
import queue
import threading
import time
from typing import Any, Callable, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64
from std_srvs.srv import SetBool, Trigger

from .. import __version__
from ..analysis.cycles import CycleTracker
from ..dynamics import Event, HybridEngine, make_engine
from . import parameters
from .qos import clock_qos, topic_qos
from .recorder import McapRecorder, parameters_metadata
from .runner import spin

#: Largest wall-time gap integrated in one realtime step; longer stalls are cut (and counted).
MAX_CATCH_UP = 0.25
#: Free-running lockstep yields the GIL every this many steps (~10 ms; a yield costs ~0.2 ms).
YIELD_EVERY = 100
#: How long a service call waits for the loop thread.
REQUEST_TIMEOUT = 5.0
#: Throttle period of repeated warnings.
WARN_PERIOD = 2.0


@dataclass(frozen=True)
class Settings:
    """A validated snapshot of every parameter, swapped into the loop as a whole."""

    values: dict

    def __getattr__(self, name: str) -> Any:
        try:
            return self.values[name]
        except KeyError:
            raise AttributeError(name) from None


def nanoseconds_to_time(ns: int) -> Time:
    """builtin_interfaces/Time of `ns` nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class FrictionOscillatorNode(Node):
    """The plant: a thin adapter from ROS interfaces to a steppable engine."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('friction_oscillator', **kwargs)
        for spec in parameters.SPECS:
            self.declare_parameter(spec.name, spec.default, spec.descriptor())
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._parameters_changed)
        self._settings = self._read_settings()
        self._pending: Optional[Settings] = None
        s = self._settings

        qos = topic_qos()
        self._lockstep = s.time_mode == 'lockstep'
        self._pub_joint = self.create_publisher(JointState, 'joint_states', qos)
        self._pub_friction = self.create_publisher(WrenchStamped, 'friction', qos)
        self._pub_stick = self.create_publisher(Bool, 'stick', qos)
        self._pub_events = self.create_publisher(JointState, 'events', qos)
        self._pub_diag = self.create_publisher(DiagnosticArray, 'diagnostics', qos)
        self._pub_clock = (self.create_publisher(Clock, '/clock', clock_qos())
                           if self._lockstep else None)
        self._sub_base = self.create_subscription(Float64, 'base_velocity',
                                                  self._on_base_velocity, qos)
        self._sub_force = self.create_subscription(Float64, 'force_command', self._on_force,
                                                   qos)
        self.create_service(Trigger, '~/reset', self._srv_reset)
        self.create_service(SetBool, '~/pause', self._srv_pause)
        self.create_service(Trigger, '~/step', self._srv_step)

        # Shared between the executor thread (writers) and the loop thread (reader).
        self._command_lock = threading.Condition()
        self._base_velocity = s.base_velocity
        self._force = 0.0
        self._force_time = 0.0
        self._answers: collections.deque = collections.deque()  # wait_for_command: FIFO
        self._requests: queue.SimpleQueue = queue.SimpleQueue()
        self._paused = s.start_paused
        self._running = True
        self.stats = {'steps': 0, 'overruns': 0, 'rejected_commands': 0, 'command_waits': 0,
                      'command_wait_timeouts': 0, 'engine_errors': 0}
        self._last_warning: dict[str, float] = {}

        self._engine = self._new_engine(s, s.initial_position, s.initial_velocity, 0.0)
        self._tracker = CycleTracker(self._engine.params)
        self._origin_ns = 0 if self._lockstep else self.get_clock().now().nanoseconds
        self._recorder = self._open_recorder(s) if s.record else None
        self._diag_window = (time.monotonic(), 0, 0.0)
        self.create_timer(1.0, self._publish_diagnostics)
        self._loop = threading.Thread(target=self._run, name='plant-loop', daemon=True)
        self.get_logger().info(
            f'{s.time_mode} plant, {s.engine} engine, {s.friction_law} friction'
            + (f', {s.rate:g} Hz' if not self._lockstep else f', step {s.step_size:g} s')
            + (f', recording to {self._recorder.path}' if self._recorder else ''))
        self._loop.start()

    # ------------------------------------------------------------------ parameters
    def _read_settings(self) -> Settings:
        return Settings({spec.name: self.get_parameter(spec.name).value
                         for spec in parameters.SPECS})

    def _check_parameters(self, changed: list) -> SetParametersResult:
        values = dict(self._read_settings().values)
        values.update({p.name: p.value for p in changed})
        reason = parameters.check(values)
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _parameters_changed(self, changed: list) -> None:
        self._pending = self._read_settings()  # applied by the loop at its next step

    # ------------------------------------------------------------------ commands
    def _accept(self, value: float, limit: float, what: str) -> bool:
        if math.isfinite(value) and abs(value) <= limit:
            return True
        self.stats['rejected_commands'] += 1
        self._warn(what, f'rejected {what} command {value!r}: must be finite and within '
                         f'+-{limit:g}')
        return False

    def _on_base_velocity(self, msg: Float64) -> None:
        self._record(self._sub_base.topic_name, msg)
        if self._accept(msg.data, self._settings.max_base_velocity, 'base_velocity'):
            with self._command_lock:
                self._base_velocity = float(msg.data)

    def _on_force(self, msg: Float64) -> None:
        self._record(self._sub_force.topic_name, msg)
        accepted = self._accept(msg.data, self._settings.max_force, 'force_command')
        with self._command_lock:
            if self._settings.wait_for_command:
                # Each command answers one state, in order (a rejected one keeps the force).
                self._answers.append(float(msg.data) if accepted else None)
            elif accepted:
                self._force = float(msg.data)
                self._force_time = self._engine.t
            self._command_lock.notify_all()

    # ------------------------------------------------------------------ services
    def _request(self, action: Callable[[], tuple[bool, str]]) -> tuple[bool, str]:
        """Run `action` on the loop thread (between steps) and wait for its answer."""
        done = threading.Event()
        answer: list = [(False, 'timed out waiting for the plant loop')]

        def run() -> None:
            answer[0] = action()
            done.set()

        self._requests.put(run)
        with self._command_lock:
            self._command_lock.notify_all()
        done.wait(REQUEST_TIMEOUT)
        return answer[0]

    def _srv_reset(self, request: Trigger.Request, response: Trigger.Response):
        response.success, response.message = self._request(self._reset)
        return response

    def _srv_pause(self, request: SetBool.Request, response: SetBool.Response):
        def action() -> tuple[bool, str]:
            self._paused = bool(request.data)
            self._wall_last = time.monotonic()
            return True, 'paused' if self._paused else 'running'

        response.success, response.message = self._request(action)
        return response

    def _srv_step(self, request: Trigger.Request, response: Trigger.Response):
        def action() -> tuple[bool, str]:
            if not self._paused:
                return False, 'not paused: ~/step advances a paused plant (see ~/pause)'
            self._step(self._engine.t + self._settings.step_size)
            return True, f't = {self._engine.t:.9f} s'

        response.success, response.message = self._request(action)
        return response

    def _reset(self) -> tuple[bool, str]:
        s = self._settings
        self._engine = self._new_engine(s, s.initial_position, s.initial_velocity, 0.0)
        self._tracker.reset(self._engine.params)
        with self._command_lock:
            self._base_velocity, self._force, self._force_time = s.base_velocity, 0.0, 0.0
        if not self._lockstep:
            self._origin_ns = self.get_clock().now().nanoseconds
        self._wall_last = time.monotonic()
        self._publish_state([], self._engine.friction)
        return True, 'reset to the initial state at t = 0'

    # ------------------------------------------------------------------ the loop
    def _new_engine(self, s: Settings, x: float, v: float, t: float) -> HybridEngine:
        return make_engine(parameters.physics(s.values), x, v, method=s.engine, t0=t)

    def _run(self) -> None:
        try:
            self._publish_state([], self._engine.friction)
            if self._lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
        except Exception as error:  # the loop must never die silently
            if not self._running or not self.context.ok():
                return  # shutting down (SIGINT/SIGTERM): publishers are already gone
            self.get_logger().fatal(f'plant loop stopped: {error!r}')
            raise

    def _serve_requests(self) -> None:
        while True:
            try:
                self._requests.get_nowait()()
            except queue.Empty:
                return

    def _run_realtime(self) -> None:
        period = 1.0 / self._settings.rate
        self._wall_last = deadline = time.monotonic()
        while self._running:
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = time.monotonic()
            if now - deadline > period:
                self.stats['overruns'] += 1
                if now - deadline > MAX_CATCH_UP:
                    deadline = now  # resynchronise instead of bursting
            self._serve_requests()
            elapsed, self._wall_last = now - self._wall_last, now
            if self._paused:
                continue
            sim_dt = min(elapsed, MAX_CATCH_UP) * self._settings.real_time_factor
            self._step(self._engine.t + sim_dt)

    def _run_lockstep(self) -> None:
        while self._running:
            self._serve_requests()
            if self._paused:
                with self._command_lock:
                    self._command_lock.wait(0.05)
                continue
            if self._settings.wait_for_command:
                self._wait_for_command()
            self._step(self._engine.t + self._settings.step_size)
            if not self._settings.wait_for_command and self.stats['steps'] % YIELD_EVERY == 0:
                time.sleep(0)  # free-running: let the executor thread take the GIL now and then

    def _wait_for_command(self) -> None:
        """PX4-style lockstep: hold until a command answers the state last published."""
        self.stats['command_waits'] += 1
        deadline = time.monotonic() + self._settings.command_wait_timeout
        with self._command_lock:
            while not self._answers and self._running:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    self.stats['command_wait_timeouts'] += 1
                    return
                if not self._requests.empty():
                    return
                self._command_lock.wait(remaining)

    def _step(self, target: float) -> None:
        """Advance the engine to `target` [s] with the latest inputs, then publish."""
        self._apply_pending_settings()
        s, engine = self._settings, self._engine
        with self._command_lock:
            if self._answers:
                answer = self._answers.popleft()
                if answer is not None:
                    self._force, self._force_time = answer, engine.t
            base_velocity, force = self._base_velocity, self._force
            if s.command_timeout > 0 and engine.t - self._force_time > s.command_timeout:
                force = 0.0
        try:
            advance = engine.advance_to(target, base_velocity=base_velocity,
                                        external_force=force)
        except (ValueError, FloatingPointError) as error:
            self.stats['engine_errors'] += 1
            self._warn('engine', f'step to t = {target!r} s refused: {error}')
            return
        self.stats['steps'] += 1
        friction = engine.friction
        self._tracker.update(engine.t, engine.x, engine.v, friction, advance.events,
                             base_velocity, force)
        self._publish_state(advance.events, friction)

    def _apply_pending_settings(self) -> None:
        pending, self._pending = self._pending, None
        if pending is None:
            return
        old, self._settings = self._settings, pending
        physics_changed = any(old.values[n] != pending.values[n]
                              for n in parameters.PHYSICS_FIELDS)
        if old.base_velocity != pending.base_velocity:
            with self._command_lock:
                self._base_velocity = pending.base_velocity
        if physics_changed:
            e = self._engine
            self._engine = self._new_engine(pending, e.x, e.v, e.t)
            self._tracker.reset(self._engine.params)

    # ------------------------------------------------------------------ output
    def _stamp_ns(self, t: float) -> int:
        return self._origin_ns + round(t * 1e9)

    def _publish_state(self, events: list[Event], friction: float) -> None:
        engine, name = self._engine, self._settings.joint_name
        stamp_ns = self._stamp_ns(engine.t)
        stamp = nanoseconds_to_time(stamp_ns)
        if self._pub_clock is not None:
            self._publish(self._pub_clock, Clock(clock=stamp), stamp_ns)
        for event in events:
            ns = self._stamp_ns(event.t)
            msg = JointState(name=[event.kind], position=[event.x], velocity=[event.v],
                             effort=[friction])
            msg.header.stamp, msg.header.frame_id = nanoseconds_to_time(ns), name
            self._publish(self._pub_events, msg, ns)
        joint = JointState(name=[name], position=[engine.x], velocity=[engine.v],
                           effort=[friction])
        joint.header.stamp = stamp
        self._publish(self._pub_joint, joint, stamp_ns)
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, name
        wrench.wrench.force.x = friction
        self._publish(self._pub_friction, wrench, stamp_ns)
        self._publish(self._pub_stick, Bool(data=engine.stick), stamp_ns)

    def _publish(self, publisher, msg: Any, stamp_ns: int) -> None:
        publisher.publish(msg)
        if self._recorder is not None:
            self._recorder.write(publisher.topic_name, msg, stamp_ns)

    def _record(self, topic: str, msg: Any) -> None:
        if self._recorder is not None:
            self._recorder.write(topic, msg, self._stamp_ns(self._engine.t))

    def _publish_diagnostics(self) -> None:
        engine = self._engine
        now, steps, sim_t = time.monotonic(), self.stats['steps'], engine.t
        t0, steps0, sim0 = self._diag_window
        self._diag_window = (now, steps, sim_t)
        wall = max(now - t0, 1e-9)
        loop = {'achieved_rate_hz': (steps - steps0) / wall,
                'real_time_factor': (sim_t - sim0) / wall, 'sim_time_s': sim_t,
                'paused': float(self._paused), **self.stats}
        if self._recorder is not None:
            loop['record_dropped'] = self._recorder.dropped
        analytics = self._tracker.report(engine.x, engine.v)
        msg = DiagnosticArray()
        msg.header.stamp = nanoseconds_to_time(self._stamp_ns(sim_t))
        msg.status = [
            _status('friction_oscillator: loop', DiagnosticStatus.OK, 'running', loop),
            _status('friction_oscillator: cycle analytics', DiagnosticStatus.OK,
                    'periodic' if analytics.get('periodic') else 'not periodic yet',
                    analytics)]
        if self.stats['overruns'] or self.stats['engine_errors']:
            msg.status[0].level = DiagnosticStatus.WARN
            msg.status[0].message = 'overruns or refused steps'
        self._publish(self._pub_diag, msg, self._stamp_ns(sim_t))

    def _warn(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last_warning.get(key, -math.inf) >= WARN_PERIOD:
            self._last_warning[key] = now
            self.get_logger().warning(text)

    # ------------------------------------------------------------------ recording
    def _open_recorder(self, s: Settings) -> McapRecorder:
        path = s.record_path or _default_bag_path()
        extra = {'package_version': __version__, 'time_mode': s.time_mode,
                 'engine': s.engine, 'time_origin_ns': str(self._origin_ns),
                 'joint_name': s.joint_name, 'node': self.get_fully_qualified_name()}
        recorder = McapRecorder(path, {'friction_osc_ros': parameters_metadata(
            s.values, parameters.units(), extra)})
        publishers = [(self._pub_joint, JointState), (self._pub_friction, WrenchStamped),
                      (self._pub_stick, Bool), (self._pub_events, JointState),
                      (self._pub_diag, DiagnosticArray)]
        if self._pub_clock is not None:
            publishers.append((self._pub_clock, Clock))
        for publisher, message_class in publishers:
            recorder.add_topic(publisher.topic_name, message_class, publisher.qos_profile)
        for subscription in (self._sub_base, self._sub_force):
            recorder.add_topic(subscription.topic_name, Float64, subscription.qos_profile)
        return recorder

    def shutdown(self) -> None:
        """Stop the loop and finalise the recording (everything published is in it)."""
        self._running = False
        with self._command_lock:
            self._command_lock.notify_all()
        if self._loop.is_alive():
            self._loop.join(timeout=2.0)
        if self._recorder is not None:
            self._recorder.close()
            text = (f'recorded {sum(self._recorder.counts.values())} messages to '
                    f'{self._recorder.path}')
            if self.context.ok():
                self.get_logger().info(text)
            else:  # after a signal the logger's rosout publisher is gone
                print(f'[friction_oscillator] {text}', flush=True)


def _status(name: str, level: bytes, message: str, values: dict) -> DiagnosticStatus:
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id='simulation',
                            values=[KeyValue(key=k, value=f'{v:.9g}' if isinstance(v, float)
                                             else str(v)) for k, v in values.items()])


def _default_bag_path() -> str:
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    base = os.path.join(os.getcwd(), 'bags', f'friction_oscillator_{stamp}')
    path, n = base + '.mcap', 1
    while os.path.exists(path):
        path, n = f'{base}_{n}.mcap', n + 1
    return path


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of `ros2 run friction_osc_ros sim_node`."""
    spin(FrictionOscillatorNode, args, 'sim_node', fatal=(ValueError, OSError))


if __name__ == '__main__':
    main()
