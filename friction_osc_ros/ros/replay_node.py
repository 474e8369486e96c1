"""replay_node: publish the messages of an MCAP bag at their recorded timing (ros2 bag play-like).

Works on our logs, on files of a killed recorder (no summary: scanned), and on any rosbag2 MCAP
whose message types are installed. Messages are streamed (one chunk in memory at a time) and
published as the recorded CDR bytes. Parameters: bag (path), rate (speed factor), loop,
start_offset [s], topics (list; empty = all), remap (list of 'from:=to'), publish_clock (/clock at
`clock_rate` Hz from the playback time, as `ros2 bag play --clock`, instead of a recorded /clock),
wait_for_subscribers [s]
(hold the start until every topic has a subscriber, at most this long). Without `loop` the node
exits 0 at the end of the bag. foxglove_port (0 = off) and foxglove_address serve the replay to
the Foxglove app (foxglove_bridge.py) with its playback controls (play, pause, speed, seek); the
node then stays up at the end of the bag (Ended), so that the app can seek back.

answer_states (a state topic, '' = off) feeds a lockstep plant instead (sim_node with
`time_mode: lockstep`, `wait_for_command: true`, e.g. one fitted by friction_osc_identify): each
state on that topic is answered with the bag's force command held at the state's stamp (from
`command_topic`, published as std_msgs/Float64 on the same name) and, when it changes, the held
belt speed (`base_velocity_topic`); the node exits 0 once the states pass the end of the bag.
"""
import math
import threading
import time
from typing import Any, Iterator, Optional

import numpy as np
from rclpy.node import Node
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_topic_name import validate_topic_name

from .. import logs
from ..logs import LogError
from ..wire.topics import BASE_VELOCITY, CLOCK, FORCE_COMMAND
from . import messages
from .msgdefs import message_class
from .qos import clock_qos, topic_qos
from .runner import spin

#: After every publisher has matched a subscriber, wait this long before the first message:
#: a reliable, volatile reader that has not finished its side of the match drops samples
#: (0.5 s lost a first command now and then on a loaded 2-core machine).
DISCOVERY_SETTLE_NS = 1_000_000_000
#: Timer period of the playback loop [s].
TICK = 0.001
#: Longest burst of one tick [s] when playback falls behind the bag: the executor then runs the
#: other timers (/clock at `clock_rate`) before the next tick goes on.
BURST = 0.005


def _check_values(value: dict[str, Any]) -> None:
    """Refuse a missing bag and a rate, clock rate or start offset out of range (LogError)."""
    if not value['bag']:
        raise LogError('parameter `bag` (an MCAP file) is required')
    for name in ('rate', 'clock_rate'):
        if not (math.isfinite(value[name]) and value[name] > 0):
            raise LogError(f'`{name}` must be positive and finite, got {value[name]!r}')
    offset = value['start_offset']
    if not (math.isfinite(offset) and offset >= 0):
        raise LogError(f'`start_offset` must be >= 0 s and finite, got {offset!r}')


def _remap_rules(rules: list[str]) -> dict[str, str]:
    """The `remap` parameter's FROM:=TO rules (LogError: a malformed one, naming it)."""
    remap = {}
    for rule in (r for r in rules if r):
        source, sep, target = rule.partition(':=')
        if not sep or not source or not target:
            raise LogError(f'`remap` entry {rule!r} must be FROM:=TO')
        try:
            validate_topic_name(target)
        except Exception as error:
            reason = str(error).splitlines()[0].rstrip(':')  # rclpy adds a caret diagram
            raise LogError(f'`remap` entry {rule!r}: {reason}') from None
        remap[source] = target
    return remap


class ReplayNode(Node):
    """Replays a bag in a timer-driven loop on the steady clock."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('replay_node', **kwargs)
        self.declare_parameter('bag', '')
        self.declare_parameter('rate', 1.0)
        self.declare_parameter('loop', False)
        self.declare_parameter('start_offset', 0.0)
        self.declare_parameter('topics', [''])
        self.declare_parameter('remap', [''])
        self.declare_parameter('publish_clock', False)
        self.declare_parameter('clock_rate', 40.0)  # Hz, ros2 bag play --clock's default
        self.declare_parameter('wait_for_subscribers', 10.0)  # s; 0 = start at once
        self.declare_parameter('foxglove_port', 0)  # the Foxglove WebSocket server; 0 = off
        self.declare_parameter('foxglove_address', '127.0.0.1')
        self.declare_parameter('answer_states', '')  # a lockstep plant's state topic
        self.declare_parameter('command_topic', FORCE_COMMAND.resolved())
        self.declare_parameter('base_velocity_topic', BASE_VELOCITY.resolved())
        value = {name: self.get_parameter(name).value for name in (
            'bag', 'rate', 'loop', 'start_offset', 'topics', 'remap', 'publish_clock',
            'clock_rate', 'wait_for_subscribers', 'foxglove_port', 'foxglove_address')}
        _check_values(value)
        self._path = path = value['bag']
        offset = value['start_offset']
        self._rate, self._loop = value['rate'], value['loop']
        self._wanted = {t for t in value['topics'] if t} or None
        self._remap = _remap_rules(value['remap'])
        self.warnings: list[str] = []
        self._channels = logs.channels(path, self.warnings)
        span = logs.time_span(path, None, self.warnings)  # the bag's timeline, as ros2 bag play
        if span is None:
            raise LogError(f'{path}: no messages to replay')
        self._first_ns, self._last_ns = span
        length = (self._last_ns - self._first_ns) * 1e-9
        if offset > length:  # compared in seconds: 1e300 never becomes an integer
            raise LogError(f'`start_offset` {offset:g} s is past the end of the bag '
                           f'({length:.9g} s long)')
        self._offset_ns = round(offset * 1e9)
        self.published = 0
        self.done = False
        #: Never set: a bad log is refused at start-up (`Supervised`).
        self.fatal: Optional[str] = None
        self._foxglove = None
        if self.get_parameter('answer_states').value:
            self._answer_states()
            return
        self._outputs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._publish_clock_enabled = value['publish_clock']
        for channel in self._channels.values():
            self._output(channel.topic, channel.schema)
        if not self._outputs:
            raise LogError(f'{path}: none of its topics can be replayed '
                           f'({"; ".join(self.warnings[-3:])})')
        self._clock_pub = (self.create_publisher(messages.Clock, CLOCK.name, clock_qos())
                           if value['publish_clock'] else None)
        #: True once the bag has been played to the end without `loop` (the runner exits 0).
        self._wait_until = (self.get_clock().now().nanoseconds
                            + round(value['wait_for_subscribers'] * 1e9))
        self._start_wall: Optional[int] = None
        self._matched_at: Optional[int] = None
        self._stream: Iterator = iter(())
        self._next: Optional[tuple] = None
        self._reported = len(self.warnings)
        # The playback position is _base_ns at wall time _start_wall, advancing at _rate unless
        # paused; the app's controls change it from the server's thread (under the lock).
        self._lock = threading.Lock()
        self._base_ns = self._first_ns + self._offset_ns
        self._paused = False
        self._reopen = False
        self._ended = False
        self._foxglove = self._open_foxglove(value) if value['foxglove_port'] else None
        self.create_timer(TICK, self._tick)
        if self._clock_pub is not None:
            self.create_timer(1.0 / value['clock_rate'], self._publish_clock)
        self.get_logger().info(f'replaying {len(self._outputs)} topics from {path}')

    def _answer_states(self) -> None:
        """Answer each state of a lockstep plant with the bag's inputs held at its stamp."""
        from std_msgs.msg import Float64

        self._held: list[tuple[str, Any, Any, Any]] = []  # (role, publisher, times, values)
        for name in ('base_velocity_topic', 'command_topic'):  # the belt first: the command
            # is what lets the plant step
            topic = self.get_parameter(name).value
            if not topic or topic not in self._channels:
                continue
            times, values = logs.read_series(self._path, topic, self.warnings)
            if len(times):
                publisher = self.create_publisher(Float64, self._remap.get(topic, topic),
                                                  topic_qos())
                self._held.append((name, publisher, times, values))
        if not self._held:
            raise LogError(f'{self._path}: neither `command_topic` nor `base_velocity_topic` '
                           'has messages to answer states with')
        self._last_sent: dict[int, float] = {}
        state_topic = self.get_parameter('answer_states').value
        self.create_subscription(messages.JointState, state_topic, self._answer, topic_qos())
        self.get_logger().info(f'answering {state_topic} with {len(self._held)} inputs of '
                               f'{self._path}')

    def _answer(self, msg: Any) -> None:
        from std_msgs.msg import Float64

        if self.done:
            return
        stamp = msg.header.stamp
        at = self._first_ns + self._offset_ns + stamp.sec * 1_000_000_000 + stamp.nanosec
        if at > self._last_ns:
            self.get_logger().info(f'end of the bag: answered with {self.published} messages')
            self.done = True
            return
        for index, (role, publisher, times, values) in enumerate(self._held):
            k = int(np.searchsorted(times, at, side='right')) - 1
            value = float(values[k]) if k >= 0 else 0.0
            if role == 'command_topic' or self._last_sent.get(index) != value:
                publisher.publish(Float64(data=value))
                self._last_sent[index] = value
                self.published += 1

    def _output(self, topic: str, schema: str) -> Optional[Any]:
        """The publisher of `topic`, created on first use; None if it cannot be replayed."""
        if topic in self._outputs or topic in self._skipped:
            return self._outputs.get(topic)
        if (self._wanted is not None and topic not in self._wanted) or (
                topic == CLOCK.name and self._publish_clock_enabled):
            self._skipped.add(topic)  # with publish_clock, /clock comes from the playback time
            return None
        name = self._remap.get(topic, topic)
        try:
            validate_full_topic_name(name) if name.startswith('/') else validate_topic_name(name)
            cls = message_class(schema)
        except Exception as error:  # a bad name or type in a bag: skip that topic, say so
            self._skipped.add(topic)
            text = f'{topic!r} is not replayed: {str(error).splitlines()[0].rstrip(":")}'
            self.warnings.append(text)
            self.get_logger().warning(text)
            return None
        self._outputs[topic] = self.create_publisher(cls, name, topic_qos())
        return self._outputs[topic]

    def _open_foxglove(self, value: dict[str, Any]) -> Any:
        from .foxglove_bridge import FoxgloveBridge
        port = value['foxglove_port']
        if not (isinstance(port, int) and 0 < port < 65536):
            raise LogError(f'`foxglove_port` must be a port number (1-65535), got {port!r}')
        topics = [(publisher.topic_name, channel.schema)
                  for channel in self._channels.values()
                  if (publisher := self._outputs.get(channel.topic)) is not None]
        try:
            return FoxgloveBridge(self, value['foxglove_address'], port, topics,
                                  parameters=False, playback=self,
                                  time_range=(self._first_ns, self._last_ns))
        except RuntimeError as error:
            raise LogError(f'`foxglove_port`: {error}') from None

    def playback_control(self, command: str, speed: float, seek_ns: Optional[int]
                         ) -> tuple[str, int, float, bool]:
        """The Foxglove app's playback controls (foxglove_bridge.Playback)."""
        now = self.get_clock().now().nanoseconds
        with self._lock:
            position = self._position(now)
            if seek_ns is not None:
                position = min(max(int(seek_ns), self._first_ns), self._last_ns)
                self._reopen, self._ended = True, False
            if math.isfinite(speed) and speed > 0:
                self._rate = speed
            self._base_ns, self._paused = position, command == 'pause' or self._ended
            if self._start_wall is not None:
                self._start_wall = now
            status = 'Ended' if self._ended else 'Paused' if self._paused else 'Playing'
            return status, position, self._rate, seek_ns is not None

    def _open_stream(self) -> None:
        first = self._base_ns
        stream = logs.iter_messages(self._path, self._wanted, self.warnings,
                                    log_time_order=True)
        self._stream = (m for m in stream if m[2] >= first)
        self._next = next(self._stream, None)

    def _position(self, now: int) -> int:
        """The playback position [ns of log time] at wall time `now` (the lock is held)."""
        if self._start_wall is None or self._paused:
            return self._base_ns
        return self._base_ns + round((now - self._start_wall) * self._rate)

    def _playback_ns(self, now: int) -> int:
        with self._lock:
            return self._position(now)

    def _publish_clock(self) -> None:
        if self._clock_pub is not None and self._start_wall is not None and not self.done:
            ns = min(self._playback_ns(self.get_clock().now().nanoseconds), self._last_ns)
            self._clock_pub.publish(messages.clock(ns))

    def _tick(self) -> None:
        if self.done:
            return
        now = self.get_clock().now().nanoseconds
        if self._start_wall is None:
            if now < self._wait_until and any(p.get_subscription_count() == 0
                                               for p in self._outputs.values()):
                return  # let discovery finish before the first message
            if self._matched_at is None:
                self._matched_at = now
            if now - self._matched_at < DISCOVERY_SETTLE_NS:
                return  # the subscriber's side of the match completes a little later
            with self._lock:
                self._start_wall = now
            self._open_stream()
        with self._lock:
            reopen, self._reopen = self._reopen, False
        if reopen:  # a seek from the app
            self._open_stream()
        due = self._playback_ns(now)
        burst_end = time.monotonic() + BURST
        burst = 0
        while self._next is not None and self._next[2] <= due:
            burst += 1
            if burst % 64 == 0 and time.monotonic() > burst_end:
                return  # behind the bag: go on at the next tick, after the other timers
            topic, schema, log_ns, data = self._next
            publisher = self._output(topic, schema)
            if publisher is not None:
                publisher.publish(data)  # the recorded CDR bytes, as ros2 bag play does
                self.published += 1
                if self._foxglove is not None:
                    self._foxglove.log(publisher.topic_name, data, log_ns)
            self._next = next(self._stream, None)
        if self._foxglove is not None:
            self._foxglove.time(min(due, self._last_ns))
        if self._next is None and not self._ended:
            for warning in self.warnings[self._reported:]:
                self.get_logger().warning(warning)
            self._reported = len(self.warnings)
            if self._loop:
                with self._lock:
                    self._start_wall, self._base_ns = now, self._first_ns + self._offset_ns
                self._open_stream()
            elif self._foxglove is not None:  # stay up: the app can seek back
                with self._lock:
                    self._ended, self._paused, self._base_ns = True, True, self._last_ns
                self._foxglove.playback_state('Ended', self._last_ns, self._rate)
                self.get_logger().info(f'end of the bag: published {self.published} messages')
            else:
                self.get_logger().info(f'end of the bag: published {self.published} messages')
                self.done = True

    def shutdown(self) -> None:
        """Stop the Foxglove server (called by the runner before the node is destroyed)."""
        if self._foxglove is not None:
            self._foxglove.close()


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of `ros2 run friction_osc_ros replay_node --ros-args -p bag:=LOG.mcap`."""
    spin(ReplayNode, args, 'replay_node', fatal=(LogError,), exit_code=2)


if __name__ == '__main__':
    main()
